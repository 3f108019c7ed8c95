//! What the channel did: per directed link and per modem.

use auv_plant::VehicleId;
use serde::{Deserialize, Serialize};

/// Why a packet did not reach a receiver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DropReason {
    /// Larger than the payload limit: rejected at send.
    TooLarge,
    /// The transmit queue was full (drop-oldest eviction or drop-newest rejection).
    QueueFull,
    /// Random loss (Bernoulli or Gilbert–Elliott).
    Loss,
    /// Overlapped another audible arrival at the receiver.
    Collision,
    /// The receiver was beyond the range cut-off (or its distance was unknown: not finite or negative).
    OutOfRange,
    /// A scheduled outage covered the link (link down, receiver deaf or sender mute).
    Outage,
    /// The receiver was transmitting during the arrival (half-duplex modem; always under the physical layer).
    HalfDuplex,
    /// Physical layer: bit errors the ambient noise alone causes (SNR too low for the packet's bits).
    Snr,
    /// Physical layer: lost to overlapping arrivals (not acquired, or bit errors the noise alone would not cause).
    Interference,
    /// Physical layer: the SNR at the receiver is below the acquisition threshold: the packet is not detected.
    Undetected,
}

impl DropReason {
    /// Every reason, in reporting order.
    pub const ALL: [DropReason; 10] = [
        DropReason::TooLarge,
        DropReason::QueueFull,
        DropReason::Loss,
        DropReason::Collision,
        DropReason::OutOfRange,
        DropReason::Outage,
        DropReason::HalfDuplex,
        DropReason::Snr,
        DropReason::Interference,
        DropReason::Undetected,
    ];
}

/// Drop counts by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct DropCounts {
    /// [`DropReason::TooLarge`].
    pub too_large: u64,
    /// [`DropReason::QueueFull`].
    pub queue_full: u64,
    /// [`DropReason::Loss`].
    pub loss: u64,
    /// [`DropReason::Collision`].
    pub collision: u64,
    /// [`DropReason::OutOfRange`].
    pub out_of_range: u64,
    /// [`DropReason::Outage`].
    pub outage: u64,
    /// [`DropReason::HalfDuplex`].
    pub half_duplex: u64,
    /// [`DropReason::Snr`] (absent from reports when 0, as are the next two).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub snr: u64,
    /// [`DropReason::Interference`].
    #[serde(default, skip_serializing_if = "is_zero")]
    pub interference: u64,
    /// [`DropReason::Undetected`].
    #[serde(default, skip_serializing_if = "is_zero")]
    pub undetected: u64,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

impl DropCounts {
    fn slot(&mut self, r: DropReason) -> &mut u64 {
        match r {
            DropReason::TooLarge => &mut self.too_large,
            DropReason::QueueFull => &mut self.queue_full,
            DropReason::Loss => &mut self.loss,
            DropReason::Collision => &mut self.collision,
            DropReason::OutOfRange => &mut self.out_of_range,
            DropReason::Outage => &mut self.outage,
            DropReason::HalfDuplex => &mut self.half_duplex,
            DropReason::Snr => &mut self.snr,
            DropReason::Interference => &mut self.interference,
            DropReason::Undetected => &mut self.undetected,
        }
    }

    /// Count of one reason.
    pub fn get(&self, r: DropReason) -> u64 {
        let mut c = *self;
        *c.slot(r)
    }

    /// Adds one drop.
    pub fn add(&mut self, r: DropReason) {
        *self.slot(r) += 1;
    }

    /// All drops.
    pub fn total(&self) -> u64 {
        DropReason::ALL.iter().map(|&r| self.get(r)).sum()
    }
}

