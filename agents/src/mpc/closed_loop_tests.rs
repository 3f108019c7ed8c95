//! Closed-loop checks of the three MPC schemes on the thesis scenario (§3.5, Table 3.2) against
//! `auv_plant::TeamSim`, on both the nonlinear and the linear plant.

use super::{MpcParams, TerminalMode};
use crate::controller::{ControlUnit, Controller, MeasuredState, Observation, Received, Share};
use crate::formation::{Formation, VirtualLeader};
use crate::graph::{FormationGraph, Topology};
use crate::scheme::{ControlConfig, SchemeKind, TeamDesign};
use auv_plant::{
    Input, Metrics, MetricsWindow, OperatingPoint, PlantConfig, PlantModel, Recording, State, TeamSim, VehicleId,
    VehicleParams, metrics::Sample, zoh,
};
use nalgebra::{Vector3, Vector6};
use std::f64::consts::PI;

pub(crate) fn thesis_design(n: usize, mpc: MpcParams) -> TeamDesign {
    let ids: Vec<VehicleId> = (1..=n as i64).map(|i| VehicleId::new(i).unwrap()).collect();
    let graph = FormationGraph::new(&ids, &Topology::Ring, &vec![1.0; n]).unwrap();
    // y = [0, −2, −4, 2, 4] for five; wider teams continue the line.
    let offsets = (0..n)
        .map(|i| {
            let y = match i {
                0 => 0.0,
                1 => -2.0,
                2 => -4.0,
                3 => 2.0,
                4 => 4.0,
                _ => 2.0 * i as f64,
            };
            Vector3::new(0.0, y, 0.0)
        })
        .collect();
    TeamDesign {
        graph,
        formation: Formation::from_offsets(offsets),
        model: zoh(&VehicleParams::default(), &OperatingPoint::default(), 0.2),
        leader_initial: Vector6::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0),
        u_star: Input::new(170.0, 0.0, 0.0),
        vehicle: VehicleParams::default(),
        control: ControlConfig { mpc, ..ControlConfig::default() },
    }
}

/// Table 3.2 initial states (zero velocities); wider teams repeat them.
pub(crate) fn table_3_2(n: usize) -> Vec<State> {
    let base = [
        [0.2, 0.3, PI / 15.0],
        [0.3, 0.3, PI / 20.0],
        [0.25, 0.3, PI / 15.0],
        [0.25, 0.25, PI / 20.0],
        [0.25, 0.3, PI / 20.0],
    ];
    (0..n).map(|i| Vector6::new(base[i % 5][0], base[i % 5][1], base[i % 5][2], 0.0, 0.0, 0.0)).collect()
}

#[derive(Debug)]
pub(crate) struct Outcome {
    pub metrics: Option<Metrics>,
    pub final_pose_error: f64,
    pub fallbacks: usize,
    pub steps_run: usize,
    pub diverged: Option<String>,
}

fn pose_error(x: &State, r: &State) -> f64 {
    let mut d = (x - r).fixed_rows::<3>(0).into_owned();
    d[2] = super::wrap(d[2]);
    d.norm()
}

