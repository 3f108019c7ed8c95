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
    run_scenario(kind, mpc, plant, steps, &Faulty::default())
}

/// Chapter 4: plant faults, and FDI estimates delivered before step `at` as `src/runner.rs` does (the
/// central unit hears every estimate, an agent only its own vehicle's), metrics over `window`.
#[derive(Debug, Clone, Default)]
pub(crate) struct Faulty {
    pub faults: Vec<auv_plant::ActuatorFault>,
    pub fdi: Option<(u64, Vec<crate::fdi::FaultEstimate>)>,
    pub window: Option<(f64, f64)>,
}

pub(crate) fn run_scenario(kind: SchemeKind, mpc: MpcParams, plant: PlantModel, steps: usize, f: &Faulty) -> Outcome {
    let n = 5;
    let design = thesis_design(n, mpc);
    let ids = design.graph.ids().to_vec();
    let mut units: Vec<Box<dyn Controller>> = kind.build(&design).unwrap();
    let cfg = PlantConfig { model: plant, faults: f.faults.clone(), ..PlantConfig::thesis(7) };
    let mut sim = TeamSim::new(cfg, table_3_2(n)).unwrap();
    let mut leader = VirtualLeader::new(design.model.clone(), design.leader_initial, design.u_star);
    let mut shares: Vec<(usize, Share)> = Vec::new();
    let mut rec = Recording { u_star: design.u_star, samples: Vec::new() };
    let mut fallbacks = 0;
    let mut diverged = None;
    let mut steps_run = 0;
    for k in 0..steps as u64 {
        if let Some((at, estimates)) = &f.fdi
            && *at == k
        {
            for e in estimates {
                for unit in units.iter_mut() {
                    let relevant = match unit.unit() {
                        ControlUnit::Central => true,
                        ControlUnit::Agent(id) => id == e.vehicle,
                    };
                    if relevant {
                        unit.on_fault_estimate(e).unwrap_or_else(|err| panic!("{kind} redesign: {err}"));
                    }
                }
            }
        }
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
            &MetricsWindow {
                t0: f.window.map_or(0.0, |w| w.0),
                t1: f.window.map_or(40.0, |w| w.1),
                states: Default::default(),
                band: Default::default(),
            },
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

/// |got − want| ≤ rel · |want|, with a message naming the figure.
#[track_caller]
fn close(what: &str, got: f64, want: f64, rel: f64) {
    assert!((got - want).abs() <= rel * want.abs(), "{what}: {got} vs the documented {want} (±{:.1} %)", rel * 100.0);
}

/// `agents/MPC_NOTES.md`, "Default": J_x, J_x̃, J_x^s, J_u, final Σ‖pose error‖ at 40 s per scheme, nonlinear
/// then linear plant. The runs are seeded; the tolerance covers the notes' rounding (and ≈ 1e-3 relative
/// platform noise), not a change of behaviour.
const DEFAULT_TABLE: [[[f64; 5]; 2]; 3] = [
    [[2.442, 22.30, 0.310, 1.61e4, 0.307], [1.785, 16.70, 0.238, 1.43e4, 0.238]],
    [[2.517, 23.85, 0.124, 1.54e4, 0.123], [1.783, 17.03, 0.120, 1.33e4, 0.121]],
    [[2.830, 26.44, 0.241, 1.41e4, 0.236], [1.839, 17.39, 0.208, 1.18e4, 0.208]],
];

const PLANTS: [PlantModel; 2] = [PlantModel::Nonlinear, PlantModel::Linear];

#[test]
fn default_configuration_is_stable_on_both_plants() {
    let mpc = MpcParams::default();
    for (s, kind) in SCHEMES.into_iter().enumerate() {
        for (p, plant) in PLANTS.into_iter().enumerate() {
            let o = run(kind, mpc, plant, 200);
            eprintln!("{}", describe(kind, &mpc, plant, &o));
            assert!(o.diverged.is_none(), "{kind} on {plant:?}: {:?}", o.diverged);
            assert!(o.final_pose_error < 0.5, "{kind} on {plant:?}: final error {}", o.final_pose_error);
            assert_eq!(o.fallbacks, 0, "the default has no equality to fall back from");
            let m = o.metrics.as_ref().unwrap();
            let want = DEFAULT_TABLE[s][p];
            let what = |f: &str| format!("{kind} {plant:?} {f}");
            close(&what("J_x"), m.j_x, want[0], 0.005);
            close(&what("J_x~"), m.j_xt, want[1], 0.005);
            close(&what("J_x^s"), m.j_x_s, want[2], 0.01);
            close(&what("J_u"), m.j_u, want[3], 0.01);
            close(&what("final"), o.final_pose_error, want[4], 0.01);
        }
    }
}

/// `agents/MPC_NOTES.md`, "The literal thesis variant" (`terminal = "equality"`, `nc = 1`): on the linear
/// plant it tracks (J_x 2.90 / 2.85 / 2.90); on the nonlinear plant it does not converge (J_x 62.7 / 55.8 /
/// 62.7, final Σ‖pose error‖ 16.5 / 17.5 / 16.5 m) without tripping the plant's divergence check; no step
/// falls back to the soft form; and centralized and decentralized give identical trajectories (the
/// per-vehicle deadbeat law the notes derive).
#[test]
fn literal_thesis_variant_matches_mpc_notes() {
    let mpc = MpcParams::thesis();
    let jx = [[62.7, 2.90], [55.8, 2.85], [62.7, 2.90]];
    let finals = [16.5, 17.5, 16.5];
    let mut by_scheme = Vec::new();
    for (s, kind) in SCHEMES.into_iter().enumerate() {
        let mut row = Vec::new();
        for (p, plant) in PLANTS.into_iter().enumerate() {
            let o = run(kind, mpc, plant, 200);
            eprintln!("{}", describe(kind, &mpc, plant, &o));
            assert!(o.diverged.is_none(), "{kind} on {plant:?}: {:?}", o.diverged);
            assert_eq!(o.fallbacks, 0, "{kind} on {plant:?}");
            let m = o.metrics.as_ref().unwrap();
            close(&format!("literal {kind} {plant:?} J_x"), m.j_x, jx[s][p], 0.01);
            if plant == PlantModel::Nonlinear {
                close(&format!("literal {kind} final error"), o.final_pose_error, finals[s], 0.02);
                assert!(o.final_pose_error > 10.0, "{kind}: the literal variant converged after all");
            } else {
                assert!(o.final_pose_error < 0.5, "{kind} linear: {}", o.final_pose_error);
            }
            row.push((m.j_x, m.j_u, o.final_pose_error));
        }
        by_scheme.push(row);
    }
    for p in 0..2 {
        let (c, d) = (by_scheme[0][p], by_scheme[2][p]);
        assert!(
            (c.0 - d.0).abs() <= 1e-9 * c.0 && (c.1 - d.1).abs() <= 1e-9 * c.1 && (c.2 - d.2).abs() <= 1e-9 * c.2,
            "{:?}: centralized {c:?} vs decentralized {d:?} are no longer identical",
            PLANTS[p]
        );
        assert!((by_scheme[1][p].0 - c.0).abs() > 1e-3 * c.0, "semi differs from the other two");
    }
}

/// `agents/MPC_NOTES.md`, "Every terminal mode": J_x per scheme and plant (nonlinear, linear), columns
/// equality / soft / cost-only / dare with N_c = 1, then the same with N_c = 3.
const TERMINAL_TABLE: [[[f64; 8]; 2]; 3] = [
    [[62.7, 62.7, 730.6, 2.44, 1.83, 1.83, 1.85, 1.86], [2.90, 2.90, 9.72, 1.79, 1.75, 1.75, 1.77, 1.78]],
    [[55.8, 55.8, 788.1, 2.52, 1.82, 1.82, 1.84, 1.83], [2.85, 2.85, 9.55, 1.78, 1.73, 1.73, 1.75, 1.74]],
    [[62.7, 62.7, 899.0, 2.83, 1.94, 1.94, 1.96, 1.93], [2.90, 2.90, 9.74, 1.84, 1.83, 1.83, 1.85, 1.83]],
];

/// Every terminal mode and a few control horizons on both plants, checked against the table of
/// `agents/MPC_NOTES.md` (J_x within 1 %; "div." rows bounded but ≥ 10 m final error, the others < 2 m;
/// no fallbacks): `cargo test -p auv-agents --release --lib terminal_mode_survey -- --ignored --nocapture`.
#[test]
#[ignore = "survey for MPC_NOTES.md (48 runs, ≈ 2 min in a debug build); run with --ignored"]
fn terminal_mode_survey() {
    for (s, kind) in SCHEMES.into_iter().enumerate() {
        for (t, terminal) in TerminalMode::ALL.into_iter().enumerate() {
            for nc in [1, 3] {
                let mpc = MpcParams { terminal, nc, ..MpcParams::default() };
                for (p, plant) in PLANTS.into_iter().enumerate() {
                    let o = run(kind, mpc, plant, 200);
                    eprintln!("{}", describe(kind, &mpc, plant, &o));
                    assert!(o.diverged.is_none(), "{kind} {terminal:?} nc {nc} {plant:?}: {:?}", o.diverged);
                    assert_eq!(o.fallbacks, 0, "{kind} {terminal:?} nc {nc} {plant:?}");
                    let col = if nc == 1 { t } else { 4 + t };
                    let what = format!("{kind} {} nc {nc} {plant:?} J_x", terminal.name());
                    close(&what, o.metrics.as_ref().unwrap().j_x, TERMINAL_TABLE[s][p][col], 0.01);
                    let div = plant == PlantModel::Nonlinear && nc == 1 && terminal != TerminalMode::Dare;
                    if div {
                        assert!(
                            o.final_pose_error >= 10.0,
                            "{what}: final {} is not a \"div.\" row",
                            o.final_pose_error
                        );
                    } else {
                        assert!(o.final_pose_error < 2.0, "{what}: final {}", o.final_pose_error);
                    }
                }
            }
        }
    }
}

/// How large ρ must be for the L1 penalty to reproduce the hard equality (exact penalty: ρ > ‖λ‖_∞), as
/// `agents/MPC_NOTES.md` states it: ρ = 1e9 and 1e11 reproduce the equality run for every scheme (to 1e-6);
/// ρ = 1e7 does for semi and decentralized but not for centralized (J_x 100.8 nonlinear, 3.03 linear); ρ = 1e5
/// is exact for none.
#[test]
#[ignore = "survey for MPC_NOTES.md (24 runs); run with --ignored"]
fn soft_penalty_exactness_survey() {
    for kind in SCHEMES {
        for plant in PLANTS {
            let hard = run(kind, MpcParams::thesis(), plant, 200).metrics.unwrap().j_x;
            for rho in [1e5, 1e7, 1e9, 1e11] {
                let mpc = MpcParams { terminal: TerminalMode::Soft, soft_penalty: rho, ..MpcParams::default() };
                let o = run(kind, mpc, plant, 200);
                eprintln!("rho={rho:e} {}", describe(kind, &mpc, plant, &o));
                let jx = o.metrics.as_ref().unwrap().j_x;
                let exact = (jx - hard).abs() <= 1e-6 * hard;
                let want_exact = rho >= 1e9 || (rho >= 1e7 && kind != SchemeKind::MpcCentralized);
                assert_eq!(exact, want_exact, "{kind} {plant:?} ρ = {rho:e}: J_x {jx} vs hard equality {hard}");
                if rho == 1e7 && kind == SchemeKind::MpcCentralized {
                    let want = if plant == PlantModel::Nonlinear { 100.8 } else { 3.03 };
                    close(&format!("centralized soft ρ = 1e7 {plant:?} J_x"), jx, want, 0.01);
                }
            }
        }
    }
}

/// Does the literal variant's error on the nonlinear plant keep growing? 100–600 steps (20–120 s). The notes:
/// no divergence and no fallback, the error bounded at 16.5–20.6 m however long it runs, J_x over [0, 40 s]
/// the same from 200 steps on.
#[test]
#[ignore = "survey for MPC_NOTES.md (12 runs up to 600 steps); run with --ignored"]
fn literal_variant_long_run() {
    let mpc = MpcParams::thesis();
    for kind in SCHEMES {
        let mut jx200 = None;
        for steps in [100, 200, 400, 600] {
            let o = run(kind, mpc, PlantModel::Nonlinear, steps);
            eprintln!("steps={steps} {}", describe(kind, &mpc, PlantModel::Nonlinear, &o));
            assert!(o.diverged.is_none() && o.steps_run == steps, "{kind} {steps}: {:?}", o.diverged);
            assert_eq!(o.fallbacks, 0, "{kind} {steps}");
            assert!((16.0..=21.0).contains(&o.final_pose_error), "{kind} {steps} steps: final {}", o.final_pose_error);
            let jx = o.metrics.as_ref().unwrap().j_x;
            if steps >= 200 {
                let j0 = *jx200.get_or_insert(jx);
                assert!((jx - j0).abs() <= 1e-3 * j0, "{kind} {steps} steps: J_x {jx} vs {j0} at 200 steps");
            }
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

/// Scenario 3 of chapter 4 (configs/thesis/ch4-loe40-fdi7.toml): 40 % LOE on vehicle 2's X axis at
/// t_f = 40 s, Γ̂ = 0.6 · 1.07 reported at t_f + t_d = 44 s (step 220), 600 steps, metrics over [40, 120] s.
pub(crate) fn loe40(accommodate: bool) -> Faulty {
    use auv_plant::{ActuatorFault, Axis, FaultKind};
    let fault = ActuatorFault { vehicle: 1, axis: Axis::X, t_f: 40.0, kind: FaultKind::Loe { loss: 0.4 } };
    let est = crate::fdi::FaultEstimate {
        vehicle: VehicleId::new(2).unwrap(),
        gamma_hat: [0.6 * 1.07, 1.0, 1.0],
        delay: Some(4.0),
    };
    Faulty { faults: vec![fault], fdi: accommodate.then(|| (220, vec![est])), window: Some((40.0, 120.0)) }
}

/// `agents/MPC_NOTES.md`, "Fault accommodation", nonlinear plant: J_x^s without recovery, J_x^s
/// accommodated, J_x without recovery, J_x accommodated, per scheme.
const ACCOMMODATION_TABLE: [[f64; 4]; 3] =
    [[0.7732, 0.2141, 0.3179, 0.0219], [0.7624, 0.1500, 0.3158, 0.0165], [0.7749, 0.2126, 0.3715, 0.0219]];

/// The redesign at t_f + t_d must remove most of the faulty vehicle's steady offset: accommodated J_x^s at
/// most half of the no-recovery J_x^s (measured: 0.19–0.28 of it). A redesign that does nothing gives the
/// ratio 1 and fails; so does one that only half-works.
#[test]
fn accommodation_after_a_40_percent_loe_halves_the_steady_state_error() {
    let mpc = MpcParams::default();
    for (s, kind) in SCHEMES.into_iter().enumerate() {
        let without = run_scenario(kind, mpc, PlantModel::Nonlinear, 600, &loe40(false));
        let with = run_scenario(kind, mpc, PlantModel::Nonlinear, 600, &loe40(true));
        eprintln!("no recovery: {}", describe(kind, &mpc, PlantModel::Nonlinear, &without));
        eprintln!("accommodated: {}", describe(kind, &mpc, PlantModel::Nonlinear, &with));
        assert!(with.diverged.is_none(), "{kind}: {:?}", with.diverged);
        assert!(with.final_pose_error < 0.5, "{kind}: final Σ‖pose error‖ {}", with.final_pose_error);
        let (w, wo) = (with.metrics.as_ref().unwrap(), without.metrics.as_ref().unwrap());
        assert!(
            w.j_x_s <= 0.5 * wo.j_x_s,
            "{kind}: J_x^s accommodated {} is not below half of no recovery {}",
            w.j_x_s,
            wo.j_x_s
        );
        let t = ACCOMMODATION_TABLE[s];
        close(&format!("{kind} J_x^s no recovery"), wo.j_x_s, t[0], 0.005);
        close(&format!("{kind} J_x^s accommodated"), w.j_x_s, t[1], 0.005);
        close(&format!("{kind} J_x no recovery"), wo.j_x, t[2], 0.005);
        close(&format!("{kind} J_x accommodated"), w.j_x, t[3], 0.01);
        assert_eq!(with.fallbacks, 0);
    }
}

/// `agents/MPC_NOTES.md`, "Fault accommodation", linear plant (columns as [`ACCOMMODATION_TABLE`]).
const ACCOMMODATION_TABLE_LINEAR: [[f64; 4]; 3] =
    [[0.7727, 0.2135, 0.3159, 0.0196], [0.7622, 0.1506, 0.3157, 0.0164], [0.7755, 0.2138, 0.3710, 0.0212]];

/// The chapter-4 numbers of `agents/MPC_NOTES.md` on both plants, checked against its tables:
/// `cargo test -p auv-agents --release --lib accommodation_survey -- --ignored --nocapture`.
#[test]
#[ignore = "survey for MPC_NOTES.md (12 runs of 600 steps); run with --ignored"]
fn accommodation_survey() {
    let mpc = MpcParams::default();
    for (s, kind) in SCHEMES.into_iter().enumerate() {
        for plant in PLANTS {
            let table = if plant == PlantModel::Nonlinear { ACCOMMODATION_TABLE } else { ACCOMMODATION_TABLE_LINEAR };
            let mut jxs = [0.0; 2];
            for (a, acc) in [false, true].into_iter().enumerate() {
                let o = run_scenario(kind, mpc, plant, 600, &loe40(acc));
                let m = o.metrics.as_ref().unwrap_or_else(|| panic!("{kind} {plant:?}: {:?}", o.diverged));
                eprintln!(
                    "{kind:<18} {plant:?} accommodate={acc}: J_x={:.4} J_x^s={:.4} J_u={:.4e} J_total={:.3} final={:.4}",
                    m.j_x, m.j_x_s, m.j_u, m.j_total, o.final_pose_error
                );
                let what = |f: &str| format!("{kind} {plant:?} accommodate={acc} {f}");
                close(&what("J_x^s"), m.j_x_s, table[s][a], 0.005);
                close(&what("J_x"), m.j_x, table[s][2 + a], 0.01);
                assert_eq!(o.fallbacks, 0);
                jxs[a] = m.j_x_s;
            }
            assert!(jxs[1] <= 0.5 * jxs[0], "{kind} {plant:?}: {jxs:?}");
        }
    }
}

#[test]
fn redesigned_prediction_uses_b_gamma_hat() {
    use super::{CentralizedMpc, DecentralizedMpc, SemiDecentralizedMpc};
    use crate::fdi::FaultEstimate;
    use nalgebra::{DMatrix, DVector};
    let design = thesis_design(5, MpcParams::default());
    let ids = design.graph.ids().to_vec();
    let g_hat = [0.642, 0.9, 1.0];
    let est = FaultEstimate { vehicle: ids[1], gamma_hat: g_hat, delay: Some(4.0) };
    let a = DMatrix::from_column_slice(6, 6, design.model.a.as_slice());
    let b = DMatrix::from_column_slice(6, 3, design.model.b.as_slice());
    let b_hat = &b * DMatrix::from_diagonal(&DVector::from_column_slice(&g_hat));
    // Oracle: step e(h+1) = A_s e(h) + B_s v (v held after N_c) and compare with f + Γ U.
    let check = |pred: &super::prediction::Prediction, a_s: &DMatrix<f64>, b_s: &DMatrix<f64>, what: &str| {
        let e0 = DVector::from_fn(a_s.nrows(), |i, _| 0.2 * ((i as f64) * 0.7).cos());
        let u = DVector::from_fn(pred.m() * pred.nc(), |i, _| 30.0 * ((i as f64) * 1.3).sin());
        let got = pred.free_response(&e0, &[]) + pred.gamma() * &u;
        let mut e = e0.clone();
        for h in 0..pred.np() {
            let v = u.rows(h.min(pred.nc() - 1) * pred.m(), pred.m()).into_owned();
            e = a_s * &e + b_s * v;
            let err = (&e - got.rows(h * e.len(), e.len())).abs().max();
            assert!(err < 1e-9 * (1.0 + e.abs().max()), "{what}: h {h} mismatch {err}");
        }
    };
    // Centralized: Ā = I ⊗ A, B̄ = [w_ij B Γ̂_j] on the complete graph.
    let mut c = CentralizedMpc::new(&design).unwrap();
    c.on_fault_estimate(&est).unwrap();
    assert_eq!(c.gamma_hat()[1], g_hat);
    let full = design.graph.with_topology(&Topology::Complete).unwrap();
    let w = full.w();
    let mut bbar = DMatrix::zeros(30, 15);
    for i in 0..5 {
        for j in 0..5 {
            let bj = if j == 1 { &b_hat } else { &b };
            bbar.view_mut((6 * i, 3 * j), (6, 3)).copy_from(&(bj * w[(i, j)]));
        }
    }
    check(c.qp().prediction(), &super::kron_eye(5, &a), &bbar, "centralized");
    assert!(c.design_report().riccati_iterations > 0);
    // Semi: agent 2 predicts with w_22 B Γ̂_2; the others ignore an estimate of a vehicle not their own.
    let w = design.graph.w();
    let mut s = SemiDecentralizedMpc::new(&design, 1).unwrap();
    s.on_fault_estimate(&est).unwrap();
    check(s.qp().prediction(), &a, &(&b_hat * w[(1, 1)]), "semi");
    let mut s0 = SemiDecentralizedMpc::new(&design, 0).unwrap();
    s0.on_fault_estimate(&est).unwrap();
    check(s0.qp().prediction(), &a, &(&b * w[(0, 0)]), "semi, neighbour's estimate");
    // Decentralized: the own column of the stacked model is B Γ̂.
    let mut d = DecentralizedMpc::new(&design, 1).unwrap();
    d.on_fault_estimate(&est).unwrap();
    assert_eq!(d.gamma_hat(), g_hat);
    let closed = design.graph.closed_neighbourhood(1);
    let mut bi = DMatrix::zeros(18, 9);
    for (r, &j) in closed.iter().enumerate() {
        for (cc, &nn) in closed.iter().enumerate() {
            let bn = if cc == 0 { &b_hat } else { &b };
            bi.view_mut((6 * r, 3 * cc), (6, 3)).copy_from(&(bn * w[(j, nn)]));
        }
    }
    check(d.qp().prediction(), &super::kron_eye(3, &a), &bi, "decentralized");
    // A malformed estimate is a typed error, not a panic.
    let bad = FaultEstimate { vehicle: ids[1], gamma_hat: [f64::NAN, 1.0, 1.0], delay: None };
    assert!(d.on_fault_estimate(&bad).is_err());
}

#[test]
fn shifted_bounds_keep_the_command_inside_the_saturation_limits() {
    use super::{SemiDecentralizedMpc, input_error_bounds_faulty};
    use crate::fdi::FaultEstimate;
    let design = thesis_design(5, MpcParams::default());
    let ids = design.graph.ids().to_vec();
    let g = [0.5, 1.0, 1.0];
    // [4.4d]: δu ∈ [−τ_max − u*/Γ̂, τ_max − u*/Γ̂]: X axis [−400 − 340, 400 − 340].
    let (lb, ub) = input_error_bounds_faulty(&design, &g);
    assert!((lb[0] + 740.0).abs() < 1e-9 && (ub[0] - 60.0).abs() < 1e-9);
    let mut s = SemiDecentralizedMpc::new(&design, 1).unwrap();
    s.on_fault_estimate(&FaultEstimate { vehicle: ids[1], gamma_hat: g, delay: None }).unwrap();
    // Far behind its slot: the MPC wants full forward thrust; the command saturates at τ_max, not beyond.
    let mut x = table_3_2(5)[1];
    x[0] -= 50.0;
    let meas = [MeasuredState { vehicle: ids[1], age: 0, state: x }];
    let d = s.step(&Observation { step: 0, measurements: &meas, received: &[] }).unwrap();
    let u = d.commands[0].1;
    assert!(u[0] <= 400.0 + 1e-6 && u[0] > 399.0, "u_x = {}", u[0]);
    assert_eq!(d.share.unwrap().gamma_hat, Some(g));
}
