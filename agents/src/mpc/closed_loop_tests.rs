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

#[test]
fn accommodation_after_a_40_percent_loe_does_not_lose_to_no_recovery() {
    let mpc = MpcParams::default();
    for kind in SCHEMES {
        let without = run_scenario(kind, mpc, PlantModel::Nonlinear, 600, &loe40(false));
        let with = run_scenario(kind, mpc, PlantModel::Nonlinear, 600, &loe40(true));
        eprintln!("no recovery: {}", describe(kind, &mpc, PlantModel::Nonlinear, &without));
        eprintln!("accommodated: {}", describe(kind, &mpc, PlantModel::Nonlinear, &with));
        assert!(with.diverged.is_none(), "{kind}: {:?}", with.diverged);
        assert!(with.final_pose_error < 0.5, "{kind}: final Σ‖pose error‖ {}", with.final_pose_error);
        let (w, wo) = (with.metrics.as_ref().unwrap(), without.metrics.as_ref().unwrap());
        assert!(w.j_x_s <= wo.j_x_s + 1e-9, "{kind}: J_x^s accommodated {} > no recovery {}", w.j_x_s, wo.j_x_s);
        assert_eq!(with.fallbacks, 0);
    }
}

/// The numbers of `agents/MPC_NOTES.md` (chapter 4) on both plants:
/// `cargo test -p auv-agents --release --lib accommodation_survey -- --ignored --nocapture`.
#[test]
#[ignore = "survey for MPC_NOTES.md"]
fn accommodation_survey() {
    let mpc = MpcParams::default();
    for kind in SCHEMES {
        for plant in [PlantModel::Nonlinear, PlantModel::Linear] {
            for acc in [false, true] {
                let o = run_scenario(kind, mpc, plant, 600, &loe40(acc));
                let m = o.metrics.as_ref();
                eprintln!(
                    "{kind:<18} {plant:?} accommodate={acc}: J_x={:.4} J_x^s={:.4} J_u={:.4e} J_total={:.3} final={:.4}",
                    m.map_or(f64::NAN, |m| m.j_x),
                    m.map_or(f64::NAN, |m| m.j_x_s),
                    m.map_or(f64::NAN, |m| m.j_u),
                    m.map_or(f64::NAN, |m| m.j_total),
                    o.final_pose_error
                );
            }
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
