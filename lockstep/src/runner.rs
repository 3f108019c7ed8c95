//! The lockstep loop, in two halves that every runtime shares, and the in-process runner built from them.
//!
//! - [`PlantLoop`] is the plant's side of step k: it hands out the measurements of step k, takes one
//!   command per vehicle (a missing one holds the previous command, counted), records, integrates to k+1.
//! - [`UnitDriver`] is one control unit's side: it delivers FDI reports at t_f + t_d, builds the
//!   [`Observation`], times the controller's step and turns the decision into commands and a share.
//!
//! [`run`] wires them together in one process with ideal links (a share sent at step k−1 is received at
//! step k with age 1). The Zenoh runtime uses the same two halves across processes, which is why both give
//! the same trajectories for the same scenario and seed.

use crate::config::Resolved;
use crate::links::LinkLayer;
pub use crate::run_error::RunError;
use crate::stats::RunStats;
pub use crate::vessel::{SafeLaw, Vessel};
use auv_agents::controller::{ControlUnit, Controller, MeasuredState, Observation, Received, Share};
use auv_agents::fdi::{EstimatedFdi, FaultEstimate, FdiEmulator, FdiMode};
use auv_agents::stats::{FdiEvent, UnitStats};
use auv_agents::{FormationGraph, SchemeKind, VirtualLeader};
use auv_plant::metrics::{Metrics, Recording, Sample};
use auv_plant::{Input, PlantError, TeamSim, VehicleId};
use std::collections::BTreeMap;
use std::time::Instant;

/// What a run produced.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// Scheme that ran.
    pub scheme: SchemeKind,
    /// Vehicle ids in team order.
    pub ids: Vec<VehicleId>,
    /// The recording (ground truth, references, commands).
    pub recording: Recording,
    /// Run-time figures.
    pub stats: RunStats,
    /// The measures, when the run completed.
    pub metrics: Option<Metrics>,
    /// Why the run stopped early, if it did (the recording holds everything up to that point).
    pub failure: Option<PlantError>,
    /// The first controller error, if any step failed.
    pub first_control_error: Option<String>,
    /// Network figures, when the run went over Zenoh.
    pub network: Option<crate::stats::NetStats>,
    /// Acoustic link figures.
    pub links: Option<crate::links::LinkReport>,
    /// Hardware-in-the-loop figures, per vehicle.
    pub hil: Option<Vec<crate::stats::HilVehicleReport>>,
}

/// The plant's half of the lockstep loop.
pub struct PlantLoop {
    sim: TeamSim,
    leader: VirtualLeader,
    resolved: Resolved,
    ids: Vec<VehicleId>,
    held: Vec<Input>,
    recording: Recording,
    stats: RunStats,
    failure: Option<PlantError>,
    wall: Instant,
}

impl PlantLoop {
    /// A plant at step 0.
    pub fn new(r: &Resolved) -> Result<Self, RunError> {
        let sim = TeamSim::new(r.plant.clone(), r.initial.clone())?;
        Ok(Self {
            sim,
            leader: VirtualLeader::new(r.design.model.clone(), r.design.leader_initial, r.design.u_star),
            ids: r.ids.clone(),
            held: vec![r.design.u_star; r.ids.len()],
            recording: Recording { u_star: r.design.u_star, samples: Vec::with_capacity(r.steps as usize + 1) },
            stats: RunStats::default(),
            failure: None,
            wall: Instant::now(),
            resolved: r.clone(),
        })
    }

    /// Current step k.
    pub fn step_index(&self) -> u64 {
        self.sim.step_index()
    }

    /// Whether another step is due (not at the end and not failed).
    pub fn running(&self) -> bool {
        self.failure.is_none() && self.sim.step_index() < self.resolved.steps
    }

    /// The measurements of step k, one per vehicle.
    pub fn measurements(&self) -> Vec<MeasuredState> {
        self.sim
            .measurements()
            .iter()
            .zip(&self.ids)
            .map(|(m, id)| MeasuredState { vehicle: *id, age: 0, state: m.state })
            .collect()
    }

    /// Ground truth of step k.
    pub fn truth(&self) -> &[auv_plant::State] {
        self.sim.truth()
    }

