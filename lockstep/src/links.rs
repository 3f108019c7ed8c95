//! The acoustic link layer of a run: the pure channel engine of `auv_agents::link` fed with every unit's
//! share, in lockstep sim time, with distances from the plant's ground truth.
//!
//! Step k: [`LinkLayer::receive`] advances the channel to k·T_s and hands out what has arrived (each share
//! keeps its send step, so the controller sees its age); after the units have decided,
//! [`LinkLayer::transmit`] offers their shares at k·T_s in vehicle order. Every receiver of a distributed
//! run holds its own copy of the same engine and feeds it the same transmissions, so all copies agree with
//! the in-process run packet for packet; each copy keeps the deliveries addressed to its own vehicle.

pub use crate::payload::{encode_share, fit_to_payload, frame_len, leader_turn};
use crate::schedule::LastOffer;
pub use crate::schedule::{ShareSchedule, Trigger};
use auv_agents::controller::{MeasuredState, Share};
use auv_agents::link::{AcousticChannel, LinkProfile, LinkStats, SendError, compact, frame};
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
    /// A layer for `ids` under `profile`, random draws keyed by `seed`.
    /// Agents offer a share only on their turns of `schedule` (the others are not sent at all).
    pub fn new(
        profile: LinkProfile,
        ids: &[VehicleId],
        seed: u64,
        ts: f64,
        schedule: ShareSchedule,
    ) -> Result<Self, String> {
        let channel = AcousticChannel::new(profile, ids, seed).map_err(|e| e.to_string())?;
        schedule.check(&channel)?;
        Ok(Self {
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
        })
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
            .map(|d| PacketDrop { src: d.src, dst: d.dst, sent_step: d.msg_id >> 16, reason: d.reason, time: d.time })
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
            links.push(LinkRow { src, dst, stats: *s, mean_delay_s: s.mean_delay_s() });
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
pub fn load_profile(name_or_path: &str) -> Result<LinkProfile, String> {
    if let Some((_, text)) = BUILT_IN.iter().find(|(n, _)| *n == name_or_path) {
        return LinkProfile::from_toml_str(text).map_err(|e| e.to_string());
    }
    let p = std::path::Path::new(name_or_path);
    if p.exists() {
        return LinkProfile::load(p).map_err(|e| e.to_string());
    }
    let names: Vec<&str> = BUILT_IN.iter().map(|(n, _)| *n).collect();
    Err(format!("unknown link profile {name_or_path:?}: use one of {} or a path to a profile file", names.join(", ")))
}

/// The support vessel's node id on the acoustic channel of a centralized scheme (reserved: no vehicle may
/// use it when a centralized scheme runs over non-ideal links).
pub const VESSEL_ID: u16 = VehicleId::MAX;

/// The default validity of a vessel command [steps]: the longest a command frame for `n` vehicles takes to
/// reach a vehicle once on air (its airtime, the receiver's processing, and propagation: the fixed delay, or
/// across the profile's range, 1500 m without one), and at least one step, since a command computed at step
/// k reaches a vehicle at k + 1 at the earliest ([`VesselLink::commands_in_effect`] uses it up to `validity`
/// steps after k). The centralized schemes' commands are feedback designed for one sampling time; held for a
/// command period (4 s on EvoLogics) they drove the single-leader team 30–75 m off, where the vehicles' safe
/// law alone keeps it. A command is used while fresh, then the safe law takes over. (Counted the other way,
/// a validity of one step on ideal timing with loss let no command be used at all.)
fn default_command_validity(channel: &AcousticChannel, n: usize, ts: f64) -> u64 {
    let p = channel.profile();
    let airtime = channel.airtime(6 + 8 * n).or_else(|| p.max_airtime()).unwrap_or(0.0);
    let reach = match p.propagation {
        auv_agents::link::Propagation::Fixed { delay_s } => delay_s,
        auv_agents::link::Propagation::Distance => {
            p.range_m.filter(|r| r.is_finite()).unwrap_or(1500.0) / p.sound_speed_mps
        }
    };
    (((airtime + p.processing_s + reach) / ts - 1e-9).ceil() as u64).max(1)
}

/// The acoustic links of a centralized scheme: the central unit sits on the support vessel, so every
/// vehicle's measurement comes up to it over the channel (a state frame, offered on its turns of the share schedule
/// in turns) and its commands go down as one broadcast command frame on the vessel's turn
/// ([`frame::encode_commands`]). A vehicle applies the newest command that has reached it and holds it
/// otherwise (u^* before the first). The vessel sits at the team's centroid for propagation and range. On the `ideal` profile
/// the emulation is skipped (the thesis's centralized setting: instant, lossless, both ways).
pub struct VesselLink {
    channel: AcousticChannel,
    ts: f64,
    vessel: VehicleId,
    ids: Vec<VehicleId>,
    schedule: ShareSchedule,
    tau_max: [f64; 3],
    positions: Vec<BTreeMap<VehicleId, (f64, f64)>>,
    measurements: BTreeMap<u64, (VehicleId, u64, auv_plant::State, bool)>,
    commands: BTreeMap<u64, (u64, Vec<frame::VehicleCommand>)>,
    latest_meas: BTreeMap<VehicleId, (u64, auv_plant::State)>,
    latest_cmd: BTreeMap<VehicleId, u64>,
    /// Commands that reached their vehicle this step: (vehicle, step computed for, command).
    arrived_cmd: Vec<(VehicleId, u64, auv_plant::Input)>,
    /// The command each vehicle holds, with the step it was computed for.
    current: BTreeMap<VehicleId, (u64, auv_plant::Input)>,
    /// Steps a held command stays valid.
    validity: u64,
    too_large: u64,
    unencodable: u64,
    largest: usize,
}

impl VesselLink {
    /// The vessel's links for `ids` under `profile`, or `None` on an ideal profile (no emulation).
    /// Commands are sent saturated to the vehicles' limits `tau_max` (what the vehicles apply anyway), which
    /// must fit the command frame's ±655 N.
    pub fn new(
        profile: LinkProfile,
        ids: &[VehicleId],
        seed: u64,
        ts: f64,
        schedule: ShareSchedule,
        validity: Option<u64>,
        tau_max: [f64; 3],
    ) -> Result<Option<Self>, String> {
        // By behaviour, not by name: a sweep's "ideal" with a loss rate goes through the channel.
        if profile.is_ideal() {
            return Ok(None);
        }
        let range = frame::COMMAND_LSB * f64::from(i16::MAX);
        if tau_max.iter().any(|t| *t > range) {
            return Err(format!(
                "vehicle.tau_max {tau_max:?} exceeds the ±{range:.0} N of the acoustic command frame: use the ideal link profile"
            ));
        }
        let vessel = VehicleId::new(i64::from(VESSEL_ID)).map_err(|e| e.to_string())?;
        if ids.contains(&vessel) {
            return Err(format!(
                "vehicle id {VESSEL_ID} is reserved for the support vessel on the acoustic links of a centralized scheme: renumber the vehicle"
            ));
        }
        let mut nodes = ids.to_vec();
        nodes.push(vessel);
        let channel = AcousticChannel::new(profile, &nodes, seed).map_err(|e| e.to_string())?;
        schedule.check(&channel)?;
        let validity = validity.unwrap_or_else(|| default_command_validity(&channel, ids.len(), ts));
        Ok(Some(Self {
            channel,
            ts,
            vessel,
            ids: ids.to_vec(),
            schedule,
            tau_max,
            positions: Vec::new(),
            measurements: BTreeMap::new(),
            commands: BTreeMap::new(),
            latest_meas: BTreeMap::new(),
            latest_cmd: BTreeMap::new(),
            arrived_cmd: Vec::new(),
            current: BTreeMap::new(),
            validity: validity.max(1),
            too_large: 0,
            unencodable: 0,
            largest: 0,
        }))
    }

    fn offer(&mut self, k: u64, src: VehicleId, bytes: usize, msg_id: u64) -> bool {
        self.largest = self.largest.max(bytes);
        match self.channel.offer(k as f64 * self.ts, src, bytes, msg_id) {
            Ok(()) => true,
            Err(SendError::TooLarge { .. }) => {
                self.too_large += 1;
                false
            }
            Err(_) => false,
        }
    }

    /// Step k: records the true positions (the vessel at their centroid), offers each vehicle's measurement
    /// of step k (on its turn), advances the channel to k·T_s and returns what the central unit knows: each
    /// vehicle's freshest measurement with its age, those older than `max_age` steps left out. Commands that
    /// reached vehicles by then take effect ([`VesselLink::commands_in_effect`]).
    pub fn uplink(
        &mut self,
        k: u64,
        truth_xy: &[(VehicleId, (f64, f64))],
        measured: &[MeasuredState],
        max_age: u64,
    ) -> Vec<MeasuredState> {
        let n = truth_xy.len().max(1) as f64;
        let (cx, cy) = truth_xy.iter().fold((0.0, 0.0), |(x, y), (_, p)| (x + p.0 / n, y + p.1 / n));
        let ku = k as usize;
        if self.positions.len() <= ku {
            self.positions.resize(ku + 1, BTreeMap::new());
        }
        self.positions[ku] = truth_xy.iter().copied().chain(std::iter::once((self.vessel, (cx, cy)))).collect();
        for (idx, id) in self.ids.clone().iter().enumerate() {
            if !self.turn(k, idx) {
                continue;
            }
            let Some(m) = measured.iter().find(|m| m.vehicle == *id) else { continue };
            let share = Share { state: Some(m.state.into()), ..Share::default() };
            let limit = self.channel.profile().payload_limit();
            let Ok((bytes, back, compact)) = encode_share(*id, k, &share, limit) else {
                self.unencodable += 1;
                continue;
            };
            let msg_id = (k << 17) | u64::from(id.get());
            if self.offer(k, *id, bytes.len(), msg_id)
                && let Some(x) = back.state
            {
                self.measurements.insert(msg_id, (*id, k, auv_plant::State::from(x), compact));
            }
        }
        let until = k as f64 * self.ts;
        let (positions, ts) = (&self.positions, self.ts);
        let list = self.channel.advance(until, |a, b, t| distance(positions, ts, a, b, t)).unwrap_or_default();
        for d in list {
            if d.dst == self.vessel {
                if let Some((src, sent, x, compact)) = self.measurements.get(&d.msg_id).copied()
                    && let step = seen_step(sent, k, compact)
                    && self.latest_meas.get(&src).is_none_or(|(s, _)| *s <= step)
                {
                    self.latest_meas.insert(src, (step, x));
                }
            } else if let Some((step, cmds)) = self.commands.get(&d.msg_id)
                && self.latest_cmd.get(&d.dst).is_none_or(|s| *s < *step)
                && let Some((_, tau)) = cmds.iter().find(|(v, _)| *v == d.dst)
            {
                self.latest_cmd.insert(d.dst, *step);
                self.arrived_cmd.push((d.dst, *step, auv_plant::Input::new(tau[0], tau[1], tau[2])));
            }
        }
        let horizon = k.saturating_sub((600.0 / self.ts) as u64);
        self.measurements.retain(|_, (_, s, _, _)| *s >= horizon);
        self.commands.retain(|_, (s, _)| *s >= horizon);
        self.latest_meas
            .iter()
            .filter(|(_, (s, _))| k - s.min(&k) <= max_age)
            .map(|(v, (s, x))| MeasuredState { vehicle: *v, age: k - (*s).min(k), state: *x })
            .collect()
    }

    /// The command each vehicle applies at step k: the newest that has reached it while it is valid
    /// (computed for a step at most `validity` steps ago), otherwise its safe local law `safe` (lane
    /// tracking, [`crate::runner::SafeLaw`]; `u_star`, the mission's feed-forward, for a vehicle missing from
    /// it). A stale correction held for a whole outage drove the team further off than no correction at all;
    /// u^* alone (the law before) let the single-leader team drift 32 m off in 40 s.
    pub fn commands_in_effect(
        &mut self,
        k: u64,
        safe: &[(VehicleId, auv_plant::Input)],
        u_star: auv_plant::Input,
    ) -> Vec<(VehicleId, auv_plant::Input)> {
        for (v, step, u) in self.arrived_cmd.drain(..) {
            self.current.insert(v, (step, u));
        }
        let fallback = |v: &VehicleId| safe.iter().find(|(id, _)| id == v).map_or(u_star, |(_, u)| *u);
        let valid = |v: &VehicleId, c: Option<&(u64, auv_plant::Input)>| match c {
            Some((step, u)) if k.saturating_sub(*step) <= self.validity => *u,
            _ => fallback(v),
        };
        self.ids.iter().map(|v| (*v, valid(v, self.current.get(v)))).collect()
    }

    /// Whether node `idx` (vehicles in team order, then the vessel) of the N + 1 modems offers at step k.
    fn turn(&self, k: u64, idx: usize) -> bool {
        let node = self.ids.get(idx).copied().unwrap_or(self.vessel);
        self.schedule.turn(&self.channel, self.ts, k, node, idx, self.ids.len() + 1)
    }

    /// Offers the central unit's commands of step k as one broadcast frame from the vessel (on the vessel's
    /// turn; nothing when there are no commands).
    pub fn downlink(&mut self, k: u64, commands: &[(VehicleId, auv_plant::Input)]) {
        if commands.is_empty() || !self.turn(k, self.ids.len()) {
            return;
        }
        let m = self.tau_max;
        let cmds: Vec<(VehicleId, [f64; 3])> = commands
            .iter()
            .map(|(v, u)| (*v, [u[0].clamp(-m[0], m[0]), u[1].clamp(-m[1], m[1]), u[2].clamp(-m[2], m[2])]))
            .collect();
        let Ok(bytes) = frame::encode_commands(self.vessel, k, &cmds) else {
            self.unencodable += 1;
            return;
        };
        let Ok((_, _, back)) = frame::decode_commands(&bytes) else {
            self.unencodable += 1;
            return;
        };
        let msg_id = (k << 17) | (1 << 16) | u64::from(self.vessel.get());
        if self.offer(k, self.vessel, bytes.len(), msg_id) {
            self.commands.insert(msg_id, (k, back));
        }
    }

    /// The figures for metrics.json (uplinks vehicle → vessel and the downlink vessel → vehicle).
    pub fn report(&self) -> LinkReport {
        // Vehicle-to-vehicle receptions of the broadcasts are not links of this scheme.
        let counts = (self.too_large, self.largest, self.unencodable);
        channel_report(&self.channel, counts, |src, dst| src == self.vessel || dst == self.vessel)
    }
}

#[cfg(test)]
#[path = "links_tests.rs"]
mod tests;
