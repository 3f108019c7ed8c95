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
use crate::links::{LinkLayer, VesselLink};
use auv_agents::controller::{ControlUnit, Controller, MeasuredState, Observation, Received, Share};
use auv_agents::fdi::{FaultEstimate, FdiEmulator};
use auv_agents::{FormationGraph, SchemeKind, VirtualLeader};
use auv_plant::metrics::{Metrics, MetricsError, Recording, Sample};
use auv_plant::{Input, PlantError, TeamSim, VehicleId};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

/// Why a run could not produce results.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The plant rejected its configuration.
    #[error(transparent)]
    Plant(#[from] PlantError),
    /// The scheme's design failed.
    #[error("{0}")]
    Control(#[from] auv_agents::ControlError),
    /// Metrics could not be computed.
    #[error(transparent)]
    Metrics(#[from] MetricsError),
    /// The distributed runtime failed.
    #[error("{0}")]
    Runtime(String),
}

/// Run-time figures beside the Table 3.5 measures.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct RunStats {
    /// Control steps run.
    pub steps: u64,
    /// Mean solve time of one unit's step [s] (t_solve of the thesis's tables).
    pub t_solve_mean: f64,
    /// Median solve time of one unit's step [s].
    pub t_solve_median: f64,
    /// Largest solve time of one unit's step [s].
    pub t_solve_max: f64,
    /// Riccati iterations of the designs, summed over units (t_Iter).
    pub riccati_iterations: usize,
    /// Largest predicted closed-loop spectral radius of the designs.
    pub predicted_spectral_radius: Option<f64>,
    /// Steps on which a unit fell back from its nominal problem.
    pub fallbacks: u64,
    /// Unit steps that failed and held the previous command.
    pub failed_steps: u64,
    /// Vehicle steps without a fresh command (previous command held).
    pub held_commands: u64,
    /// Share messages offered to the links.
    pub messages_offered: u64,
    /// FDI reports delivered to controllers.
    pub fdi_deliveries: u64,
    /// Neighbour-steps without usable data (lost, late beyond `links.max_age`, or never sent); counted only
    /// for schemes whose agents share data.
    pub absent_neighbour_steps: u64,
    /// Online redesigns after FDI estimates, summed over units.
    pub redesigns: u64,
    /// Riccati iterations of those redesigns (included in `riccati_iterations`).
    pub redesign_iterations: usize,
    /// The post-fault cost the designs predicted at their last redesign, summed over units (performance
    /// indices [4.14], [4.24], [4.37], [4.49]; games only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub predicted_cost: Option<f64>,
    /// Bargaining weights α of the cooperative design in use at the end of the run (Algorithm 3.1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub alpha: Option<Vec<f64>>,
    /// Every fault estimate delivered to a controller (emulated FDI, or feedback FDI in HIL runs).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub fdi_events: Vec<FdiEvent>,
    /// Wall time of the whole run [s].
    pub wall_time: f64,
}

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
    pub network: Option<crate::net::plant_server::NetStats>,
    /// Acoustic link figures.
    pub links: Option<crate::links::LinkReport>,
    /// Hardware-in-the-loop figures, per vehicle.
    pub hil: Option<Vec<crate::hil::HilVehicleReport>>,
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
        let xstar = self.leader.at(k);
        let reference = (0..n).map(|i| self.resolved.design.formation.desired(i, &xstar)).collect();
        for (i, f) in fresh.iter().enumerate().take(n) {
            match f {
                Some(u) => self.held[i] = *u,
                None => self.stats.held_commands += 1,
            }
        }
        let v = &self.resolved.plant.vehicle;
        let command = self.held.iter().map(|u| v.saturate(u)).collect();
        self.recording.samples.push(Sample {
            t: self.sim.time(),
            truth: self.sim.truth().to_vec(),
            reference,
            command,
        });
        self.stats.steps += 1;
        let next = self.leader.at(k + 1);
        let reference: Vec<auv_plant::State> =
            (0..n).map(|i| self.resolved.design.formation.desired(i, &next)).collect();
        if let Err(e) = self.sim.step(&self.held).and_then(|_| self.sim.check_tracking(&reference)) {
            self.failure = Some(e);
        }
    }

    /// Closes the recording, merges the units' statistics and computes the metrics.
    pub fn finish(
        mut self,
        scheme: SchemeKind,
        units: UnitTotals,
        first_control_error: Option<String>,
    ) -> Result<RunOutput, RunError> {
        let n = self.ids.len();
        if self.failure.is_none() {
            let k = self.sim.step_index();
            let xstar = self.leader.at(k);
            let reference = (0..n).map(|i| self.resolved.design.formation.desired(i, &xstar)).collect();
            let v = &self.resolved.plant.vehicle;
            let command = self.held.iter().map(|u| v.saturate(u)).collect();
            self.recording.samples.push(Sample {
                t: self.sim.time(),
                truth: self.sim.truth().to_vec(),
                reference,
                command,
            });
        }
        let mut stats = self.stats;
        units.merge_into(&mut stats);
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

/// A fault estimate as a controller received it.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FdiEvent {
    /// Vehicle the estimate is of.
    pub vehicle: u16,
    /// Step before which it was delivered.
    pub step: u64,
    /// Γ̂.
    pub gamma_hat: [f64; 3],
    /// Detection delay behind it [s], when known.
    pub delay: Option<f64>,
}

