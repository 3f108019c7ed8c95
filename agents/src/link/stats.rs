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
    /// The receiver was transmitting during the arrival (half-duplex modem).
    HalfDuplex,
}

impl DropReason {
    /// Every reason, in reporting order.
    pub const ALL: [DropReason; 7] = [
        DropReason::TooLarge,
        DropReason::QueueFull,
        DropReason::Loss,
        DropReason::Collision,
        DropReason::OutOfRange,
        DropReason::Outage,
        DropReason::HalfDuplex,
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
}

impl LinkStats {
    /// Mean delivery delay [s], if anything was delivered.
    pub fn mean_delay_s(&self) -> Option<f64> {
        (self.delivered > 0).then(|| self.delay_sum_s / self.delivered as f64)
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
        assert_eq!(d.total(), 28);
        assert_eq!(d.get(DropReason::HalfDuplex), 7);
        let mut s = LinkStats { offered: 30, delivered: 1, dropped: d, ..Default::default() };
        assert_eq!(s.in_flight(), 1);
        assert_eq!(s.mean_delay_s(), Some(0.0));
        s.merge(&LinkStats { offered: 2, max_delay_s: 3.0, ..Default::default() });
        assert_eq!((s.offered, s.max_delay_s), (32, 3.0));
    }
}