    /// Applies step k's commands (`None` holds the previous one), records and integrates to k+1.
    pub fn apply(&mut self, fresh: &[Option<Input>]) {
        let n = self.ids.len();
        let k = self.sim.step_index();
        for (i, f) in fresh.iter().enumerate().take(n) {
            match f {
                Some(u) => self.held[i] = *u,
                None => self.stats.held_commands += 1,
            }
        }
        self.record();
        self.stats.steps += 1;
        let next = self.leader.at(k + 1);
        let reference: Vec<auv_plant::State> =
            (0..n).map(|i| self.resolved.design.formation.desired(i, &next)).collect();
        if let Err(e) = self.sim.step(&self.held).and_then(|_| self.sim.check_tracking(&reference)) {
            self.failure = Some(e);
        }
    }

    /// Records the current step: ground truth, the formation's reference x_i^*(k) and the commands in
    /// effect (saturated, before faults).
    fn record(&mut self) {
        let xstar = self.leader.at(self.sim.step_index());
        let formation = &self.resolved.design.formation;
        let reference = (0..self.ids.len()).map(|i| formation.desired(i, &xstar)).collect();
        let v = &self.resolved.plant.vehicle;
        let command = self.held.iter().map(|u| v.saturate(u)).collect();
        self.recording.samples.push(Sample {
            t: self.sim.time(),
            truth: self.sim.truth().to_vec(),
            reference,
            command,
        });
    }

    /// Closes the recording, merges the units' statistics and computes the metrics.
    pub fn finish(
        mut self,
        scheme: SchemeKind,
        units: UnitStats,
        first_control_error: Option<String>,
    ) -> Result<RunOutput, RunError> {
        if self.failure.is_none() {
            self.record();
        }
        let mut stats = self.stats;
        stats.set_units(units);
        let metrics = match self.failure {
            None => Some(Metrics::compute(&self.recording, &self.resolved.window)?),
            Some(_) => None,
        };
        stats.wall_time = self.wall.elapsed().as_secs_f64();
        Ok(RunOutput {
            scheme,
            ids: self.ids,
            recording: self.recording,
            stats,
            metrics,
            failure: self.failure,
            first_control_error,
            network: None,
            links: None,
            hil: None,
        })
    }
}

/// What one unit's step produced.
#[derive(Debug, Clone, Default)]
pub struct UnitStep {
    /// Commands by vehicle.
    pub commands: Vec<(VehicleId, Input)>,
    /// The share to broadcast (agents only).
    pub share: Option<Share>,
    /// The step's error, if it failed (the vehicle then holds its previous command).
    pub error: Option<String>,
}

/// One control unit's half of the lockstep loop.
pub struct UnitDriver {
    controller: Box<dyn Controller>,
    fdi: Option<FdiEmulator>,
    /// `fdi.mode = "estimated"`: the estimated FDI of every vehicle this unit controls (an agent its own, the
    /// central unit every vehicle), fed with their fresh measurements and the commands applied.
    estimated: BTreeMap<VehicleId, EstimatedFdi>,
    fdi_delay: f64,
    ids: Vec<VehicleId>,
    ts: f64,
    max_age: u64,
    t_prev: Option<f64>,
    /// What this unit counted itself (the controller's design figures are added by [`UnitDriver::stats`]).
    counted: UnitStats,
    /// The first error this unit met.
    pub first_error: Option<String>,
}

impl UnitDriver {
    /// Wraps `controller`; FDI reports are delivered only when the scenario accommodates faults.
    pub fn new(controller: Box<dyn Controller>, r: &Resolved) -> Self {
        let sec = &r.scenario.fdi;
        let fdi = (sec.accommodate && sec.mode == FdiMode::Emulated).then(|| r.fdi_emulator());
        let mut estimated = BTreeMap::new();
        if sec.accommodate && sec.mode == FdiMode::Estimated {
            let watched: Vec<VehicleId> = match controller.unit() {
                ControlUnit::Central => r.ids.clone(),
                ControlUnit::Agent(id) => vec![id],
            };
            for v in watched {
                let e = EstimatedFdi::new(v, r.plant.vehicle.clone(), r.plant.ts, sec.estimator, sec.detector);
                estimated.insert(v, e);
            }
        }
        Self {
            controller,
            fdi,
            estimated,
            fdi_delay: r.scenario.fdi.delay,
            ids: r.ids.clone(),
            ts: r.plant.ts,
            max_age: r.links.max_age_steps,
            t_prev: None,
            counted: UnitStats::default(),
            first_error: None,
        }
    }