/// Runs `kind` for `steps` steps: each agent sees its own measurement (age 0) and its neighbours' shares of
/// the previous step (age 1); the central unit sees every measurement.
pub(crate) fn run(kind: SchemeKind, mpc: MpcParams, plant: PlantModel, steps: usize) -> Outcome {
    let n = 5;
    let design = thesis_design(n, mpc);
    let ids = design.graph.ids().to_vec();
    let mut units: Vec<Box<dyn Controller>> = kind.build(&design).unwrap();
    let mut sim = TeamSim::new(PlantConfig { model: plant, ..PlantConfig::thesis(7) }, table_3_2(n)).unwrap();
    let mut leader = VirtualLeader::new(design.model.clone(), design.leader_initial, design.u_star);
    let mut shares: Vec<(usize, Share)> = Vec::new();
    let mut rec = Recording { u_star: design.u_star, samples: Vec::new() };
    let mut fallbacks = 0;
    let mut diverged = None;
    let mut steps_run = 0;
    for k in 0..steps as u64 {
        let measurements: Vec<MeasuredState> = sim
            .measurements()
            .iter()
            .enumerate()
            .map(|(i, m)| MeasuredState { vehicle: ids[i], age: 0, state: m.state })
            .collect();
        let mut commands = vec![design.u_star; n];
        let mut next_shares = Vec::new();
        for unit in units.iter_mut() {
            let (meas, received): (Vec<MeasuredState>, Vec<Received>) = match unit.unit() {
                ControlUnit::Central => (measurements.clone(), Vec::new()),
                ControlUnit::Agent(id) => {
                    let i = design.graph.index_of(id).unwrap();
                    let nb = design.graph.neighbours(i);
                    let received = shares
                        .iter()
                        .filter(|(j, _)| nb.contains(j))
                        .map(|(j, s)| Received { from: ids[*j], age: 1, share: s.clone() })
                        .collect();
                    (vec![measurements[i]], received)
                }
            };
            let d = unit
                .step(&Observation { step: k, measurements: &meas, received: &received })
                .unwrap_or_else(|e| panic!("{kind} step {k}: {e}"));
            fallbacks += usize::from(d.fallback);
            for (id, u) in d.commands {
                commands[design.graph.index_of(id).unwrap()] = u;
            }
            if let (ControlUnit::Agent(id), Some(s)) = (unit.unit(), d.share) {
                next_shares.push((design.graph.index_of(id).unwrap(), s));
            }
        }
        shares = next_shares;
        let x_star = leader.at(k);
        let reference: Vec<State> = (0..n).map(|i| design.formation.desired(i, &x_star)).collect();
        let saturated: Vec<Input> = commands.iter().map(|u| design.vehicle.saturate(u)).collect();
        rec.samples.push(Sample { t: sim.time(), truth: sim.truth().to_vec(), reference, command: saturated });
        match sim.step(&commands) {
            Ok(_) => steps_run += 1,
            Err(e) => {
                diverged = Some(e.to_string());
                break;
            }
        }
    }
    let x_star = leader.at(sim.step_index());
    let final_pose_error: f64 =
        sim.truth().iter().enumerate().map(|(i, x)| pose_error(x, &design.formation.desired(i, &x_star))).sum();
    let metrics = if diverged.is_none() {
        Metrics::compute(
            &rec,
            &MetricsWindow { t0: 0.0, t1: 40.0, states: Default::default(), band: Default::default() },
        )
        .ok()
    } else {
        None
    };
    Outcome { metrics, final_pose_error, fallbacks, steps_run, diverged }
}

fn describe(kind: SchemeKind, mpc: &MpcParams, plant: PlantModel, o: &Outcome) -> String {
    match (&o.metrics, &o.diverged) {
        (Some(m), None) => format!(
            "{kind:<18} terminal={:<9} nc={} plant={plant:?}: J_x={:.3} J_x~={:.3} J_x^s={:.3} J_u={:.3e} final Σ‖pose err‖={:.4} fallbacks={}",
            mpc.terminal.name(),
            mpc.nc,
            m.j_x,
            m.j_xt,
            m.j_x_s,
            m.j_u,
            o.final_pose_error,
            o.fallbacks
        ),
        _ => format!(
            "{kind:<18} terminal={:<9} nc={} plant={plant:?}: DIVERGED after {} steps ({}) fallbacks={}",
            mpc.terminal.name(),
            mpc.nc,
            o.steps_run,
            o.diverged.as_deref().unwrap_or("?"),
            o.fallbacks
        ),
    }
}

const SCHEMES: [SchemeKind; 3] = [SchemeKind::MpcCentralized, SchemeKind::MpcSemi, SchemeKind::MpcDecentralized];

#[test]
fn default_configuration_is_stable_on_both_plants() {
    let mpc = MpcParams::default();
    for kind in SCHEMES {
        for plant in [PlantModel::Nonlinear, PlantModel::Linear] {
            let o = run(kind, mpc, plant, 200);
            eprintln!("{}", describe(kind, &mpc, plant, &o));
            assert!(o.diverged.is_none(), "{kind} on {plant:?}: {:?}", o.diverged);
            assert!(o.final_pose_error < 0.5, "{kind} on {plant:?}: final error {}", o.final_pose_error);
            assert_eq!(o.fallbacks, 0, "the default has no equality to fall back from");
        }
    }
}

#[test]
fn literal_thesis_variant_is_measured() {
    // terminal = "equality", N_c = 1: recorded in MPC_NOTES.md, not asserted stable.
    let mpc = MpcParams::thesis();
    for kind in SCHEMES {
        for plant in [PlantModel::Nonlinear, PlantModel::Linear] {
            let o = run(kind, mpc, plant, 200);
            eprintln!("{}", describe(kind, &mpc, plant, &o));
        }
    }
}