/// Counters of one directed link `src → dst`. Every message the sender offers counts once on each of its
/// links (a transmission is a broadcast), so per link `offered = delivered + dropped.total() + in_flight()`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LinkStats {
    /// Messages offered by the sender.
    pub offered: u64,
    /// Messages delivered to the receiver.
    pub delivered: u64,
    /// Messages that did not reach the receiver, by reason.
    pub dropped: DropCounts,
    /// Payload bytes the sender put on air (each broadcast counts on every link of the sender).
    pub bytes_on_air: u64,
    /// Payload bytes delivered on this link.
    pub bytes_delivered: u64,
    /// Sum of delivery delays (arrival − sent) [s].
    pub delay_sum_s: f64,
    /// Largest delivery delay [s] (0 before the first delivery).
    pub max_delay_s: f64,
    /// Physical layer: packets whose SINR was evaluated (delivered or lost to `snr`, `interference`,
    /// `undetected`), and the sum of their SINRs [dB] (absent from reports without the physical layer).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub sinr_count: u64,
    /// See `sinr_count`.
    #[serde(default, skip_serializing_if = "is_zero_f")]
    pub sinr_sum_db: f64,
}

fn is_zero_f(x: &f64) -> bool {
    *x == 0.0
}

impl LinkStats {
    /// Mean delivery delay [s], if anything was delivered.
    pub fn mean_delay_s(&self) -> Option<f64> {
        (self.delivered > 0).then(|| self.delay_sum_s / self.delivered as f64)
    }

    /// Mean SINR [dB] of the packets the physical layer evaluated on this link (the lowest chunk SINR of
    /// each packet, averaged in dB), if any.
    pub fn mean_sinr_db(&self) -> Option<f64> {
        (self.sinr_count > 0).then(|| self.sinr_sum_db / self.sinr_count as f64)
    }

    /// Messages offered but neither delivered nor dropped yet (queued, on air or being decoded).
    pub fn in_flight(&self) -> u64 {
        self.offered.saturating_sub(self.delivered + self.dropped.total())
    }

    /// Adds another link's counters (for team totals).
    pub fn merge(&mut self, o: &LinkStats) {
        self.offered += o.offered;
        self.delivered += o.delivered;
        for r in DropReason::ALL {
            *self.dropped.slot(r) += o.dropped.get(r);
        }
        self.bytes_on_air += o.bytes_on_air;
        self.bytes_delivered += o.bytes_delivered;
        self.delay_sum_s += o.delay_sum_s;
        self.max_delay_s = self.max_delay_s.max(o.max_delay_s);
        self.sinr_count += o.sinr_count;
        self.sinr_sum_db += o.sinr_sum_db;
    }
}

/// Counters of one modem as a transmitter: what the broadcasts cost, counted once per transmission.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct NodeStats {
    /// Messages offered.
    pub offered: u64,
    /// Rejected at send as too large.
    pub too_large: u64,
    /// Dropped from (or refused by) the transmit queue.
    pub queue_full: u64,
    /// Packets transmitted.
    pub transmitted: u64,
    /// Payload bytes transmitted.
    pub bytes_on_air: u64,
    /// Time spent transmitting [s].
    pub airtime_s: f64,
}

/// One logged drop (see [`super::AcousticChannel::record_drops`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Dropped {
    /// Sender.
    pub src: VehicleId,
    /// Receiver; `None` for a drop at the sender, which concerns every receiver.
    pub dst: Option<VehicleId>,
    /// The caller's message id.
    pub msg_id: u64,
    /// Why.
    pub reason: DropReason,
    /// When it was decided [s] (the offer for sender drops, the end of the arrival for receiver drops).
    pub time: f64,
    /// Physical layer: what the receiver heard (`None` for sender drops and without the physical layer).
    pub signal: Option<Signal>,
}

/// What a receiver heard of one packet under the physical layer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Signal {
    /// Received level [dB re 1 µPa].
    pub level_db: f64,
    /// Lowest SINR over the packet [dB].
    pub sinr_db: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_add_up() {
        let mut d = DropCounts::default();
        for (i, r) in DropReason::ALL.iter().enumerate() {
            for _ in 0..=i {
                d.add(*r);
            }
        }
        assert_eq!(d.total(), 55);
        assert_eq!(d.get(DropReason::HalfDuplex), 7);
        assert_eq!(d.get(DropReason::Undetected), 10);
        let mut s = LinkStats { offered: 57, delivered: 1, dropped: d, ..Default::default() };
        assert_eq!(s.in_flight(), 1);
        assert_eq!(s.mean_delay_s(), Some(0.0));
        s.merge(&LinkStats { offered: 2, max_delay_s: 3.0, ..Default::default() });
        assert_eq!((s.offered, s.max_delay_s), (59, 3.0));
    }
}