    /// This unit's statistics: its own counters and the controller's design figures (initial design, then
    /// after every redesign).
    pub fn stats(&self) -> UnitStats {
        let mut s = self.counted.clone();
        s.add(&self.controller.design_report());
        s
    }

    /// The fault estimates the controller took so far, in the order it took them.
    pub fn fdi_events(&self) -> &[FdiEvent] {
        &self.counted.fdi_events
    }

    /// Turns the emulated FDI off: estimates come from outside through [`UnitDriver::deliver`] (the feedback
    /// FDI of a hardware-in-the-loop run).
    pub fn disable_emulated_fdi(&mut self) {
        self.fdi = None;
    }

    /// The estimated FDI of each vehicle this unit watches (`fdi.mode = "estimated"`; empty otherwise).
    pub fn estimated_fdi(&self) -> &BTreeMap<VehicleId, EstimatedFdi> {
        &self.estimated
    }

    /// Tells the estimated FDI the commands the vehicles really applied at step k, where they differ from
    /// what this unit decided (a centralized scheme over an acoustic link: the vessel's command while valid,
    /// the safe law's otherwise).
    pub fn applied(&mut self, k: u64, commands: &[(VehicleId, Input)]) {
        for (id, u) in commands {
            if let Some(e) = self.estimated.get_mut(id) {
                e.commanded(k, u);
            }
        }
    }

    /// Delivers a fault estimate to the controller before step k (online redesign) and records it.
    pub fn deliver(&mut self, k: u64, est: &FaultEstimate) {
        match self.controller.on_fault_estimate(est) {
            Ok(()) => {
                self.counted.fdi_deliveries += 1;
                self.counted.fdi_events.push(FdiEvent {
                    vehicle: est.vehicle.get(),
                    step: k,
                    gamma_hat: est.gamma_hat,
                    delay: est.delay,
                });
            }
            Err(e) => {
                self.first_error.get_or_insert_with(|| format!("step {k}: FDI redesign: {e}"));
            }
        }
    }

    /// The controller this unit drives (for inspection: its design report, its gains).
    pub fn controller(&self) -> &dyn Controller {
        self.controller.as_ref()
    }

    /// Where the unit runs.
    pub fn unit(&self) -> ControlUnit {
        self.controller.unit()
    }

    /// The measurements and neighbour shares this unit uses at step k: `shares` is what has reached it
    /// (sender → (send step, share)); shares older than the scenario's `links.max_age` count as absent.
    pub fn inputs(
        &mut self,
        graph: &FormationGraph,
        k: u64,
        measured: &[MeasuredState],
        shares: &BTreeMap<VehicleId, (u64, Share)>,
    ) -> (Vec<MeasuredState>, Vec<Received>) {
        match self.unit() {
            ControlUnit::Central => (measured.to_vec(), Vec::new()),
            ControlUnit::Agent(id) => {
                let i = graph.index_of(id).unwrap_or(0);
                let neighbours = graph.neighbours(i);
                let received: Vec<Received> = neighbours
                    .iter()
                    .filter_map(|&j| {
                        let from = graph.ids()[j];
                        shares.get(&from).and_then(|(sent, share)| {
                            let age = k.saturating_sub(*sent);
                            (age <= self.max_age).then(|| Received { from, age, share: share.clone() })
                        })
                    })
                    .collect();
                // A scheme whose agents share nothing (lqr) expects nothing: no absence to count.
                if k > 0 && self.counted.messages_offered > 0 {
                    self.counted.absent_neighbour_steps += (neighbours.len() - received.len()) as u64;
                }
                (measured.iter().filter(|m| m.vehicle == id).copied().collect(), received)
            }
        }
    }

