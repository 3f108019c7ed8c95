//! The acoustic link layer of a run: the pure channel engine of `auv_agents::link` fed with every unit's
//! share, in lockstep sim time, with distances from the plant's ground truth.
//!
//! Step k: [`LinkLayer::receive`] advances the channel to k·T_s and hands out what has arrived (each share
//! keeps its send step, so the controller sees its age); after the units have decided,
//! [`LinkLayer::transmit`] offers their shares at k·T_s in vehicle order. Every receiver of a distributed
//! run holds its own copy of the same engine and feeds it the same transmissions, so all copies agree with
//! the in-process run packet for packet; each copy keeps the deliveries addressed to its own vehicle.

pub use crate::link_error::LinkError;
pub use crate::payload::{encode_share, fit_to_payload, frame_len, leader_turn};
use crate::schedule::LastOffer;
pub use crate::schedule::{ShareSchedule, Trigger};
use auv_agents::controller::Share;
use auv_agents::link::{AcousticChannel, LinkProfile, LinkStats, SendError, compact};
use auv_plant::VehicleId;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The built-in modem profiles (configs/links/), so a scenario can name one without a file.
pub const BUILT_IN: &[(&str, &str)] = &[
    ("ideal", include_str!("../../configs/links/ideal.toml")),
    ("evologics-s2c-im", include_str!("../../configs/links/evologics-s2c-im.toml")),
    ("whoi-umodem-fsk", include_str!("../../configs/links/whoi-umodem-fsk.toml")),
    ("wl-m64", include_str!("../../configs/links/wl-m64.toml")),
];

/// A share that reached a receiver.
#[derive(Debug, Clone, PartialEq)]
pub struct Arrival {
    /// Receiver.
    pub dst: VehicleId,
    /// Sender.
    pub src: VehicleId,
    /// Step the sender sent it at.
    pub sent_step: u64,
    /// Content.
    pub share: Share,
    /// Arrival time − send time [s].
    pub delay_s: f64,
    /// Physical layer: received level and lowest SINR (`None` without it).
    pub signal: Option<auv_agents::link::Signal>,
}

/// A packet that did not reach a receiver ([`LinkLayer::take_drops`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PacketDrop {
    /// Sender.
    pub src: VehicleId,
    /// Receiver; `None` for a drop at the sender (queue, size), which concerns every receiver.
    pub dst: Option<VehicleId>,
    /// Step the sender sent it at.
    pub sent_step: u64,
    /// Why.
    pub reason: auv_agents::link::DropReason,
    /// When it was decided [s].
    pub time: f64,
    /// Physical layer: received level [dB re 1 µPa] (absent without it and for drops at the sender).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level_db: Option<f64>,
    /// Physical layer: the packet's lowest SINR [dB].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sinr_db: Option<f64>,
}

/// Per-link figures for metrics.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkReport {
    /// Profile name.
    pub profile: String,
    /// Team totals over every directed link.
    pub totals: LinkStats,
    /// Every directed link `src → dst`.
    pub links: Vec<LinkRow>,
    /// Shares rejected at send (larger than the modem's payload).
    pub too_large: u64,
    /// Encoded size of the largest share offered [bytes] (its compact acoustic frame,
    /// [`auv_agents::link::frame`]).
    pub largest_share_bytes: usize,
    /// Shares the frame format could not carry (non-finite numbers, counts beyond a field); not sent.
    #[serde(default)]
    pub unencodable: u64,
    /// Shares sent without some of their parts to fit the modem's payload ([`fit_to_payload`]).
    #[serde(default)]
    pub trimmed: u64,
    /// Turns on which event-triggered sharing held a share back (`links.trigger`; absent when off).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub held_back: u64,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// One directed link's counters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkRow {
    /// Sender.
    pub src: VehicleId,
    /// Receiver.
    pub dst: VehicleId,
    /// Counters.
    #[serde(flatten)]
    pub stats: LinkStats,
    /// Mean delay [s].
    pub mean_delay_s: Option<f64>,
    /// Physical layer: mean SINR [dB] of the packets it evaluated on this link (absent without it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_sinr_db: Option<f64>,
}

