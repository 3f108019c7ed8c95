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

    /// The formation's reference x_i^*(k) of step k, one per vehicle.
    pub fn reference(&mut self) -> Vec<auv_plant::State> {
        let xstar = self.leader.at(self.sim.step_index());
        let formation = &self.resolved.design.formation;
        (0..self.ids.len()).map(|i| formation.desired(i, &xstar)).collect()
    }

    /// The commands in effect: after [`PlantLoop::apply`], those step k ran on (a held one included).
    pub fn held(&self) -> &[Input] {
        &self.held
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
        let reference = self.reference();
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
#[path = "runner_tests.rs"]
mod tests;