    /// Runs step k: FDI delivery, the controller's step (timed), bookkeeping.
    pub fn step(&mut self, k: u64, measurements: &[MeasuredState], received: &[Received]) -> UnitStep {
        let t = k as f64 * self.ts;
        if let Some(fdi) = &self.fdi {
            let due: Vec<_> = fdi.due(self.t_prev, t).copied().collect();
            for rep in due {
                let Some(vehicle) = self.ids.get(rep.vehicle).copied() else { continue };
                // An agent's FDI module reports its own vehicle; the central unit hears every report.
                let relevant = match self.controller.unit() {
                    ControlUnit::Central => true,
                    ControlUnit::Agent(id) => id == vehicle,
                };
                if relevant {
                    let est = FaultEstimate { vehicle, gamma_hat: rep.gamma_hat, delay: Some(self.fdi_delay) };
                    self.deliver(k, &est);
                }
            }
        }
        self.t_prev = Some(t);
        // The estimated FDI: each watched vehicle's fresh measurement closes the regression of step k−1
        // (a stale or missing one breaks the chain: no regression spans it).
        if !self.estimated.is_empty() {
            let mut decisions = Vec::new();
            for m in measurements.iter().filter(|m| m.age == 0) {
                if let Some(e) = self.estimated.get_mut(&m.vehicle)
                    && let Some(d) = e.measured(k, &m.state)
                {
                    decisions.push(d);
                }
            }
            for d in decisions {
                self.deliver(k, &d);
            }
        }
        let obs = Observation { step: k, measurements, received };
        let started = Instant::now();
        let decision = self.controller.step(&obs);
        self.counted.solve_times.push(started.elapsed().as_secs_f64());
        match decision {
            Ok(d) => {
                self.counted.fallbacks += u64::from(d.fallback);
                let share = match (d.share, self.controller.unit()) {
                    (Some(s), ControlUnit::Agent(_)) => {
                        self.counted.messages_offered += 1;
                        Some(s)
                    }
                    _ => None,
                };
                for (id, u) in &d.commands {
                    if let Some(e) = self.estimated.get_mut(id) {
                        e.commanded(k, u);
                    }
                }
                UnitStep { commands: d.commands, share, error: None }
            }
            Err(e) => {
                self.counted.failed_steps += 1;
                let msg = format!("step {k}: {e}");
                self.first_error.get_or_insert_with(|| msg.clone());
                UnitStep { commands: Vec::new(), share: None, error: Some(msg) }
            }
        }
    }
}

/// Both halves of the lockstep loop in one process, step by step: the plant, every control unit, and the
/// scenario's link profile between the agents. [`run`] drives it to the end; a test can drive it itself
/// and look at what each unit sent ([`Lockstep::step`]) and at the controllers ([`Lockstep::units`]).
pub struct Lockstep<'r> {
    r: &'r Resolved,
    plant: PlantLoop,
    units: Vec<UnitDriver>,
    link: LinkLayer,
    /// What has reached each receiver: dst → src → (send step, share).
    inbox: BTreeMap<VehicleId, BTreeMap<VehicleId, (u64, Share)>>,
    vessel: Option<Vessel>,
}

impl<'r> Lockstep<'r> {
    /// The plant at step 0 and every unit of the scheme, designed.
    pub fn new(r: &'r Resolved) -> Result<Self, RunError> {
        let plant = PlantLoop::new(r)?;
        let units: Vec<UnitDriver> = r.scheme.build(&r.design)?.into_iter().map(|c| UnitDriver::new(c, r)).collect();
        let link = r.links.layer()?;
        let vessel = Vessel::new(r)?;
        Ok(Self { r, plant, units, link, inbox: BTreeMap::new(), vessel })
    }

    /// Whether another step is due.
    pub fn running(&self) -> bool {
        self.plant.running()
    }

    /// Step k the next [`Lockstep::step`] runs.
    pub fn step_index(&self) -> u64 {
        self.plant.step_index()
    }

    /// The control units, in the scheme's order.
    pub fn units(&self) -> &[UnitDriver] {
        &self.units
    }

    /// The control units, to deliver fault estimates from outside before the next step
    /// ([`UnitDriver::deliver`]).
    pub fn units_mut(&mut self) -> &mut [UnitDriver] {
        &mut self.units
    }