/// A share on its way.
struct InFlight {
    src: VehicleId,
    step: u64,
    share: Share,
    /// Sent as a compact frame, whose step is carried mod [`compact::STEP_MOD`].
    compact: bool,
}

impl InFlight {
    /// The step the receiver reads at step k: the latest that matches the frame's step field, so a compact
    /// frame older than [`compact::STEP_MOD`] steps is taken for a newer one (as a real receiver would).
    fn seen_step(&self, k: u64) -> u64 {
        seen_step(self.step, k, self.compact)
    }
}

/// The send step a receiver reads at step k from a frame sent at `step` (compact frames: the latest step
/// that matches the field mod [`compact::STEP_MOD`]).
fn seen_step(step: u64, k: u64, compact: bool) -> u64 {
    if !compact {
        return step;
    }
    let age = k.saturating_sub(step);
    step + (age - age % compact::STEP_MOD)
}

/// The link layer.
pub struct LinkLayer {
    channel: AcousticChannel,
    ts: f64,
    in_flight: BTreeMap<u64, InFlight>,
    positions: Vec<BTreeMap<VehicleId, (f64, f64)>>,
    too_large: u64,
    unencodable: u64,
    largest: usize,
    schedule: ShareSchedule,
    ids: Vec<VehicleId>,
    /// Per sender: the hop count of the leader estimate it last offered, and its frames offered since that
    /// changed ([`fit_to_payload`]).
    leader_sent: BTreeMap<VehicleId, (Option<u8>, u64)>,
    /// Shares sent without some of their parts to fit the modem's payload.
    trimmed: u64,
    /// Event-triggered sharing, with each sender's last offer.
    trigger: Option<(Trigger, BTreeMap<VehicleId, LastOffer>)>,
    /// Turns on which the trigger held a share back.
    held_back: u64,
    /// The largest frame that ends before the next turn ([`ShareSchedule::turn_payload`]).
    turn_payload: Option<usize>,
}

impl LinkLayer {
    /// The layer of the vehicles `ids` on `channel`, stepped every `ts` seconds, sharing on `schedule` (built
    /// by the run's link setup, `LinkSetup::layer`).
    pub(crate) fn from_channel(channel: AcousticChannel, ids: &[VehicleId], ts: f64, schedule: ShareSchedule) -> Self {
        Self {
            channel,
            ts,
            schedule,
            ids: ids.to_vec(),
            in_flight: BTreeMap::new(),
            positions: Vec::new(),
            leader_sent: BTreeMap::new(),
            trimmed: 0,
            trigger: None,
            held_back: 0,
            turn_payload: None,
            too_large: 0,
            unencodable: 0,
            largest: 0,
        }
    }

    /// Turns event-triggered sharing on ([`Trigger`]; `None` leaves every turn's share on).
    pub fn with_trigger(mut self, trigger: Option<Trigger>) -> Self {
        self.trigger = trigger.map(|t| (t, BTreeMap::new()));
        self
    }

    /// Fits every share into `turn_payload` bytes as well as the modem's payload, so that a frame has left
    /// the air before the next vehicle's turn ([`ShareSchedule::turn_payload`]; `None`: the modem's alone).
    pub fn with_turn_payload(mut self, turn_payload: Option<usize>) -> Self {
        self.turn_payload = turn_payload;
        self
    }

    /// Records the true horizontal positions of step k (used for propagation delay and range).
    pub fn set_positions(&mut self, k: u64, xy: impl IntoIterator<Item = (VehicleId, (f64, f64))>) {
        let k = k as usize;
        if self.positions.len() <= k {
            self.positions.resize(k + 1, BTreeMap::new());
        }
        self.positions[k] = xy.into_iter().collect();
    }