/// Per-unit statistics, summed over units by [`UnitTotals::add`].
#[derive(Debug, Clone, Default)]
pub struct UnitTotals {
    /// Every unit step's solve time [s].
    pub solve_times: Vec<f64>,
    /// Fallbacks.
    pub fallbacks: u64,
    /// Failed steps.
    pub failed_steps: u64,
    /// Shares offered.
    pub messages_offered: u64,
    /// FDI deliveries.
    pub fdi_deliveries: u64,
    /// Riccati iterations of the designs.
    pub riccati_iterations: usize,
    /// Largest predicted spectral radius.
    pub predicted_spectral_radius: Option<f64>,
    /// Neighbour-steps without usable data (never received, or older than `links.max_age`).
    pub absent_neighbour_steps: u64,
    /// Online redesigns.
    pub redesigns: u64,
    /// Riccati iterations of the redesigns.
    pub redesign_iterations: usize,
    /// Predicted post-fault cost of the last redesign (summed over units that report one).
    pub predicted_cost: Option<f64>,
    /// Bargaining weights α, from the unit that reports them.
    pub alpha: Option<Vec<f64>>,
    /// Fault estimates delivered.
    pub fdi_events: Vec<FdiEvent>,
}

impl UnitTotals {
    /// Adds another unit's totals.
    pub fn add(&mut self, o: &UnitTotals) {
        self.solve_times.extend_from_slice(&o.solve_times);
        self.fallbacks += o.fallbacks;
        self.failed_steps += o.failed_steps;
        self.messages_offered += o.messages_offered;
        self.fdi_deliveries += o.fdi_deliveries;
        self.riccati_iterations += o.riccati_iterations;
        self.absent_neighbour_steps += o.absent_neighbour_steps;
        self.redesigns += o.redesigns;
        self.redesign_iterations += o.redesign_iterations;
        self.predicted_cost = match (self.predicted_cost, o.predicted_cost) {
            (Some(a), Some(b)) => Some(a + b),
            (a, b) => a.or(b),
        };
        if self.alpha.is_none() {
            self.alpha.clone_from(&o.alpha);
        }
        self.fdi_events.extend(o.fdi_events.iter().cloned());
        self.predicted_spectral_radius = match (self.predicted_spectral_radius, o.predicted_spectral_radius) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => a.or(b),
        };
    }

    fn merge_into(mut self, stats: &mut RunStats) {
        self.solve_times.sort_by(f64::total_cmp);
        if let (Some(first), Some(last)) = (self.solve_times.first(), self.solve_times.last()) {
            let _ = first;
            stats.t_solve_mean = self.solve_times.iter().sum::<f64>() / self.solve_times.len() as f64;
            stats.t_solve_median = self.solve_times[self.solve_times.len() / 2];
            stats.t_solve_max = *last;
        }
        stats.fallbacks = self.fallbacks;
        stats.failed_steps = self.failed_steps;
        stats.messages_offered = self.messages_offered;
        stats.fdi_deliveries = self.fdi_deliveries;
        stats.riccati_iterations = self.riccati_iterations;
        stats.absent_neighbour_steps = self.absent_neighbour_steps;
        stats.redesigns = self.redesigns;
        stats.redesign_iterations = self.redesign_iterations;
        stats.predicted_cost = self.predicted_cost;
        stats.alpha = self.alpha;
        self.fdi_events.sort_by(|a, b| a.step.cmp(&b.step).then(a.vehicle.cmp(&b.vehicle)));
        stats.fdi_events = self.fdi_events;
        stats.predicted_spectral_radius = self.predicted_spectral_radius;
    }
}

