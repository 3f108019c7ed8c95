//! Unit tests of the MPC schemes on the thesis's team: missing and malformed data, the redesigned
//! prediction model, the shifted input bounds; and the team fixtures other modules' tests share. The
//! closed-loop checks (the schemes stepped against the plant) are `lockstep/tests/mpc_closed_loop.rs`,
//! run through the lockstep runner. The team is [`crate::testing::TestTeam::thesis`].

use super::MpcParams;
use crate::controller::{Controller, MeasuredState, Observation, Received, Share};
use crate::design::TeamDesign;
use crate::graph::Topology;
use crate::kind::SchemeKind;
use crate::testing::{TestTeam, table_3_2};
use auv_plant::{State, VehicleId};

#[test]
fn missing_and_stale_data_degrade_but_never_panic() {
    use crate::controller::ControlError;
    let design = TestTeam::thesis(5).build();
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

#[test]
fn redesigned_prediction_uses_b_gamma_hat() {
    use super::{CentralizedMpc, DecentralizedMpc, SemiDecentralizedMpc};
    use crate::fdi::FaultEstimate;
    use nalgebra::{DMatrix, DVector};
    let design = TestTeam::thesis(5).build();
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
    let design = TestTeam::thesis(5).build();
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

/// The virtual leader x^*(k) of `design`.
fn units_leader(design: &TeamDesign, k: u64) -> State {
    crate::formation::VirtualLeader::new(design.model.clone(), design.leader_initial, design.u_star).at(k)
}

/// Each scheme counts every solve in its unit statistics by the path that produced it (interior, active set
/// or Clarabel), and with `solver = "checked"` reports a difference to Clarabel; the reference mode takes no
/// fast path. A large first error saturates the thrusters, so the active set is among the paths.
#[test]
fn every_solve_is_counted_by_its_path() {
    use super::QpSolverKind;
    for solver in [QpSolverKind::Fast, QpSolverKind::Clarabel, QpSolverKind::Checked] {
        let design = TestTeam::thesis(5).mpc(MpcParams { solver, ..MpcParams::default() }).build();
        for kind in [SchemeKind::MpcSemi, SchemeKind::MpcDecentralized, SchemeKind::MpcCentralized] {
            let mut units = kind.build(&design).unwrap();
            let ids = design.graph.ids().to_vec();
            // Two steps 8 m off (saturated), then two on the reference (the interior law).
            let at = |k: u64| -> Vec<MeasuredState> {
                (0..5)
                    .map(|i| MeasuredState {
                        vehicle: ids[i],
                        age: 0,
                        state: if k < 2 {
                            State::new(8.0, -3.0 + i as f64, 0.4, 0.0, 0.0, 0.0)
                        } else {
                            design.formation.desired(i, &units_leader(&design, k))
                        },
                    })
                    .collect()
            };
            let steps = 4u64;
            for k in 0..steps {
                let all = at(k);
                for (i, u) in units.iter_mut().enumerate() {
                    let meas = if kind.is_centralized() { all.clone() } else { vec![all[i]] };
                    u.step(&Observation { step: k, measurements: &meas, received: &[] }).unwrap();
                }
            }
            let r = units[0].design_report();
            let what = format!("{kind} {}", solver.name());
            assert_eq!(r.qp_unconstrained + r.qp_active_set + r.qp_clarabel, steps, "{what}");
            match solver {
                QpSolverKind::Clarabel => assert_eq!((r.qp_clarabel, r.qp_check_difference), (steps, None), "{what}"),
                _ => {
                    assert_eq!(r.qp_clarabel, 0, "{what}");
                    assert!(r.qp_active_set > 0 && r.qp_unconstrained > 0, "{what}: both fast paths: {r:?}");
                }
            }
            match (solver, r.qp_check_difference) {
                (QpSolverKind::Checked, Some(d)) => assert!(d <= 1e-6, "{what}: {d:e}"),
                (QpSolverKind::Checked, None) => panic!("{what}: no difference reported"),
                (_, d) => assert_eq!(d, None, "{what}"),
            }
        }
    }
}