    /// Runs step k (deliveries, every unit's decision, transmissions, the plant's integration to k+1) and
    /// returns the shares the agents offered to the links at step k, by sender.
    pub fn step(&mut self) -> Vec<(VehicleId, Share)> {
        let r = self.r;
        let graph = &r.design.graph;
        let k = self.plant.step_index();
        let xy: Vec<(VehicleId, (f64, f64))> =
            r.ids.iter().zip(self.plant.truth()).map(|(id, x)| (*id, (x[0], x[1]))).collect();
        self.link.set_positions(k, xy.iter().copied());
        for a in self.link.receive(k) {
            file_arrival(self.inbox.entry(a.dst).or_default(), a.src, a.sent_step, a.share);
        }
        let mut measured = self.plant.measurements();
        if let Some(v) = &mut self.vessel {
            measured = v.uplink(k, &xy, &measured);
        }
        let mut fresh: Vec<Option<Input>> = vec![None; r.ids.len()];
        let mut sent = Vec::new();
        let empty = BTreeMap::new();
        for u in self.units.iter_mut() {
            let mine = match u.unit() {
                ControlUnit::Agent(id) => self.inbox.get(&id).unwrap_or(&empty),
                ControlUnit::Central => &empty,
            };
            let (own, received) = u.inputs(graph, k, &measured, mine);
            let out = u.step(k, &own, &received);
            let commands = match (&mut self.vessel, u.unit()) {
                (Some(v), ControlUnit::Central) => {
                    let applied = v.downlink(k, &out.commands);
                    u.applied(k, &applied);
                    applied
                }
                _ => out.commands,
            };
            for (id, cmd) in commands {
                if let Some(i) = graph.index_of(id) {
                    fresh[i] = Some(cmd);
                }
            }
            if let (Some(s), ControlUnit::Agent(id)) = (out.share, u.unit()) {
                sent.push((id, s));
            }
        }
        sent.sort_by_key(|(id, _)| *id);
        for (id, s) in &sent {
            let _ = self.link.transmit(k, *id, s.clone());
        }
        self.plant.apply(&fresh);
        sent
    }

    /// Closes the run: merges the units' statistics, computes the metrics, reports the links.
    pub fn finish(self) -> Result<RunOutput, RunError> {
        let mut totals = UnitStats::default();
        let mut first_error = None;
        for u in &self.units {
            totals.add(&u.stats());
            if first_error.is_none() {
                first_error.clone_from(&u.first_error);
            }
        }
        let mut out = self.plant.finish(self.r.scheme, totals, first_error)?;
        out.links = Some(match &self.vessel {
            Some(v) => v.report(),
            None => self.link.report(None),
        });
        Ok(out)
    }
}

/// Files a share that reached a receiver: a sender's share replaces the one kept for it unless it was sent
/// earlier (a late arrival of an older share never overwrites a newer one).
fn file_arrival(slot: &mut BTreeMap<VehicleId, (u64, Share)>, src: VehicleId, sent_step: u64, share: Share) {
    if slot.get(&src).is_none_or(|(sent, _)| *sent <= sent_step) {
        slot.insert(src, (sent_step, share));
    }
}