/// One control unit's half of the lockstep loop.
pub struct UnitDriver {
    controller: Box<dyn Controller>,
    fdi: Option<FdiEmulator>,
    fdi_delay: f64,
    ids: Vec<VehicleId>,
    ts: f64,
    max_age: u64,
    t_prev: Option<f64>,
    /// This unit's statistics.
    pub totals: UnitTotals,
    /// The first error this unit met.
    pub first_error: Option<String>,
}

impl UnitDriver {
    /// Wraps `controller`; FDI reports are delivered only when the scenario accommodates faults.
    pub fn new(controller: Box<dyn Controller>, r: &Resolved) -> Self {
        let fdi =
            r.scenario.fdi.accommodate.then(|| FdiEmulator::new(&r.faults, r.scenario.fdi.delay, r.scenario.fdi.error));
        let mut d = Self {
            controller,
            fdi,
            fdi_delay: r.scenario.fdi.delay,
            ids: r.ids.clone(),
            ts: r.plant.ts,
            max_age: r.max_age_steps,
            t_prev: None,
            totals: UnitTotals::default(),
            first_error: None,
        };
        d.read_design_report();
        d
    }

    /// Copies the controller's design figures (initial design, then after every redesign) into the totals.
    fn read_design_report(&mut self) {
        let report = self.controller.design_report();
        self.totals.riccati_iterations = report.riccati_iterations;
        self.totals.predicted_spectral_radius = report.predicted_spectral_radius;
        self.totals.redesigns = report.redesigns as u64;
        self.totals.redesign_iterations = report.redesign_iterations;
        self.totals.predicted_cost = report.predicted_cost.map(|p| p.total);
        self.totals.alpha = report.alpha;
    }

    /// Turns the emulated FDI off: estimates come from outside through [`UnitDriver::deliver`] (the feedback
    /// FDI of a hardware-in-the-loop run).
    pub fn disable_emulated_fdi(&mut self) {
        self.fdi = None;
    }