    /// Advances the channel to step k and returns what arrived by then.
    pub fn receive(&mut self, k: u64) -> Vec<Arrival> {
        let until = k as f64 * self.ts;
        let (positions, ts) = (&self.positions, self.ts);
        let Ok(list) = self.channel.advance(until, |a, b, t| distance(positions, ts, a, b, t)) else {
            return Vec::new();
        };
        list.into_iter()
            .filter_map(|d| {
                self.in_flight.get(&d.msg_id).map(|f| Arrival {
                    dst: d.dst,
                    src: f.src,
                    sent_step: f.seen_step(k),
                    share: f.share.clone(),
                    delay_s: d.arrival - d.sent,
                    signal: d.signal,
                })
            })
            .collect()
    }

    /// Offers `src`'s share of step k as its compact acoustic frame; what arrives is the share as the frame
    /// carries it (rounded to f32). A frame larger than the modem's payload is rejected and counted; a share
    /// the frame cannot carry is counted as unencodable and not sent.
    pub fn transmit(&mut self, k: u64, src: VehicleId, share: Share) -> Result<(), SendError> {
        let idx = self.ids.iter().position(|v| *v == src).unwrap_or(0);
        if !self.schedule.turn(&self.channel, self.ts, k, src, idx, self.ids.len()) {
            return Ok(());
        }
        if let Some((t, last)) = &mut self.trigger {
            if !t.fires(last.get(&src), k, &share) {
                self.held_back += 1;
                return Ok(());
            }
            last.insert(src, LastOffer { step: k, share: share.clone() });
        }
        let limit = match (self.channel.profile().payload_limit(), self.turn_payload) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        let share = match limit {
            Some(limit) => {
                let entry = self.leader_sent.entry(src).or_insert((None, 0));
                let hops = share.leader.as_ref().map(|l| l.hops);
                if hops != entry.0 {
                    *entry = (hops, 0);
                }
                let since = entry.1;
                entry.1 += 1;
                let (fitted, trimmed) =
                    fit_to_payload(share, limit, leader_turn(since), |s| frame_len(src, k, s, Some(limit)));
                self.trimmed += u64::from(trimmed);
                fitted
            }
            None => share,
        };
        let Ok((bytes, share, compact)) = encode_share(src, k, &share, limit) else {
            self.unencodable += 1;
            return Ok(());
        };
        let len = bytes.len();
        self.largest = self.largest.max(len);
        let msg_id = (k << 16) | u64::from(src.get());
        let r = self.channel.offer(k as f64 * self.ts, src, len, msg_id);
        match r {
            Ok(()) => {
                self.in_flight.insert(msg_id, InFlight { src, step: k, share, compact });
            }
            Err(SendError::TooLarge { .. }) => self.too_large += 1,
            Err(_) => {}
        }
        // Forget what can no longer arrive (anything older than the longest conceivable delay: 10 min).
        // Ids are ordered by step: everything below the horizon's first id goes at once.
        let horizon = k.saturating_sub((600.0 / self.ts) as u64);
        if self.in_flight.first_key_value().is_some_and(|(id, _)| (id >> 16) < horizon) {
            self.in_flight = self.in_flight.split_off(&(horizon << 16));
        }
        r
    }

    /// Starts logging every packet drop, for [`Self::take_drops`].
    pub fn log_drops(&mut self) {
        self.channel.record_drops(true);
    }

    /// The drops decided since the last call (nothing unless [`Self::log_drops`] was called).
    pub fn take_drops(&mut self) -> Vec<PacketDrop> {
        self.channel
            .take_drops()
            .into_iter()
            .map(|d| PacketDrop {
                src: d.src,
                dst: d.dst,
                sent_step: d.msg_id >> 16,
                reason: d.reason,
                time: d.time,
                level_db: d.signal.map(|s| s.level_db),
                sinr_db: d.signal.map(|s| s.sinr_db),
            })
            .collect()
    }

