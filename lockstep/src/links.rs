//! The acoustic link layer of a run: the pure channel engine of `auv_agents::link` fed with every unit's
//! share, in lockstep sim time, with distances from the plant's ground truth.
//!
//! Step k: [`LinkLayer::receive`] advances the channel to k·T_s and hands out what has arrived (each share
//! keeps its send step, so the controller sees its age); after the units have decided,
//! [`LinkLayer::transmit`] offers their shares at k·T_s in vehicle order. Every receiver of a distributed
//! run holds its own copy of the same engine and feeds it the same transmissions, so all copies agree with
//! the in-process run packet for packet; each copy keeps the deliveries addressed to its own vehicle.

pub use crate::payload::{encode_share, fit_to_payload, frame_len, leader_turn};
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

/// When a vehicle offers its share (resolved from `links.share_period` or the profile's documented period).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ShareSchedule {
    /// Every n ≥ 1 steps; node i of N offers at the steps ≡ i·n/N (mod n), so that half-duplex modems are
    /// not all transmitting (and deaf) at the same moment.
    Every(u64),
    /// Once per own TDMA slot, at the step in which the slot begins: the share goes on air at most one
    /// sampling time old, whatever the length of the TDMA cycle.
    Slots,
}

impl ShareSchedule {
    /// Refuses slots on a channel without TDMA.
    fn check(self, channel: &AcousticChannel) -> Result<(), String> {
        if self == Self::Slots && channel.tdma_frame_s().is_none() {
            return Err(format!("share period \"slot\" needs a TDMA profile and {} has none", channel.profile().name));
        }
        Ok(())
    }

    /// Whether node `idx` of `nodes` (`node` on `channel`) offers at step k.
    fn turn(self, channel: &AcousticChannel, ts: f64, k: u64, node: VehicleId, idx: usize, nodes: usize) -> bool {
        match self {
            Self::Every(n) => {
                let n = n.max(1);
                k % n == idx as u64 * n / nodes.max(1) as u64
            }
            Self::Slots => channel.slot_begins_in(node, k as f64 * ts, (k + 1) as f64 * ts).unwrap_or(false),
        }
    }
}

/// Event-triggered sharing ([links.trigger]): on its turns a vehicle offers its share only when the share
/// carries something its neighbours lack (a gain message, a new Γ̂ or leader hop count), when `heartbeat_steps`
/// have passed since its last offer, or when its position x_j(k) lies more than `threshold` from where its
/// neighbours predict it: its last offered state carried forward with the model and its shared plan, as
/// [`auv_agents::mpc::neighbours::TeamKnowledge::estimate`] does, x(t+1) = A x + B (u^* + δu(t)).
#[derive(Debug, Clone, PartialEq)]
pub struct Trigger {
    /// Position deviation [m] that triggers a share.
    pub threshold: f64,
    /// Longest gap between two offers [steps].
    pub heartbeat_steps: u64,
    /// The prediction model (A, B).
    pub model: auv_plant::Discretization,
    /// The mission's feed-forward u^*.
    pub u_star: auv_plant::Input,
}

/// What a sender last offered under a trigger.
#[derive(Debug, Clone)]
struct LastOffer {
    step: u64,
    share: Share,
}

impl Trigger {
    /// Where the neighbours put the sender at step k, from its last offer.
    fn predicted(&self, last: &LastOffer, k: u64) -> Option<auv_plant::State> {
        let mut x = auv_plant::State::from(last.share.state?);
        for t in last.step..k {
            let h = usize::try_from(t - last.step).unwrap_or(usize::MAX);
            let plan = &last.share.plan;
            let du = match plan.len() {
                0 => [0.0; 3],
                n if h <= n => plan[h.min(n - 1)],
                _ => [0.0; 3],
            };
            let g = auv_plant::Input::from(last.share.gamma_hat.unwrap_or([1.0; 3]));
            x = self.model.a * x + self.model.b * (self.u_star + auv_plant::Input::from(du).component_mul(&g));
        }
        Some(x)
    }