/// Every terminal mode and a few control horizons on both plants (the table of `agents/MPC_NOTES.md`):
/// `cargo test -p auv-agents --release terminal_mode_survey -- --ignored --nocapture`.
#[test]
#[ignore = "survey for MPC_NOTES.md; slow in debug builds"]
fn terminal_mode_survey() {
    for kind in SCHEMES {
        for terminal in TerminalMode::ALL {
            for nc in [1, 3] {
                let mpc = MpcParams { terminal, nc, ..MpcParams::default() };
                for plant in [PlantModel::Nonlinear, PlantModel::Linear] {
                    let o = run(kind, mpc, plant, 200);
                    eprintln!("{}", describe(kind, &mpc, plant, &o));
                }
            }
        }
    }
}

/// How large ρ must be for the L1 penalty to reproduce the hard equality (exact penalty: ρ > ‖λ‖_∞).
#[test]
#[ignore = "survey for MPC_NOTES.md"]
fn soft_penalty_exactness_survey() {
    for kind in SCHEMES {
        for rho in [1e5, 1e7, 1e9, 1e11] {
            let mpc = MpcParams { terminal: TerminalMode::Soft, soft_penalty: rho, ..MpcParams::default() };
            for plant in [PlantModel::Nonlinear, PlantModel::Linear] {
                let o = run(kind, mpc, plant, 200);
                eprintln!("rho={rho:e} {}", describe(kind, &mpc, plant, &o));
            }
        }
    }
}

/// Does the literal variant's error on the nonlinear plant keep growing? 600 steps (120 s).
#[test]
#[ignore = "survey for MPC_NOTES.md"]
fn literal_variant_long_run() {
    let mpc = MpcParams::thesis();
    for kind in SCHEMES {
        for steps in [100, 200, 400, 600] {
            let o = run(kind, mpc, PlantModel::Nonlinear, steps);
            eprintln!("steps={steps} {}", describe(kind, &mpc, PlantModel::Nonlinear, &o));
        }
    }
}

#[test]
fn missing_and_stale_data_degrade_but_never_panic() {
    use crate::controller::ControlError;
    let design = thesis_design(5, MpcParams::default());
    let ids = design.graph.ids().to_vec();
    let x0 = table_3_2(5);
    let meas: Vec<MeasuredState> =
        x0.iter().enumerate().map(|(i, x)| MeasuredState { vehicle: ids[i], age: 0, state: *x }).collect();
    // The central unit needs every vehicle once; without vehicle 5 it reports which one is missing.
    let mut central = SchemeKind::MpcCentralized.build(&design).unwrap().remove(0);
    let err = central.step(&Observation { step: 0, measurements: &meas[..4], received: &[] }).unwrap_err();
    assert_eq!(err, ControlError::MissingMeasurement(ids[4], 0));
    // Once seen, an old measurement is carried forward.
    central.step(&Observation { step: 1, measurements: &meas, received: &[] }).unwrap();
    let mut stale = meas.clone();
    stale[4].age = 3;
    let d = central.step(&Observation { step: 4, measurements: &stale[..], received: &[] }).unwrap();
    assert_eq!(d.commands.len(), 5);
    for kind in [SchemeKind::MpcSemi, SchemeKind::MpcDecentralized] {
        let mut agent = kind.build(&design).unwrap().remove(0);
        // No own measurement: a typed error.
        assert!(matches!(
            agent.step(&Observation { step: 0, measurements: &meas[1..2], received: &[] }),
            Err(ControlError::MissingMeasurement(..))
        ));
        // No neighbour shares at all (neighbours assumed on reference), then old and malformed shares.
        let d = agent.step(&Observation { step: 0, measurements: &meas[..1], received: &[] }).unwrap();
        let share = d.share.clone().unwrap();
        assert_eq!(share.state, Some(x0[0].into()));
        assert_eq!(share.plan.len(), if kind == SchemeKind::MpcSemi { 9 } else { 0 });
        let bad = Share { state: Some([f64::NAN; 6]), plan: vec![[f64::INFINITY; 3]], ..Share::default() };
        let received = [
            Received { from: ids[1], age: 7, share: share.clone() },
            Received { from: ids[4], age: 1, share: bad },
            Received { from: VehicleId::new(99).unwrap(), age: 1, share },
        ];
        let d = agent.step(&Observation { step: 8, measurements: &meas[..1], received: &received }).unwrap();
        assert!(d.commands[0].1.iter().all(|v| v.is_finite()));
        for (u, lim) in d.commands[0].1.iter().zip(design.vehicle.tau_max) {
            assert!(u.abs() <= lim + 1e-9);
        }
    }
}