    /// The figures for metrics.json; `only_dst` keeps the links into one receiver.
    pub fn report(&self, only_dst: Option<VehicleId>) -> LinkReport {
        let counts = (self.too_large, self.largest, self.unencodable);
        let mut r = channel_report(&self.channel, counts, |_, dst| only_dst.is_none_or(|d| d == dst));
        r.trimmed = self.trimmed;
        r.held_back = self.held_back;
        r
    }
}

/// The report of the directed links `keep(src, dst)` of `channel`; `counts` = (too large, largest frame,
/// unencodable).
fn channel_report(
    channel: &AcousticChannel,
    counts: (u64, usize, u64),
    keep: impl Fn(VehicleId, VehicleId) -> bool,
) -> LinkReport {
    let mut totals = LinkStats::default();
    let mut links = Vec::new();
    for (src, dst, s) in channel.link_stats() {
        if keep(src, dst) {
            totals.merge(s);
            links.push(LinkRow { src, dst, stats: *s, mean_delay_s: s.mean_delay_s(), mean_sinr_db: s.mean_sinr_db() });
        }
    }
    let (too_large, largest_share_bytes, unencodable) = counts;
    LinkReport {
        profile: channel.profile().name.clone(),
        totals,
        links,
        too_large,
        largest_share_bytes,
        unencodable,
        trimmed: 0,
        held_back: 0,
    }
}

/// True distance between `a` and `b` at time `t`, from the positions of the step containing `t`.
fn distance(positions: &[BTreeMap<VehicleId, (f64, f64)>], ts: f64, a: VehicleId, b: VehicleId, t: f64) -> f64 {
    let Some(last) = positions.len().checked_sub(1) else { return f64::NAN };
    let k = ((t / ts + 1e-9).floor().max(0.0) as usize).min(last);
    match (positions[k].get(&a), positions[k].get(&b)) {
        (Some(pa), Some(pb)) => (pa.0 - pb.0).hypot(pa.1 - pb.1),
        _ => f64::NAN,
    }
}

impl LinkReport {
    /// Merges the reports of several receivers (each holds the links into itself).
    pub fn merge(parts: Vec<LinkReport>) -> Option<LinkReport> {
        let mut it = parts.into_iter();
        let mut acc = it.next()?;
        for p in it {
            acc.links.extend(p.links);
            acc.too_large = acc.too_large.max(p.too_large);
            acc.unencodable = acc.unencodable.max(p.unencodable);
            acc.largest_share_bytes = acc.largest_share_bytes.max(p.largest_share_bytes);
            acc.trimmed = acc.trimmed.max(p.trimmed);
            acc.held_back = acc.held_back.max(p.held_back);
        }
        acc.links.sort_by_key(|l| (l.src, l.dst));
        let mut totals = LinkStats::default();
        for l in &acc.links {
            totals.merge(&l.stats);
        }
        acc.totals = totals;
        Some(acc)
    }
}

/// Loads a profile by built-in name or file path.
pub fn load_profile(name_or_path: &str) -> Result<LinkProfile, LinkError> {
    if let Some((_, text)) = BUILT_IN.iter().find(|(n, _)| *n == name_or_path) {
        return Ok(LinkProfile::from_toml_str(text)?);
    }
    let p = std::path::Path::new(name_or_path);
    if p.exists() {
        return Ok(LinkProfile::load(p)?);
    }
    let known = BUILT_IN.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ");
    Err(LinkError::UnknownProfile { name: name_or_path.to_string(), known })
}

#[path = "links_vessel.rs"]
mod vessel;
#[cfg(test)]
use vessel::default_command_validity;
pub use vessel::{VESSEL_ID, VesselLink};

#[cfg(test)]
#[path = "links_tests.rs"]
mod tests;