    /// Whether `share` at step k is worth offering, given the last offer.
    fn fires(&self, last: Option<&LastOffer>, k: u64, share: &Share) -> bool {
        let Some(last) = last else { return true };
        if k.saturating_sub(last.step) >= self.heartbeat_steps
            || share.gains.is_some()
            || share.gamma_hat != last.share.gamma_hat
            || share.leader.map(|l| l.hops) != last.share.leader.map(|l| l.hops)
        {
            return true;
        }
        match (share.state, self.predicted(last, k)) {
            (Some(x), Some(p)) => (x[0] - p[0]).hypot(x[1] - p[1]) > self.threshold,
            _ => true,
        }
    }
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
        let limit = self.channel.profile().payload_limit();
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
        let horizon = k.saturating_sub((600.0 / self.ts) as u64);
        self.in_flight.retain(|id, _| (id >> 16) >= horizon);
        r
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
/// across the profile's range, 1500 m without one) plus one step. The centralized schemes' commands are feedback designed for one
/// sampling time; held for a command period (4 s on EvoLogics) they drove the single-leader team 30–75 m
/// off, where the vehicles' safe law alone keeps it. A command is used while fresh, then the safe law takes
/// over.
fn default_command_validity(channel: &AcousticChannel, n: usize, ts: f64) -> u64 {
    let p = channel.profile();
    let airtime = channel.airtime(6 + 8 * n).or_else(|| p.max_airtime()).unwrap_or(0.0);
    let reach = match p.propagation {
        auv_agents::link::Propagation::Fixed { delay_s } => delay_s,
        auv_agents::link::Propagation::Distance => {
            p.range_m.filter(|r| r.is_finite()).unwrap_or(1500.0) / p.sound_speed_mps
        }
    };
    ((airtime + p.processing_s + reach) / ts).ceil() as u64 + 1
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
            Some((step, u)) if k.saturating_sub(*step) < self.validity => *u,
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
mod tests {
    use super::*;
    use auv_agents::controller::Share;

    /// Every vehicle of `ids` (on a line, 1 m apart) offers state `x` at every step of `steps`; returns what
    /// reached the first, with the step it arrived by.
    fn run_team(l: &mut LinkLayer, ids: &[VehicleId], x: [f64; 6], steps: u64) -> Vec<(Arrival, u64)> {
        let mut got = Vec::new();
        for k in 0..steps {
            l.set_positions(k, ids.iter().map(|v| (*v, (0.0, f64::from(v.get())))));
            for id in ids {
                l.transmit(k, *id, Share { state: Some(x), ..Share::default() }).unwrap();
            }
            got.extend(l.receive(k + 1).into_iter().filter(|a| a.dst == ids[0]).map(|a| (a, k + 1)));
        }
        got
    }

    /// Event-triggered sharing: a vehicle at rest where its neighbours predict it offers its first share,
    /// then nothing until the heartbeat; a 0.15 m jump (threshold 0.1 m), a new Γ̂ or a gain message sends at
    /// once. Breaking the prediction (a share on every turn) fails the counts.
    #[test]
    fn the_trigger_offers_only_what_the_neighbours_cannot_predict() {
        let ids: Vec<VehicleId> = (1..=2).map(|i| VehicleId::new(i).unwrap()).collect();
        let model = auv_plant::zoh(&auv_plant::VehicleParams::default(), &auv_plant::OperatingPoint::default(), 0.2);
        let trigger = Trigger { threshold: 0.1, heartbeat_steps: 25, model, u_star: auv_plant::Input::zeros() };
        let mut l = LinkLayer::new(load_profile("ideal").unwrap(), &ids, 1, 0.2, ShareSchedule::Every(1))
            .unwrap()
            .with_trigger(Some(trigger));
        let mut sent = Vec::new();
        for k in 0..60u64 {
            l.set_positions(k, ids.iter().map(|v| (*v, (0.0, f64::from(v.get())))));
            let x = if k >= 40 { [0.15, 0.0, 0.0, 0.0, 0.0, 0.0] } else { [0.0; 6] };
            let gamma_hat = (k >= 50).then_some([0.7, 1.0, 1.0]);
            l.transmit(k, ids[0], Share { state: Some(x), gamma_hat, ..Share::default() }).unwrap();
            sent.extend(l.receive(k + 1).into_iter().filter(|a| a.dst == ids[1]).map(|a| a.sent_step));
        }
        // First share, heartbeat at 25, the jump at 40, the new Γ̂ at 50.
        assert_eq!(sent, [0, 25, 40, 50]);
        let r = l.report(None);
        assert_eq!((r.totals.offered, r.held_back), (4, 56));
    }

    /// On the M64 (8 B packets, 1 s TDMA slots in team order) with `ShareSchedule::Slots`, each vehicle offers
    /// once per 5 s cycle, at the step its slot begins, and the state goes as the 8-byte compact frame: it
    /// arrives after the 0.5 s packet, rounded to the frame's 0.05 m. Off slots nothing is offered. A compact
    /// frame older than 64 steps would be taken for a newer one (checked on `seen_step`).
    #[test]
    fn slot_shares_go_fresh_in_the_compact_frame() {
        let ids: Vec<VehicleId> = (1..=5).map(|i| VehicleId::new(i).unwrap()).collect();
        let mut profile = load_profile("wl-m64").unwrap();
        profile.loss = Default::default();
        let mut l = LinkLayer::new(profile, &ids, 1, 0.2, ShareSchedule::Slots).unwrap();
        let mut seen = Vec::new();
        for (a, at) in run_team(&mut l, &ids, [10.02, -3.0, 0.1, 0.5, 0.0, 0.0], 50) {
            seen.push((a.src.get(), a.sent_step, at));
            let got = a.share.state.unwrap();
            assert!((got[0] - 10.0).abs() < 1e-9 && (got[3] - 0.5).abs() < 0.02, "{got:?}");
        }
        // Vehicle i's slot begins at (i − 1) s of each 5 s cycle: steps 5(i − 1) + 25c; it arrives 0.5 s
        // (and a few metres of propagation) later, 3 steps on.
        let want: Vec<(u16, u64, u64)> = (0..2)
            .flat_map(|c| {
                (2..=5u16).map(move |i| (i, 5 * u64::from(i - 1) + 25 * c, 5 * u64::from(i - 1) + 25 * c + 3))
            })
            .collect();
        let mut got = seen.clone();
        got.sort_by_key(|s| (s.1, s.0));
        assert_eq!(got, want);
        let r = l.report(None);
        assert_eq!((r.largest_share_bytes, r.too_large), (8, 0));
        assert_eq!(r.totals.offered, 2 * 5 * 4, "one share per vehicle and cycle, 4 receivers each");
        assert_eq!(seen_step(100, 163, true), 100);
        assert_eq!(seen_step(100, 164, true), 164);
        assert_eq!(seen_step(100, 164, false), 100);
        // "slot" on a profile without TDMA is refused.
        assert!(LinkLayer::new(load_profile("evologics-s2c-im").unwrap(), &ids, 1, 0.2, ShareSchedule::Slots).is_err());
    }

    /// The default command validity: EvoLogics, five vehicles: a 46 B frame is 0.661 s on air, 0.05 s of
    /// processing, 0.667 s across the 1000 m range: 1.378 s, 7 steps, plus one.
    #[test]
    fn a_command_is_valid_while_it_can_still_be_on_its_way() {
        let ids: Vec<VehicleId> = (1..=5).map(|i| VehicleId::new(i).unwrap()).collect();
        let ch = AcousticChannel::new(load_profile("evologics-s2c-im").unwrap(), &ids, 1).unwrap();
        assert_eq!(default_command_validity(&ch, 5, 0.2), 8);
        // The M64's table frame (8 B) is all a packet can be: 0.5 s + 200 m → 4 steps, plus one.
        let ch = AcousticChannel::new(load_profile("wl-m64").unwrap(), &ids, 1).unwrap();
        assert_eq!(default_command_validity(&ch, 5, 0.2), 5);
        // Ideal timing with a loss rate: no delay at all, so a command serves the step it was computed for.
        let mut lossy = load_profile("ideal").unwrap();
        lossy.loss.bernoulli = 0.3;
        let ch = AcousticChannel::new(lossy, &ids, 1).unwrap();
        assert_eq!(default_command_validity(&ch, 5, 0.2), 1);
    }

    /// With `ShareSchedule::Every(5)` each of 5 agents offers one share per 5 steps, each on a step of its own (the
    /// half-duplex modems take turns); what arrives is the share as its frame carries it (f32).
    #[test]
    fn agents_take_turns_and_receive_the_framed_share() {
        let ids: Vec<VehicleId> = (1..=5).map(|i| VehicleId::new(i).unwrap()).collect();
        let mut l = LinkLayer::new(load_profile("ideal").unwrap(), &ids, 1, 0.2, ShareSchedule::Every(5)).unwrap();
        let mut sent_at = vec![Vec::new(); 5];
        for (a, _) in run_team(&mut l, &ids, [0.1, 0.2, 0.3, 1.0 / 3.0, 0.0, 0.0], 20) {
            sent_at[ids.iter().position(|v| *v == a.src).unwrap()].push(a.sent_step);
            assert_eq!(a.share.state.unwrap()[3], f64::from((1.0f64 / 3.0) as f32));
        }
        assert!(sent_at[0].is_empty(), "no self-delivery");
        for (i, steps) in sent_at.iter().enumerate().skip(1) {
            let want: Vec<u64> = (0..4).map(|c| c * 5 + i as u64).collect();
            assert_eq!(steps, &want, "agent {} sends at its own phase", i + 1);
        }
        let r = l.report(None);
        assert_eq!(r.totals.offered, 4 * 5 * 4, "4 shares per agent, 4 receivers each");
        assert_eq!(r.largest_share_bytes, 30);
    }

    /// The vessel's links: none on the ideal profile; otherwise measurements arrive with their age, commands
    /// take effect when their frame has reached the vehicle (u^* before), saturated to the vehicle limits.
    #[test]
    fn vessel_links_delay_measurements_and_commands() {
        let ids: Vec<VehicleId> = (1..=2).map(|i| VehicleId::new(i).unwrap()).collect();
        assert!(
            VesselLink::new(load_profile("ideal").unwrap(), &ids, 1, 0.2, ShareSchedule::Every(1), Some(2), [400.0; 3])
                .unwrap()
                .is_none()
        );
        let slow = LinkProfile::from_toml_str(
            "name = \"slow\"\nmax_payload = 64\nairtime = { preamble_s = 0.3 }\npropagation = { model = \"fixed\", delay_s = 0.0 }\n\
             half_duplex = false\ncollisions = \"none\"\n",
        )
        .unwrap();
        let mut v =
            VesselLink::new(slow.clone(), &ids, 1, 0.2, ShareSchedule::Every(1), Some(5), [400.0; 3]).unwrap().unwrap();
        let xy: Vec<_> = ids.iter().map(|i| (*i, (0.0, f64::from(i.get())))).collect();
        let meas = |k: u64| -> Vec<MeasuredState> {
            ids.iter()
                .map(|i| MeasuredState { vehicle: *i, age: 0, state: auv_plant::State::repeat(k as f64) })
                .collect()
        };
        let u_star = auv_plant::Input::new(170.0, 0.0, 0.0);
        assert!(v.uplink(0, &xy, &meas(0), 10).is_empty(), "0.3 s on air: nothing at t = 0");
        assert_eq!(v.commands_in_effect(0, &[], u_star), vec![(ids[0], u_star), (ids[1], u_star)]);
        v.downlink(
            0,
            &[(ids[0], auv_plant::Input::new(900.0, 1.0, 2.0)), (ids[1], auv_plant::Input::new(1.0, 1.0, 1.0))],
        );
        let _ = v.uplink(1, &xy, &meas(1), 10);
        let known = v.uplink(2, &xy, &meas(2), 10);
        assert_eq!(known.len(), 2);
        // Step 0 arrived at 0.3 s; step 1 waits for the modem (busy until 0.3 s) and arrives at 0.6 s.
        assert!(known.iter().all(|m| m.age == 2 && m.state[0] == 0.0), "{known:?}");
        assert!(v.uplink(3, &xy, &meas(3), 10).iter().all(|m| m.age == 2 && m.state[0] == 1.0));
        let now = v.commands_in_effect(3, &[], u_star);
        assert_eq!(now[0].1, auv_plant::Input::new(400.0, 1.0, 2.0), "saturated to the vehicle's 400 N");
        assert_eq!(now[1].1, auv_plant::Input::new(1.0, 1.0, 1.0));
        // The step-0 command is valid for 5 steps: applied at step 4, the safe law u^* from step 5 on.
        assert_eq!(v.commands_in_effect(4, &[], u_star)[1].1, auv_plant::Input::new(1.0, 1.0, 1.0));
        assert_eq!(v.commands_in_effect(5, &[], u_star), vec![(ids[0], u_star), (ids[1], u_star)]);
        let reserved = [VehicleId::new(999).unwrap()];
        assert!(VesselLink::new(slow, &reserved, 1, 0.2, ShareSchedule::Every(1), Some(5), [400.0; 3]).is_err());
    }
}