    /// Delivers a fault estimate to the controller before step k (online redesign) and records it.
    pub fn deliver(&mut self, k: u64, est: &FaultEstimate) {
        match self.controller.on_fault_estimate(est) {
            Ok(()) => {
                self.totals.fdi_deliveries += 1;
                self.totals.fdi_events.push(FdiEvent {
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
                if k > 0 && self.totals.messages_offered > 0 {
                    self.totals.absent_neighbour_steps += (neighbours.len() - received.len()) as u64;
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
        let obs = Observation { step: k, measurements, received };
        let started = Instant::now();
        let decision = self.controller.step(&obs);
        self.totals.solve_times.push(started.elapsed().as_secs_f64());
        // Online protocol rounds (the semi-decentralized game) change the design figures inside steps.
        self.read_design_report();
        match decision {
            Ok(d) => {
                self.totals.fallbacks += u64::from(d.fallback);
                let share = match (d.share, self.controller.unit()) {
                    (Some(s), ControlUnit::Agent(_)) => {
                        self.totals.messages_offered += 1;
                        Some(s)
                    }
                    _ => None,
                };
                UnitStep { commands: d.commands, share, error: None }
            }
            Err(e) => {
                self.totals.failed_steps += 1;
                let msg = format!("step {k}: {e}");
                self.first_error.get_or_insert_with(|| msg.clone());
                UnitStep { commands: Vec::new(), share: None, error: Some(msg) }
            }
        }
    }
}

/// Runs the resolved scenario in one process (the `--in-process-direct` path), with the scenario's link
/// profile between the agents.
pub fn run(r: &Resolved) -> Result<RunOutput, RunError> {
    let mut plant = PlantLoop::new(r)?;
    let mut units: Vec<UnitDriver> = r.scheme.build(&r.design)?.into_iter().map(|c| UnitDriver::new(c, r)).collect();
    let graph = &r.design.graph;
    let mut link = LinkLayer::new(r.link_profile.clone(), &r.ids, r.plant.seed, r.plant.ts, r.share_every_steps)
        .map_err(RunError::Runtime)?;
    // What has reached each receiver: dst → src → (send step, share).
    let mut inbox: BTreeMap<VehicleId, BTreeMap<VehicleId, (u64, Share)>> = BTreeMap::new();
    let mut vessel = if r.scheme.is_centralized() {
        VesselLink::new(
            r.link_profile.clone(),
            &r.ids,
            r.plant.seed,
            r.plant.ts,
            r.share_every_steps,
            r.plant.vehicle.tau_max,
        )
        .map_err(RunError::Runtime)?
    } else {
        None
    };
    while plant.running() {
        let k = plant.step_index();
        let xy: Vec<(VehicleId, (f64, f64))> =
            r.ids.iter().zip(plant.truth()).map(|(id, x)| (*id, (x[0], x[1]))).collect();
        link.set_positions(k, xy.iter().copied());
        for a in link.receive(k) {
            let slot = inbox.entry(a.dst).or_default();
            if slot.get(&a.src).is_none_or(|(sent, _)| *sent <= a.sent_step) {
                slot.insert(a.src, (a.sent_step, a.share));
            }
        }
        let mut measured = plant.measurements();
        if let Some(v) = &mut vessel {
            measured = v.uplink(k, &xy, &measured, r.max_age_steps);
        }
        let mut fresh: Vec<Option<Input>> = vec![None; r.ids.len()];
        let mut sent = Vec::new();
        let empty = BTreeMap::new();
        for u in units.iter_mut() {
            let mine = match u.unit() {
                ControlUnit::Agent(id) => inbox.get(&id).unwrap_or(&empty),
                ControlUnit::Central => &empty,
            };
            let (own, received) = u.inputs(graph, k, &measured, mine);
            let out = u.step(k, &own, &received);
            let commands = match (&mut vessel, u.unit()) {
                (Some(v), ControlUnit::Central) => {
                    v.downlink(k, &out.commands);
                    v.commands_in_effect(r.design.u_star)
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
        for (id, s) in sent {
            let _ = link.transmit(k, id, s);
        }
        plant.apply(&fresh);
    }
    let mut totals = UnitTotals::default();
    let mut first_error = None;
    for u in &units {
        totals.add(&u.totals);
        if first_error.is_none() {
            first_error.clone_from(&u.first_error);
        }
    }
    let mut out = plant.finish(r.scheme, totals, first_error)?;
    out.links = Some(match &vessel {
        Some(v) => v.report(),
        None => link.report(None),
    });
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{DEFAULT_SCENARIO, Scenario};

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
}