/// Runs the resolved scenario in one process (the `--in-process-direct` path), with the scenario's link
/// profile between the agents.
pub fn run(r: &Resolved) -> Result<RunOutput, RunError> {
    let mut l = Lockstep::new(r)?;
    while l.running() {
        l.step();
    }
    l.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{DEFAULT_SCENARIO, Scenario};
    use auv_agents::controller::Decision;

    /// A 3-hour survey at 1 m/s ends 10.8 km from the origin, beyond `divergence_limit` = 1e4: divergence is
    /// judged on the tracking error, so the mission completes and stays in formation.
    #[test]
    fn a_three_hour_mission_completes_in_formation() {
        let secs = 3.0 * 3600.0;
        let text = DEFAULT_SCENARIO
            .replace("duration = 40.0", &format!("duration = {secs:?}"))
            .replace("window = [0.0, 40.0]", &format!("window = [{:?}, {secs:?}]", secs - 60.0));
        let r = Scenario::parse(&text).unwrap().resolve(None).unwrap();
        let out = run(&r).unwrap();
        assert!(out.failure.is_none(), "{:?}", out.failure);
        assert_eq!(out.stats.steps, 54_000);
        let last = out.recording.samples.last().unwrap();
        assert!(last.truth.iter().all(|x| x[0] > 1.07e4), "{:?}", last.truth[0]);
        for (x, d) in last.truth.iter().zip(&last.reference) {
            assert!(((x[0] - d[0]).powi(2) + (x[1] - d[1]).powi(2)).sqrt() < 0.5, "{x} vs {d}");
        }
        let m = out.metrics.unwrap();
        assert!(m.j_x.is_finite() && m.j_x < 1.0, "{m:?}");
    }

    /// The chapter-3 scenario cut to `duration` seconds with `extra` TOML appended, for `scheme`.
    fn resolved(extra: &str, duration: f64, scheme: SchemeKind) -> Resolved {
        let text = DEFAULT_SCENARIO
            .replace("duration = 40.0", &format!("duration = {duration:?}"))
            .replace("window = [0.0, 40.0]", &format!("window = [0.0, {duration:?}]"))
            + extra;
        Scenario::parse(&text).unwrap().resolve(Some(scheme)).unwrap()
    }

    /// A 40 % LOE on AUV 2's x axis at 1 s, reported by the emulated FDI 1 s later without error.
    const FAULT: &str = "\n[[faults]]\nvehicle = 2\naxis = \"x\"\nt_f = 1.0\nkind = \"loe\"\nloss = 0.4\n\n[fdi]\naccommodate = true\ndelay = 1.0\nerror = 0.0\n";

    fn run_to_end(ls: &mut Lockstep<'_>) {
        while ls.running() {
            ls.step();
        }
    }

    /// The plant starts from the scenario's initial states, holds a vehicle's previous command when its
    /// fresh one is missing (u^* before any), counts each hold, and stops after the scenario's steps.
    #[test]
    fn the_plant_loop_holds_and_counts_missing_commands() {
        let r = resolved("", 0.4, SchemeKind::MpcSemi);
        let mut p = PlantLoop::new(&r).unwrap();
        assert_eq!(p.truth(), &r.initial[..]);
        assert!(p.running());
        let u = Input::new(10.0, -3.0, 1.0);
        p.apply(&[None, Some(u), None, None, None]);
        assert_eq!(p.stats.held_commands, 4);
        assert_eq!(p.held[1], u);
        assert_eq!(p.held[0], r.design.u_star);
        assert_ne!(p.truth(), &r.initial[..], "the plant moved");
        p.apply(&[Some(u); 5]);
        assert_eq!(p.stats.held_commands, 4, "no hold on the second step");
        assert_eq!((p.step_index(), p.stats.steps), (2, 2));
        assert!(!p.running(), "0.4 s is two steps");
    }

    /// The emulated FDI reaches the faulty vehicle's agent — and no other — at the step of t_f + t_d,
    /// with the lost effectiveness, and is counted; every agent shares a plan every step and reports its
    /// design figures; with the emulated FDI turned off nothing is delivered.
    #[test]
    fn the_emulated_fdi_reaches_the_faulty_vehicles_agent_at_its_step() {
        let r = resolved(FAULT, 3.0, SchemeKind::MpcSemi);
        let mut ls = Lockstep::new(&r).unwrap();
        run_to_end(&mut ls);
        for (i, u) in ls.units().iter().enumerate() {
            let s = u.stats();
            if i == 1 {
                let e = u.fdi_events();
                assert_eq!(e.len(), 1, "{e:?}");
                assert_eq!((e[0].vehicle, e[0].step), (2, 10), "{e:?}: t = 2 s is step 10");
                assert!((e[0].gamma_hat[0] - 0.6).abs() < 1e-12 && e[0].gamma_hat[1] == 1.0, "{e:?}");
                assert_eq!(s.fdi_deliveries, 1);
                assert_eq!(s.redesigns, 1);
            } else {
                assert!(u.fdi_events().is_empty(), "agent {i}: {:?}", u.fdi_events());
                assert_eq!(s.fdi_deliveries, 0);
            }
            assert_eq!(s.messages_offered, 15, "agent {i}: a plan every one of the 15 steps");
            assert!(s.riccati_iterations > 0, "agent {i}: the design's figures are in the stats");
        }
        let mut off = Lockstep::new(&r).unwrap();
        off.units_mut().iter_mut().for_each(UnitDriver::disable_emulated_fdi);
        run_to_end(&mut off);
        assert!(off.units().iter().all(|u| u.fdi_events().is_empty() && u.stats().fdi_deliveries == 0));
    }

    /// What an agent takes from the shares that reached it: its neighbours' only, those no older than
    /// `links.max_age`; absent neighbours are counted from step 1 on, and only once the agent itself shares.
    #[test]
    fn an_agent_takes_its_neighbours_fresh_enough_shares_and_counts_the_absent() {
        let r = resolved("", 1.0, SchemeKind::MpcSemi);
        let mut ls = Lockstep::new(&r).unwrap();
        let graph = r.design.graph.clone();
        let ids = graph.ids().to_vec();
        let max_age = r.links.max_age_steps;
        let k = 10 + max_age;
        let mut shares = BTreeMap::new();
        // Agent 0's neighbours on the ring are vehicles 2 and 5; vehicle 3 is not one.
        shares.insert(ids[1], (k - max_age, Share::default()));
        shares.insert(ids[4], (k - max_age - 1, Share::default()));
        shares.insert(ids[2], (k, Share::default()));
        let measured: Vec<MeasuredState> =
            ids.iter().map(|&v| MeasuredState { vehicle: v, age: 0, state: auv_plant::State::zeros() }).collect();
        let unit = &mut ls.units_mut()[0];
        let (own, received) = unit.inputs(&graph, k, &measured, &shares);
        assert_eq!(own.len(), 1);
        assert_eq!(own[0].vehicle, ids[0]);
        assert_eq!(received.len(), 1, "only vehicle 2's share is a neighbour's and fresh enough");
        assert_eq!((received[0].from, received[0].age), (ids[1], max_age));
        assert_eq!(unit.counted.absent_neighbour_steps, 0, "the agent has shared nothing yet");
        assert_eq!(ls.step_index(), 0);
        ls.step();
        assert_eq!(ls.step_index(), 1);
        let unit = &mut ls.units_mut()[0];
        assert_eq!(unit.counted.messages_offered, 1);
        unit.inputs(&graph, 0, &measured, &BTreeMap::new());
        assert_eq!(unit.counted.absent_neighbour_steps, 0, "step 0 has no shares to miss");
        unit.inputs(&graph, k, &measured, &shares);
        assert_eq!(unit.counted.absent_neighbour_steps, 1, "vehicle 5's share is too old");
    }

    /// The estimated FDI watches each agent's own vehicle and learns from its fresh measurements; the
    /// commands a unit is told were applied (`applied`) are the ones its regression uses.
    #[test]
    fn the_estimated_fdi_learns_from_fresh_measurements_and_the_applied_commands() {
        let extra = "\n[fdi]\naccommodate = true\nmode = \"estimated\"\n";
        let r = resolved(extra, 2.0, SchemeKind::MpcSemi);
        let mut ls = Lockstep::new(&r).unwrap();
        run_to_end(&mut ls);
        for (i, u) in ls.units().iter().enumerate() {
            let own = r.ids[i];
            let watched: Vec<VehicleId> = u.estimated_fdi().keys().copied().collect();
            assert_eq!(watched, vec![own], "agent {i}");
            assert!(u.estimated_fdi()[&own].estimator().updates() >= 9, "agent {i}: one update a fresh step");
        }
        let r = resolved(extra, 2.0, SchemeKind::MpcCentralized);
        let (mut a, mut b) = (Lockstep::new(&r).unwrap(), Lockstep::new(&r).unwrap());
        a.step();
        b.step();
        b.units_mut()[0].applied(0, &[(r.ids[0], Input::new(300.0, 40.0, 5.0))]);
        a.step();
        b.step();
        let gamma = |l: &Lockstep<'_>| l.units()[0].estimated_fdi()[&r.ids[0]].estimator().gamma_raw();
        assert_ne!(gamma(&a), gamma(&b), "the regression of step 0 used the applied command");
        let other = |l: &Lockstep<'_>| l.units()[0].estimated_fdi()[&r.ids[1]].estimator().gamma_raw();
        assert_eq!(other(&a), other(&b), "the other vehicles' regressions are untouched");
    }

    /// A controller that falls back on odd steps and fails at step 3: the unit's bookkeeping of a step.
    #[derive(Debug)]
    struct Scripted(VehicleId);

    impl Controller for Scripted {
        fn unit(&self) -> ControlUnit {
            ControlUnit::Agent(self.0)
        }

        fn step(&mut self, obs: &Observation<'_>) -> Result<Decision, auv_agents::ControlError> {
            if obs.step == 3 {
                return Err(auv_agents::ControlError::MissingMeasurement(self.0, 3));
            }
            Ok(Decision {
                commands: vec![(self.0, Input::zeros())],
                share: Some(Share::default()),
                fallback: obs.step % 2 == 1,
            })
        }
    }

    /// Fallbacks, failed steps and offered shares are counted step by step, the first error is kept with its
    /// step, and a failed step offers nothing.
    #[test]
    fn a_units_step_counts_fallbacks_failures_and_shares() {
        let r = resolved("", 2.0, SchemeKind::MpcSemi);
        let mut u = UnitDriver::new(Box::new(Scripted(r.ids[0])), &r);
        let mut failed = Vec::new();
        for k in 0..6 {
            let step = u.step(k, &[], &[]);
            assert_eq!(step.share.is_some(), k != 3, "step {k}");
            if step.error.is_some() {
                failed.push(k);
            }
        }
        assert_eq!(failed, vec![3]);
        let s = u.stats();
        assert_eq!((s.fallbacks, s.failed_steps, s.messages_offered), (2, 1, 5), "fallbacks at 1 and 5, failure at 3");
        assert!(u.first_error.as_deref().is_some_and(|e| e.starts_with("step 3: ")), "{:?}", u.first_error);
    }

    /// The divergence check compares step k+1's states with the formation's reference at k+1. On the
    /// noiseless linear plant a team that starts 0.09 m ahead of its places at the leader's 0.09 m/s and
    /// applies u^* stays exactly 0.09 m ahead, inside a limit of 0.1 m; against the reference of step k
    /// (0.018 m further behind) it would be 0.108 m off and refused. (The limit also bounds the velocities,
    /// hence the slow leader.)
    #[test]
    fn the_divergence_check_uses_the_reference_of_the_step_reached() {
        let text = DEFAULT_SCENARIO
            .replace("model = \"nonlinear\"", "model = \"linear\"")
            .replace("current_mean = [4.0, 4.0, 0.0]", "current_mean = [0.0, 0.0, 0.0]")
            .replace("current_sigma = [5e-3, 5e-3, 0.0]", "current_sigma = [0.0, 0.0, 0.0]")
            .replace("noise_sigma = [5e-3, 5e-3, 5e-3, 0.0, 0.0, 0.0]", "noise_sigma = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]")
            .replace("divergence_limit = 1e4", "divergence_limit = 0.1")
            .replace("initial = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]", "initial = [0.0, 0.0, 0.0, 0.09, 0.0, 0.0]")
            .replace("u_star = [170.0, 0.0, 0.0]", "u_star = [15.3, 0.0, 0.0]");
        let mut r = Scenario::parse(&text).unwrap().resolve(Some(SchemeKind::MpcSemi)).unwrap();
        let mut leader = VirtualLeader::new(r.design.model.clone(), r.design.leader_initial, r.design.u_star);
        let start = leader.at(0);
        r.initial = (0..r.ids.len())
            .map(|i| r.design.formation.desired(i, &start) + auv_plant::State::new(0.09, 0.0, 0.0, 0.0, 0.0, 0.0))
            .collect();
        let mut p = PlantLoop::new(&r).unwrap();
        for _ in 0..5 {
            p.apply(&vec![Some(r.design.u_star); r.ids.len()]);
        }
        assert!(p.failure.is_none(), "{:?}", p.failure);
        assert_eq!(p.stats.steps, 5);
    }

    /// A centralized scheme over an acoustic profile: every step's commands go through the vessel's
    /// downlink, so the vehicles apply what is in effect there (the safe law until the central unit's first
    /// command arrives) and hold nothing, although the central unit itself has no measurement at step 0.
    #[test]
    fn a_central_unit_over_acoustic_links_commands_through_the_vessel() {
        let r = resolved("\n[links]\nprofile = \"evologics-s2c-im\"\n", 3.0, SchemeKind::MpcCentralized);
        let mut ls = Lockstep::new(&r).unwrap();
        assert!(ls.vessel.is_some());
        run_to_end(&mut ls);
        let failed = ls.units()[0].stats().failed_steps;
        let out = ls.finish().unwrap();
        assert!(failed >= 1, "the central unit has nothing to decide on at step 0");
        assert_eq!(out.stats.held_commands, 0, "the vessel's commands are in effect every step");
    }

    /// An inbox keeps each sender's newest share: an older one arriving late is dropped, one sent at the
    /// same step replaces the kept one.
    #[test]
    fn an_inbox_keeps_each_senders_newest_share() {
        let (a, b) = (VehicleId::new(2).unwrap(), VehicleId::new(3).unwrap());
        let share = |x: f64| Share { plan: vec![[x, 0.0, 0.0]], ..Share::default() };
        let mut slot = BTreeMap::new();
        file_arrival(&mut slot, a, 5, share(5.0));
        file_arrival(&mut slot, a, 3, share(3.0));
        assert_eq!(slot[&a].0, 5, "the late, older share is dropped");
        file_arrival(&mut slot, b, 1, share(1.0));
        file_arrival(&mut slot, a, 7, share(7.0));
        file_arrival(&mut slot, a, 7, share(7.5));
        assert_eq!((slot[&a].0, slot[&a].1.plan[0][0]), (7, 7.5), "a share of the same step replaces the kept one");
        assert_eq!(slot[&b].0, 1);
    }
}
