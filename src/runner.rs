//! The in-process lockstep runner: the plant, every control unit and ideal links in one loop.
//!
//! Step k (ARCHITECTURE §2): the plant's measurements of step k go to the units; each unit gets the
//! neighbour shares sent at earlier steps (on an ideal link a share sent at step k−1 arrives by k, age 1);
//! the units decide; the plant applies the commands (a missing command holds the previous one, counted)
//! and integrates to k+1. FDI reports are delivered at t_f + t_d when accommodation is on. Everything is
//! deterministic: same scenario and seed ⇒ the same recording, bit for bit.

use crate::config::Resolved;
use auv_agents::controller::{ControlUnit, Controller, MeasuredState, Observation, Received, Share};
use auv_agents::fdi::{FaultEstimate, FdiEmulator};
use auv_agents::{SchemeKind, VirtualLeader};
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
}

/// Runs the resolved scenario to the end (or to a plant failure).
pub fn run(r: &Resolved) -> Result<RunOutput, RunError> {
    let wall = Instant::now();
    let mut sim = TeamSim::new(r.plant.clone(), r.initial.clone())?;
    let mut units: Vec<Box<dyn Controller>> = r.scheme.build(&r.design)?;
    let graph = &r.design.graph;
    let ids = graph.ids().to_vec();
    let n = ids.len();
    let mut leader = VirtualLeader::new(r.design.model.clone(), r.design.leader_initial, r.design.u_star);
    let fdi = FdiEmulator::new(&r.faults, r.scenario.fdi.delay, r.scenario.fdi.error);
    let accommodate = r.scenario.fdi.accommodate;
    let ts = r.plant.ts;

    let mut stats = RunStats {
        steps: 0,
        riccati_iterations: units.iter().map(|u| u.design_report().riccati_iterations).sum(),
        predicted_spectral_radius: units
            .iter()
            .filter_map(|u| u.design_report().predicted_spectral_radius)
            .reduce(f64::max),
        ..RunStats::default()
    };
    let mut solve_times = Vec::with_capacity(r.steps as usize * units.len());
    let mut last_share: BTreeMap<VehicleId, (u64, Share)> = BTreeMap::new();
    let mut held: Vec<Input> = vec![r.design.u_star; n];
    let mut recording = Recording { u_star: r.design.u_star, samples: Vec::with_capacity(r.steps as usize + 1) };
    let mut failure = None;
    let mut first_control_error = None;
    let mut t_prev = None;

    for k in 0..r.steps {
        let t = sim.time();
        let xstar = leader.at(k);
        let reference: Vec<_> = (0..n).map(|i| r.design.formation.desired(i, &xstar)).collect();
        if accommodate {
            for rep in fdi.due(t_prev, t) {
                let est = FaultEstimate { vehicle: ids[rep.vehicle], gamma_hat: rep.gamma_hat };
                for u in units.iter_mut() {
                    // Every unit hears the report of the vehicle it controls; schemes that may use
                    // neighbours' estimates receive them through the shares.
                    let relevant = match u.unit() {
                        ControlUnit::Central => true,
                        ControlUnit::Agent(id) => id == est.vehicle,
                    };
                    if relevant {
                        u.on_fault_estimate(&est)?;
                        stats.fdi_deliveries += 1;
                    }
                }
            }
        }
        t_prev = Some(t);
        let measured: Vec<MeasuredState> = sim
            .measurements()
            .iter()
            .zip(&ids)
            .map(|(m, id)| MeasuredState { vehicle: *id, age: 0, state: m.state })
            .collect();
        let mut fresh: Vec<Option<Input>> = vec![None; n];
        let mut new_shares = Vec::new();
        for unit in units.iter_mut() {
            let (own, received): (Vec<MeasuredState>, Vec<Received>) = match unit.unit() {
                ControlUnit::Central => (measured.clone(), Vec::new()),
                ControlUnit::Agent(id) => {
                    let i = graph.index_of(id).unwrap_or(0);
                    let rec = graph
                        .neighbours(i)
                        .into_iter()
                        .filter_map(|j| {
                            last_share.get(&ids[j]).map(|(sent, share)| Received {
                                from: ids[j],
                                age: k - sent,
                                share: share.clone(),
                            })
                        })
                        .collect();
                    (vec![measured[i]], rec)
                }
            };
            let obs = Observation { step: k, measurements: &own, received: &received };
            let started = Instant::now();
            let decision = unit.step(&obs);
            solve_times.push(started.elapsed().as_secs_f64());
            match decision {
                Ok(d) => {
                    stats.fallbacks += u64::from(d.fallback);
                    for (id, u) in d.commands {
                        if let Some(i) = graph.index_of(id) {
                            fresh[i] = Some(u);
                        }
                    }
                    if let (Some(share), ControlUnit::Agent(id)) = (d.share, unit.unit()) {
                        stats.messages_offered += 1;
                        new_shares.push((id, share));
                    }
                }
                Err(e) => {
                    stats.failed_steps += 1;
                    first_control_error.get_or_insert_with(|| format!("step {k}: {e}"));
                }
            }
        }
        for (id, share) in new_shares {
            last_share.insert(id, (k, share));
        }
        let commands: Vec<Input> = fresh
            .iter()
            .zip(held.iter())
            .map(|(f, h)| match f {
                Some(u) => *u,
                None => {
                    stats.held_commands += 1;
                    *h
                }
            })
            .collect();
        held.clone_from(&commands);
        let saturated: Vec<Input> = commands.iter().map(|u| r.plant.vehicle.saturate(u)).collect();
        recording.samples.push(Sample { t, truth: sim.truth().to_vec(), reference, command: saturated });
        stats.steps += 1;
        if let Err(e) = sim.step(&commands) {
            failure = Some(e);
            break;
        }
    }
    if failure.is_none() {
        let k = sim.step_index();
        let xstar = leader.at(k);
        let reference = (0..n).map(|i| r.design.formation.desired(i, &xstar)).collect();
        let command = held.iter().map(|u| r.plant.vehicle.saturate(u)).collect();
        recording.samples.push(Sample { t: k as f64 * ts, truth: sim.truth().to_vec(), reference, command });
    }
    solve_times.sort_by(f64::total_cmp);
    if !solve_times.is_empty() {
        stats.t_solve_mean = solve_times.iter().sum::<f64>() / solve_times.len() as f64;
        stats.t_solve_median = solve_times[solve_times.len() / 2];
        stats.t_solve_max = solve_times[solve_times.len() - 1];
    }
    let metrics = if failure.is_none() { Some(Metrics::compute(&recording, &r.window)?) } else { None };
    stats.wall_time = wall.elapsed().as_secs_f64();
    Ok(RunOutput { scheme: r.scheme, ids, recording, stats, metrics, failure, first_control_error })
}
