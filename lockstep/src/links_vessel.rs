//! The acoustic links of a centralized scheme: the support vessel's uplink of measurements and downlink of
//! commands ([`VesselLink`]), on the same channel engine as the agents' links.

use super::{LinkReport, ShareSchedule, channel_report, distance, encode_share, seen_step};
use auv_agents::controller::{MeasuredState, Share};
use auv_agents::link::{AcousticChannel, SendError, frame};
use auv_plant::VehicleId;
use std::collections::BTreeMap;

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
pub(super) fn default_command_validity(channel: &AcousticChannel, n: usize, ts: f64) -> u64 {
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
    /// The vessel's links of the vehicles `ids` on `channel`, the vessel node `vessel` among them (built by
    /// the run's link setup, `LinkSetup::vessel`).
    pub(crate) fn from_channel(
        channel: AcousticChannel,
        vessel: VehicleId,
        (ids, ts, schedule): (&[VehicleId], f64, ShareSchedule),
        tau_max: [f64; 3],
        validity: Option<u64>,
    ) -> Self {
        let validity = validity.unwrap_or_else(|| default_command_validity(&channel, ids.len(), ts));
        Self {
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
        }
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
