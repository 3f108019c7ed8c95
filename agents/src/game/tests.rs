//! Tests of the game solvers against their defining properties (Theorem 2.2, Definitions 2.1–2.2,
//! Algorithm 3.1) and of the distributed protocol.

use super::bargaining::{alpha_hat, nash_bargaining, pareto};
use super::centralized::{self, Mode};
use super::coupled::*;
use super::exchange::{GainExchange, neighbour_delivery, run_exchange};
use super::lyapunov::expected_cost;
use super::model::{VehicleBlocks, sub_game};
use super::semi::design_exchange;
use super::*;
use crate::design::TeamDesign;
use crate::graph::Topology;
use crate::riccati;
use crate::testing::TestTeam;
use auv_plant::VehicleId;
use nalgebra::DMatrix;

mod exchange;

fn centralized_game(n: usize, gamma: &[[f64; 3]]) -> LqGame {
    let d = TestTeam::thesis(n).topology(Topology::Complete).build();
    let blocks = VehicleBlocks::new(&d.model, &d.control.game);
    sub_game(&blocks, &d.graph.w(), &(0..n).collect::<Vec<_>>(), gamma)
}

fn m1(v: f64) -> DMatrix<f64> {
    DMatrix::from_element(1, 1, v)
}

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).abs().max() / a.abs().max().max(1e-300)
}

/// Player i's expected cost of strategies k, +∞ when they do not stabilise.
fn cost(game: &LqGame, i: usize, k: &[DMatrix<f64>]) -> f64 {
    game.cost_matrix(i, k).map(|p| expected_cost(&p)).unwrap_or(f64::INFINITY)
}

/// Deterministic pseudo-random perturbation directions.
fn direction(rows: usize, cols: usize, seed: u64) -> DMatrix<f64> {
    let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    DMatrix::from_fn(rows, cols, |_, _| {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    })
}

#[test]
fn centralized_nash_satisfies_2_48_and_2_49() {
    let g = centralized_game(5, &[[1.0; 3]; 5]);
    let opts = SolverOptions::default();
    let s = solve_nash(&g, &opts).unwrap();
    let (r48, r49) = g.residuals(&s.k, &s.p);
    assert!(r48 < opts.tolerance && r49 < opts.tolerance, "residuals {r48:e}, {r49:e}");
    assert!(s.spectral_radius < 1.0);
    assert!(s.iterations > 10 && s.iterations < opts.max_iter, "{} iterations", s.iterations);
    assert_eq!(s.k[0].shape(), (3, 30));
}

#[test]
fn nash_property_checked_independently() {
    // A faulty team so that the players are not all alike.
    let mut gamma = [[1.0; 3]; 5];
    gamma[1] = [0.6, 1.0, 1.0];
    let g = centralized_game(5, &gamma);
    let opts = SolverOptions::default();
    let s = solve_nash(&g, &opts).unwrap();
    for i in 0..g.players() {
        // Best response (one DARE with the others fixed) reproduces K_i ...
        let br = g.best_response(i, &s.k, &opts).unwrap();
        assert!(rel(&br.k, &s.k[i]) < 1e-6, "player {i}: best response differs by {:e}", rel(&br.k, &s.k[i]));
        // ... and no unilateral deviation lowers J_i [2.47].
        let j0 = cost(&g, i, &s.k);
        assert!((j0 - br.p.trace()).abs() / j0 < 1e-6);
        for seed in 0..6 {
            for h in [1e-3, -1e-3, 1e-2] {
                let mut k = s.k.clone();
                k[i] += direction(3, 30, seed + 10 * i as u64) * (h * s.k[i].abs().max());
                assert!(cost(&g, i, &k) >= j0 * (1.0 - 1e-9), "player {i} gains by deviating");
            }
        }
    }
}

/// The symmetric 2-player scalar game x⁺ = x + u₁ + u₂, q_i = r_i = 1 by hand: with k₁ = k₂ = k, p₁ = p₂ = p,
/// [2.48] gives k = p/(2p + 1) and [2.49] reduces to 4p³ − p² − 4p − 1 = 0.
#[test]
fn two_player_scalar_game_by_hand_and_by_best_response() {
    let f = |p: f64| 4.0 * p.powi(3) - p * p - 4.0 * p - 1.0;
    let (mut lo, mut hi) = (1.0, 2.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 { hi = mid } else { lo = mid }
    }
    let p = 0.5 * (lo + hi);
    let k = p / (2.0 * p + 1.0);
    let g = LqGame { a: m1(1.0), b: vec![m1(1.0), m1(1.0)], q: vec![m1(1.0), m1(1.0)], r: vec![m1(1.0), m1(1.0)] };
    let opts = SolverOptions { tolerance: 1e-13, max_iter: 1000 };
    let s = solve_nash(&g, &opts).unwrap();
    for i in 0..2 {
        assert!((s.p[i][(0, 0)] - p).abs() < 1e-10, "{} vs {p}", s.p[i][(0, 0)]);
        assert!((s.k[i][(0, 0)] - k).abs() < 1e-10);
    }
    let br = solve_nash_best_response(&g, vec![m1(0.0), m1(0.0)], &opts).unwrap();
    assert!((br.k[0][(0, 0)] - k).abs() < 1e-9 && (br.k[1][(0, 0)] - k).abs() < 1e-9);

    // An asymmetric scalar game: the two algorithms agree.
    let g = LqGame { a: m1(1.2), b: vec![m1(1.0), m1(0.5)], q: vec![m1(2.0), m1(0.5)], r: vec![m1(1.0), m1(3.0)] };
    let a = solve_nash(&g, &opts).unwrap();
    let b = solve_nash_best_response(&g, vec![m1(0.5), m1(0.5)], &opts).unwrap();
    for i in 0..2 {
        assert!((a.k[i][(0, 0)] - b.k[i][(0, 0)]).abs() < 1e-8, "player {i}: {} vs {}", a.k[i], b.k[i]);
        assert!((a.p[i][(0, 0)] - b.p[i][(0, 0)]).abs() < 1e-7);
    }
    let (r48, r49) = g.residuals(&a.k, &a.p);
    assert!(r48 < 1e-12 && r49 < 1e-12);
}

#[test]
fn failures_are_typed() {
    let g = centralized_game(3, &[[1.0; 3]; 3]);
    let e = solve_nash(&g, &SolverOptions { tolerance: 1e-10, max_iter: 3 }).unwrap_err();
    assert!(matches!(e, GameError::NotConverged { iterations: 3, .. }), "{e}");
    // Unstable and uncontrollable: the recursion blows up.
    let bad = LqGame { a: m1(2.0), b: vec![m1(0.0), m1(0.0)], q: vec![m1(1.0), m1(1.0)], r: vec![m1(1.0), m1(1.0)] };
    assert!(matches!(solve_nash(&bad, &SolverOptions::default()), Err(GameError::NotConverged { .. })));
    // Nobody cares about x (Q_i = 0): P_i = 0, K_i = 0 is the fixed point, and it does not stabilise a = 2.
    let idle = LqGame { a: m1(2.0), b: vec![m1(1.0), m1(1.0)], q: vec![m1(0.0), m1(0.0)], r: vec![m1(1.0), m1(1.0)] };
    assert!(
        matches!(solve_nash(&idle, &SolverOptions::default()), Err(GameError::NotStabilising(r)) if (r - 2.0).abs() < 1e-12)
    );
    let neg = LqGame { r: vec![m1(1.0), m1(-1.0)], ..bad.clone() };
    assert_eq!(solve_nash(&neg, &SolverOptions::default()), Err(GameError::RNotPositiveDefinite(1)));
    let dims = LqGame { q: vec![m1(1.0)], ..bad.clone() };
    assert!(matches!(solve_nash(&dims, &SolverOptions::default()), Err(GameError::Dimensions(_))));
}

/// Each size check on its own: one wrong dimension, everything else right, is refused (and the right game
/// passes).
#[test]
fn every_size_check_refuses_on_its_own() {
    let ok = LqGame {
        a: DMatrix::identity(2, 2),
        b: vec![DMatrix::from_element(2, 1, 1.0), DMatrix::from_element(2, 1, 0.5)],
        q: vec![DMatrix::identity(2, 2), DMatrix::identity(2, 2)],
        r: vec![m1(1.0), m1(2.0)],
    };
    assert_eq!(ok.validate(), Ok(()));
    let wrong = [
        LqGame { a: DMatrix::zeros(2, 3), ..ok.clone() },
        LqGame { b: vec![], q: vec![], r: vec![], ..ok.clone() },
        LqGame { q: vec![DMatrix::identity(2, 2)], ..ok.clone() },
        LqGame { r: vec![m1(1.0)], ..ok.clone() },
        LqGame { b: vec![DMatrix::from_element(3, 1, 1.0), ok.b[1].clone()], ..ok.clone() },
        LqGame { q: vec![DMatrix::identity(3, 3), ok.q[1].clone()], ..ok.clone() },
        LqGame { r: vec![DMatrix::identity(2, 2), ok.r[1].clone()], ..ok.clone() },
    ];
    for (k, g) in wrong.iter().enumerate() {
        assert!(matches!(g.validate(), Err(GameError::Dimensions(_))), "case {k}: {:?}", g.validate());
    }
}

/// The residuals of [2.48] and [2.49] of a scalar two-player game at a P, K that is not a solution, worked out
/// by hand: a = 1.2, b = (1, 0.5), q = (1, 2), r = (1, 1), P = (3, 4), K = (0.5, 0.2). [2.48]: M = [[4, 1.5],
/// [2, 2]], right side (3.6, 2.4), M K − rhs = (−1.3, −1.0), relative 1.3 / 3.6. [2.49]: A_cl = 0.6, so
/// 0.36·3 + 1 + 0.25 − 3 = −0.67 (relative 0.67 / 3) and 0.36·4 + 2 + 0.04 − 4 = −0.52 (relative 0.13).
#[test]
fn residuals_of_a_non_solution_by_hand() {
    let g = LqGame { a: m1(1.2), b: vec![m1(1.0), m1(0.5)], q: vec![m1(1.0), m1(2.0)], r: vec![m1(1.0), m1(1.0)] };
    let (r48, r49) = g.residuals(&[m1(0.5), m1(0.2)], &[m1(3.0), m1(4.0)]);
    assert!((r48 - 1.3 / 3.6).abs() < 1e-14, "{r48}");
    assert!((r49 - 0.67 / 3.0).abs() < 1e-14, "{r49}");
    // Below 1, the normalisation is by 1: P = (0.5, 0.5), K = (0, 0): M K − rhs = −(0.6, 0.3), A_cl = 1.2.
    let (r48, r49) = g.residuals(&[m1(0.0), m1(0.0)], &[m1(0.5), m1(0.5)]);
    assert!((r48 - 0.6).abs() < 1e-14, "{r48}");
    // 1.44·0.5 + 2 − 0.5 = 2.22 for player 2, 1.44·0.5 + 1 − 0.5 = 1.22 for player 1.
    assert!((r49 - 2.22).abs() < 1e-14, "{r49}");
}

#[test]
fn pareto_solution_minimises_the_weighted_cost() {
    let mut gamma = [[1.0; 3]; 4];
    gamma[2] = [0.7, 1.0, 0.9];
    let g = centralized_game(4, &gamma);
    let alpha = [0.3, 0.2, 0.15, 0.35];
    let s = pareto(&g, &alpha, &SolverOptions::default()).unwrap();
    let jc = |k: &[DMatrix<f64>]| (0..4).map(|i| alpha[i] * cost(&g, i, k)).sum::<f64>();
    let best = jc(&s.k);
    // Σ α_i J_i = tr P̄(α) [3.19].
    assert!((best - s.p.trace()).abs() / best < 1e-8, "{best} vs {}", s.p.trace());
    for seed in 0..8 {
        for h in [1e-3, -1e-3, 1e-2] {
            let mut k = s.k.clone();
            for (i, ki) in k.iter_mut().enumerate() {
                *ki += direction(3, 24, seed * 7 + i as u64) * (h * s.k[i].abs().max());
            }
            assert!(jc(&k) >= best * (1.0 - 1e-9));
        }
    }
    // Each player's Pareto gain satisfies [3.18] with P̄(α).
    for (i, ai) in alpha.iter().enumerate() {
        let others = g.closed_loop_without(&s.k, Some(i));
        let bt = g.b[i].transpose() * &s.p;
        let ki = (&g.r[i] * *ai + &bt * &g.b[i]).lu().solve(&(bt * others)).unwrap();
        assert!(rel(&ki, &s.k[i]) < 1e-7, "[3.18] for player {i}: {:e}", rel(&ki, &s.k[i]));
    }
}

#[test]
fn algorithm_3_1_terminates_by_its_rule_and_down_weights_the_faulty_agent() {
    let opts = SolverOptions::default();
    // Nominal, complete graph: symmetric players, α = 1/N.
    let g = centralized_game(5, &[[1.0; 3]; 5]);
    let threat: Vec<f64> = solve_nash(&g, &opts).unwrap().p.iter().map(expected_cost).collect();
    let b = nash_bargaining(&g, &threat, &opts, 500).unwrap();
    assert!(b.alpha.iter().all(|a| (a - 0.2).abs() < 1e-9), "{:?}", b.alpha);
    // Symmetric players: α̂ = α⁰ = 1/N at once, so one pass, and the Riccati count is that pass's DARE plus
    // the final solve's.
    assert_eq!(b.iterations, 1);
    let first = pareto(&g, &[0.2; 5], &opts).unwrap();
    assert_eq!(b.riccati_iterations, first.iterations + b.solution.iterations);
    // A fault on vehicle 2.
    let mut gamma = [[1.0; 3]; 5];
    gamma[1] = [0.6, 1.0, 1.0];
    let g = centralized_game(5, &gamma);
    let threat: Vec<f64> = solve_nash(&g, &opts).unwrap().p.iter().map(expected_cost).collect();
    let b = nash_bargaining(&g, &threat, &opts, 500).unwrap();
    // Line 6's rule at the last pass: everyone gains from cooperating, and α̂ is within 0.01 of α⁰.
    assert!(b.costs_tested.iter().zip(&threat).all(|(j, d)| j <= d));
    let hat = alpha_hat(&threat, &b.costs_tested).unwrap();
    assert!(hat.iter().zip(&b.alpha_tested).all(|(h, a)| (h - a).abs() < 0.01));
    assert!((b.alpha.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    let min = b.alpha.iter().copied().fold(f64::INFINITY, f64::min);
    assert_eq!(b.alpha[1], min, "faulty agent should get the lowest weight: {:?}", b.alpha);
    // [2.46] holds approximately at the N-solution: α_i (J_i^d − J_i) nearly equal.
    let prod: Vec<f64> = (0..5).map(|i| b.alpha_tested[i] * (threat[i] - b.costs_tested[i])).collect();
    let (lo, hi) = prod.iter().fold((f64::INFINITY, 0.0f64), |(l, h), v| (l.min(*v), h.max(*v)));
    assert!(hi / lo < 1.2, "{prod:?}");
}

#[test]
fn best_response_from_zero_neighbour_gains_has_no_solution() {
    // The prototype's finding: with K̂_j = 0 the neighbours' unit-circle modes are undetectable from z_i.
    let d = TestTeam::thesis(5).build();
    let blocks = VehicleBlocks::new(&d.model, &d.control.game);
    let g = sub_game(&blocks, &d.graph.w(), &d.graph.closed_neighbourhood(0), &[[1.0; 3]; 3]);
    let zeros = vec![DMatrix::zeros(3, 18); 3];
    assert!(g.best_response(0, &zeros, &SolverOptions::default()).is_err());
}

#[test]
fn params_parse_default_and_validate() {
    let p: GameParams = toml_like_default();
    assert_eq!(p, GameParams::default());
    assert_eq!(p.r, [10.0; 3]);
    assert!(p.validate().is_ok());
    let bad = GameParams { r: [10.0, 0.0, 10.0], ..p };
    assert_eq!(bad.validate().unwrap_err().field, "control.game.r");
    let bad = GameParams { tolerance: 0.0, ..p };
    assert_eq!(bad.validate().unwrap_err().field, "control.game.tolerance");
    let bad = GameParams { max_iter: 0, ..p };
    assert_eq!(bad.validate().unwrap_err().field, "control.game.max_iter");
}

fn toml_like_default() -> GameParams {
    // Missing fields take the defaults (container-level #[serde(default)]); unknown fields are rejected.
    let v = serde::de::value::MapDeserializer::<_, serde::de::value::Error>::new(std::iter::empty::<(&str, f64)>());
    let p = <GameParams as serde::Deserialize>::deserialize(v).unwrap();
    let unknown = serde::de::value::MapDeserializer::<_, serde::de::value::Error>::new([("qq", 1.0)].into_iter());
    assert!(<GameParams as serde::Deserialize>::deserialize(unknown).is_err());
    p
}

#[test]
fn decentralized_local_game_is_a_nash_equilibrium_of_3_37_3_38() {
    let d = TestTeam::thesis(5).build();
    let blocks = VehicleBlocks::new(&d.model, &d.control.game);
    let g = sub_game(&blocks, &d.graph.w(), &d.graph.closed_neighbourhood(2), &[[1.0; 3]; 3]);
    let s = super::decentralized::local_game(&d, 2, [1.0; 3]).unwrap();
    let (r48, r49) = g.residuals(&s.k, &s.p);
    assert!(r48 < 1e-10 && r49 < 1e-10);
    for i in 0..3 {
        assert!(rel(&g.best_response(i, &s.k, &SolverOptions::default()).unwrap().k, &s.k[i]) < 1e-6);
    }
    // The reported ρ is the local closed loop's, and it is stable.
    let rho = riccati::spectral_radius(&g.closed_loop(&s.k));
    assert!(rho < 1.0, "local closed loop ρ = {rho}");
    assert!((rho - s.spectral_radius).abs() < 1e-12, "reported ρ {} vs {rho}", s.spectral_radius);
    // Every agent applying only its own K_ii on its truncated neighbourhood model [3.36]: the team loop the
    // scheme actually closes is stable too (it is not implied by the local games).
    let gains: Vec<(Vec<usize>, DMatrix<f64>)> = (0..5)
        .map(|i| {
            let k = super::decentralized::local_game(&d, i, [1.0; 3]).unwrap().k.swap_remove(0);
            (d.graph.closed_neighbourhood(i), k)
        })
        .collect();
    let team = riccati::spectral_radius(&super::model::team_closed_loop(&blocks, &d.graph.w(), &gains, &[[1.0; 3]; 5]));
    eprintln!("decentralized: local ρ {rho:.6}, team ρ {team:.6}");
    assert!(team < 1.0, "team closed loop ρ = {team}");
}

#[test]
fn central_unit_redesigns_on_fault_estimates() {
    use crate::controller::Controller;
    let d = TestTeam::thesis(5).topology(Topology::Complete).build();
    let mut c = centralized::GameCentral::new(&d, Mode::Cooperative).unwrap();
    assert!(c.alpha().unwrap().iter().all(|a| (a - 0.2).abs() < 1e-9));
    let before = c.design_report().riccati_iterations;
    let est = crate::fdi::FaultEstimate {
        vehicle: VehicleId::new(2).unwrap(),
        gamma_hat: [0.64, 1.0, 1.0],
        delay: Some(4.0),
    };
    c.on_fault_estimate(&est).unwrap();
    assert!(c.design_report().riccati_iterations > before);
    assert_eq!(c.gamma_hat()[1], [0.64, 1.0, 1.0]);
    let alpha = c.alpha().unwrap();
    assert!(alpha[1] < 0.2 && alpha[0] > 0.2, "{alpha:?}");
}

#[test]
fn bargaining_weights_after_faults_on_2_4_5() {
    // Table 4.13's case: 40 / 20 / 40 % LOE on the X axes of AUVs 2, 4, 5 with a 7 % FDI error.
    let d = TestTeam::thesis(5).topology(Topology::Complete).build();
    let mut gamma = [[1.0; 3]; 5];
    for (i, loss) in [(1, 0.4), (3, 0.2), (4, 0.4)] {
        gamma[i][0] = (1.0 - loss) * 1.07;
    }
    let c = centralized::design(&d, Mode::Cooperative, &gamma).unwrap();
    let b = c.bargain.unwrap();
    eprintln!("α after faults on 2, 4, 5: {:?} ({} passes)", b.alpha, b.iterations);
    // The faulty agents get lower weights than the healthy ones, the worst faults the lowest.
    assert!(b.alpha[1] < b.alpha[3] && b.alpha[3] < b.alpha[0], "{:?}", b.alpha);
    assert!((b.alpha[1] - b.alpha[4]).abs() < 1e-6 && (b.alpha[0] - b.alpha[2]).abs() < 1e-6);
}

#[test]
fn report_shows_alpha_and_redesign_iterations_after_a_fault() {
    use crate::controller::Controller;
    let d = TestTeam::thesis(5).topology(Topology::Complete).build();
    let mut c = centralized::GameCentral::new(&d, Mode::Cooperative).unwrap();
    let r0 = c.design_report();
    assert_eq!(r0.alpha.as_deref().map(<[f64]>::len), Some(5));
    assert_eq!((r0.redesigns, r0.redesign_iterations, r0.predicted_cost.is_none()), (0, 0, true));
    // A few settled steps so the unit has an error history, then the estimate (t_d = 4 s = 20 steps).
    let ids = d.graph.ids().to_vec();
    let mut leader = crate::formation::VirtualLeader::new(d.model.clone(), d.leader_initial, d.u_star);
    for k in 0..30u64 {
        let xs = leader.at(k);
        let meas: Vec<_> = (0..5)
            .map(|i| crate::controller::MeasuredState { vehicle: ids[i], age: 0, state: d.formation.desired(i, &xs) })
            .collect();
        c.step(&crate::controller::Observation { step: k, measurements: &meas, received: &[] }).unwrap();
    }
    let est = crate::fdi::FaultEstimate { vehicle: ids[1], gamma_hat: [0.642, 1.0, 1.0], delay: Some(4.0) };
    c.on_fault_estimate(&est).unwrap();
    let r = c.design_report();
    assert_eq!(r.redesigns, 1);
    assert!(r.redesign_iterations > 0 && r.riccati_iterations == r0.riccati_iterations + r.redesign_iterations);
    let alpha = r.alpha.unwrap();
    assert!(alpha[1] < 0.2 && alpha[0] > 0.2, "{alpha:?}");
    let pc = c.predicted_cost().unwrap();
    assert_eq!(r.predicted_cost, Some(pc.total), "the statistics carry the index's total");
    eprintln!("cooperative, settled team, 40 % LOE, t_d = 4 s: {pc:?}");
    assert_eq!(pc.delay_steps, 20);
    assert!(pc.gamma_assumed && pc.estimation == 0.0 && pc.delay > 0.0 && pc.nominal > 0.0);
}

/// C15: the predicted index [4.14] / [4.24] grows with the FDI delay and with |ε| (ε = Γ − Γ̂ < 0: the
/// emulator's Γ̂ = Γ (1 + error) over-estimates).
#[test]
fn performance_index_grows_with_the_fdi_delay_and_error() {
    let d = TestTeam::thesis(5).topology(Topology::Complete).build();
    for mode in [Mode::NonCooperative, Mode::Cooperative] {
        let c = centralized::GameCentral::new(&d, mode).unwrap();
        let nominal = centralized::design(&d, mode, &[[1.0; 3]; 5]).unwrap();
        let mut gamma = [[1.0; 3]; 5];
        gamma[1][0] = 0.6;
        let e_f = nalgebra::DVector::from_fn(30, |i, _| if i % 6 < 3 { 0.01 } else { 0.0 });
        let mut by_error = Vec::new();
        for err in [0.0, 0.07, 0.2] {
            let mut hat = gamma;
            hat[1][0] = 0.6 * (1.0 + err);
            let acc = centralized::design(&d, mode, &hat).unwrap();
            let by_delay: Vec<f64> = [0, 10, 20, 30]
                .iter()
                .map(|&steps| c.performance_index(&nominal, &acc, &gamma, &hat, &e_f, steps).unwrap().total)
                .collect();
            eprintln!("{mode:?} error {err}: index by t_d = 0/2/4/6 s: {by_delay:?}");
            assert!(by_delay.windows(2).all(|w| w[1] > w[0]), "{mode:?} error {err}: {by_delay:?}");
            let pc = c.performance_index(&nominal, &acc, &gamma, &hat, &e_f, 20).unwrap();
            assert!(pc.estimation >= 0.0 && (err == 0.0) == (pc.estimation == 0.0), "{pc:?}");
            by_error.push(pc.total);
        }
        eprintln!("{mode:?} t_d = 4 s: index by error 0/7/20 %: {by_error:?}");
        assert!(by_error.windows(2).all(|w| w[1] > w[0]), "{mode:?}: {by_error:?}");
    }
}

/// α̂ of Algorithm 3.1 line 5 on numbers worked by hand: gains g = J^d − J = (1, 2, 4) give
/// α̂ ∝ (2·4, 1·4, 1·2) = (8, 4, 2) / 14; no α̂ when a gain is negative, when every product is zero or a
/// gain is not finite; gains so large or so many that their products leave the floating-point range still
/// give α̂.
#[test]
fn alpha_hat_by_hand_and_its_refusals() {
    let a = alpha_hat(&[2.0, 3.0, 5.0], &[1.0, 1.0, 1.0]).unwrap();
    for (got, want) in a.iter().zip([8.0 / 14.0, 4.0 / 14.0, 2.0 / 14.0]) {
        assert!((got - want).abs() < 1e-15, "{a:?}");
    }
    // Two-player: α̂ ∝ (g_2, g_1).
    assert_eq!(alpha_hat(&[1.0, 4.0], &[0.0, 1.0]), Some(vec![0.75, 0.25]));
    // g = (2, 3, −1): products (−3, −2, 6) sum to 1 > 0, but two are negative.
    assert_eq!(alpha_hat(&[3.0, 4.0, 0.0], &[1.0, 1.0, 1.0]), None);
    // g = (0, 0, 1): every product is 0.
    assert_eq!(alpha_hat(&[1.0, 1.0, 2.0], &[1.0, 1.0, 1.0]), None);
    // Gains that are not finite give no α̂.
    assert_eq!(alpha_hat(&[f64::INFINITY, 1.0, 1.0], &[0.0; 3]), None);
    // Products of 1e200 would overflow to ∞ and 100 players' products of 1e-4 underflow to 0 (1e-396):
    // α̂ does not depend on the gains' scale, and comes out equal.
    let hat = alpha_hat(&[1e200; 3], &[0.0; 3]).unwrap();
    assert!(hat.iter().all(|a| (a - 1.0 / 3.0).abs() < 1e-15), "{hat:?}");
    let hat = alpha_hat(&[2e-4; 100], &[1e-4; 100]).unwrap();
    assert!(hat.iter().all(|a| (a - 0.01).abs() < 1e-15), "{:?}", &hat[..3]);
    // And unequal gains keep their proportions at that scale: α̂_i ∝ 1 / g_i.
    let mut threat = vec![2e-4; 100];
    threat[0] = 3e-4;
    let hat = alpha_hat(&threat, &[1e-4; 100]).unwrap();
    let want0 = 0.5 / (0.5 + 99.0);
    assert!((hat[0] - want0).abs() < 1e-12 && (hat[1] - 2.0 * want0).abs() < 1e-12, "{:?}", &hat[..2]);
}

/// Line 3 of Algorithm 3.1: a player who would lose by cooperating at the weights tried gets more weight
/// until it does not. Player 1's threat is set just below its cost at α = 1/N: the bargain must end
/// individually rational (every J_i ≤ J_i^d) with α_1 > 1/N, and count the Riccati iterations of every
/// pass. Two and three players (three tell the weight taken from each of the others, step/(N − 1)).
#[test]
fn algorithm_3_1_raises_the_weight_of_a_player_who_would_lose() {
    let opts = SolverOptions::default();
    for n in [2, 3] {
        let g = centralized_game(n, &vec![[1.0; 3]; n]);
        let nash: Vec<f64> = solve_nash(&g, &opts).unwrap().p.iter().map(expected_cost).collect();
        let equal = pareto(&g, &vec![1.0 / n as f64; n], &opts).unwrap();
        assert!(equal.costs[0] < nash[0], "cooperation pays at equal weights: {:?} vs {nash:?}", equal.costs);
        // The others' threats doubled leave a wide bargaining set. With their Nash threats (two players:
        // α_1 ∈ (0.51, 0.58)) α̂ turns so steeply that line 9's relaxation oscillates and the algorithm
        // does not terminate (measured: no end in 2000 passes).
        let mut threat: Vec<f64> = nash.iter().map(|c| 2.0 * c).collect();
        threat[0] = equal.costs[0] * 0.995;
        let b = nash_bargaining(&g, &threat, &opts, 500).unwrap_or_else(|e| panic!("{n} players: {e}"));
        assert!(b.costs_tested.iter().zip(&threat).all(|(j, d)| j <= d), "{:?} vs {threat:?}", b.costs_tested);
        assert!(b.alpha[0] > 1.0 / n as f64 && (b.alpha.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{:?}", b.alpha);
        assert!(b.iterations > 1, "line 3 must have run: {} passes", b.iterations);
        assert!(
            b.riccati_iterations >= b.solution.iterations + b.iterations,
            "{} Riccati iterations over {} passes and the final solve of {}",
            b.riccati_iterations,
            b.iterations,
            b.solution.iterations
        );
        println!("{n} players: α {:?} after {} passes", b.alpha, b.iterations);
    }
}

/// One player has no one to bargain with: the cooperative solution is its own optimum (α = 1) in one pass,
/// whatever its threat, even a threat below the optimal cost, which line 3 could never correct (a lone
/// player's weight cannot rise above 1).
#[test]
fn algorithm_3_1_with_one_player_is_its_optimum() {
    let opts = SolverOptions::default();
    let g = centralized_game(1, &[[1.0; 3]]);
    let own = pareto(&g, &[1.0], &opts).unwrap();
    for threat in [own.costs[0] * 2.0, own.costs[0] * 0.5] {
        let b = nash_bargaining(&g, &[threat], &opts, 20).unwrap();
        assert_eq!((b.alpha.as_slice(), b.iterations), ([1.0].as_slice(), 1), "threat {threat}");
        assert!(rel(&b.solution.k[0], &own.k[0]) < 1e-12);
    }
}

/// A redesign after a fault warm-started from the design in use reaches the cold start's equilibrium, in
/// fewer updates; a start of the wrong size is refused.
#[test]
fn a_warm_started_redesign_reaches_the_cold_equilibrium() {
    let opts = SolverOptions::default();
    let nominal = solve_nash(&centralized_game(5, &[[1.0; 3]; 5]), &opts).unwrap();
    let mut gamma = [[1.0; 3]; 5];
    gamma[3] = [0.5, 1.0, 1.0];
    let g = centralized_game(5, &gamma);
    let cold = solve_nash(&g, &opts).unwrap();
    let warm = solve_nash_from(&g, nominal.p.clone(), &opts).unwrap();
    for i in 0..5 {
        assert!(rel(&cold.k[i], &warm.k[i]) < 1e-8, "K_{i}: {:e}", rel(&cold.k[i], &warm.k[i]));
    }
    assert!(warm.iterations < cold.iterations, "warm {} vs cold {}", warm.iterations, cold.iterations);
    assert!(matches!(solve_nash_from(&g, nominal.p[..4].to_vec(), &opts), Err(GameError::Dimensions(_))));
    let wrong = vec![DMatrix::identity(3, 3); 5];
    assert!(matches!(solve_nash_from(&g, wrong, &opts), Err(GameError::Dimensions(_))));
}

/// The accelerated recursion ends at the plain recursion's own fixed point (the reference: `depth` 0), in
/// fewer than two thirds of its steps, on the nominal 5-player game, a faulty one and a 3-player ring; and
/// the fixed point is Theorem 2.2's ([2.48]–[2.49] residuals).
#[test]
fn the_accelerated_recursion_reaches_the_plain_recursions_fixed_point() {
    let opts = SolverOptions::default();
    let mut faulty = [[1.0; 3]; 5];
    faulty[1] = [0.6, 1.0, 0.8];
    let d3 = TestTeam::thesis(3).build();
    let blocks = VehicleBlocks::new(&d3.model, &d3.control.game);
    let ring = sub_game(&blocks, &d3.graph.w(), &[0, 1, 2], &[[1.0; 3], [0.7, 0.9, 1.0], [1.0; 3]]);
    for (name, g) in
        [("nominal", centralized_game(5, &[[1.0; 3]; 5])), ("faulty", centralized_game(5, &faulty)), ("ring", ring)]
    {
        let fast = solve_nash(&g, &opts).unwrap();
        let plain = super::coupled::recursion(&g, g.q.clone(), &opts, 0, false).unwrap();
        for i in 0..g.players() {
            assert!(rel(&plain.p[i], &fast.p[i]) < 1e-8, "{name} P_{i}: {:e}", rel(&plain.p[i], &fast.p[i]));
            assert!(rel(&plain.k[i], &fast.k[i]) < 1e-8, "{name} K_{i}: {:e}", rel(&plain.k[i], &fast.k[i]));
        }
        let (r48, r49) = g.residuals(&fast.k, &fast.p);
        assert!(r48 < 1e-9 && r49 < 1e-9, "{name}: residuals {r48:e} {r49:e}");
        assert!(
            3 * fast.iterations < 2 * plain.iterations,
            "{name}: {} vs {} steps",
            fast.iterations,
            plain.iterations
        );
        println!("{name}: {} steps accelerated, {} plain", fast.iterations, plain.iterations);
    }
}

/// The players' symmetry (one Riccati step a class, permuted) reaches the fixed point of the recursion that
/// computes every player's step, to 1e-9, on the nominal complete-graph game (one class), after a fault on
/// one vehicle (two classes), with one vehicle pinned, and from the pre-fault design as a warm start; and
/// the equilibrium passes Theorem 2.2's residuals and the unilateral-deviation check (no player gains by a
/// best response to the others).
#[test]
fn the_symmetric_recursion_reaches_the_full_recursions_fixed_point() {
    let opts = SolverOptions::default();
    let mut faulty = [[1.0; 3]; 6];
    faulty[4] = [0.6, 1.0, 1.0];
    let d = TestTeam::thesis(6).topology(crate::Topology::Complete).pinning(&[0.0, 1.0, 0.0, 0.0, 0.0, 0.0]).build();
    let blocks = VehicleBlocks::new(&d.model, &d.control.game);
    let one_pinned = sub_game(&blocks, &d.graph.w(), &[0, 1, 2, 3, 4, 5], &[[1.0; 3]; 6]);
    let nominal = centralized_game(6, &[[1.0; 3]; 6]);
    let warm_from = solve_nash(&nominal, &opts).unwrap().p;
    for (name, g, start) in [
        ("nominal", nominal.clone(), nominal.q.clone()),
        ("faulty", centralized_game(6, &faulty), centralized_game(6, &faulty).q),
        ("one pinned", one_pinned.clone(), one_pinned.q.clone()),
        ("faulty, warm", centralized_game(6, &faulty), warm_from.clone()),
    ] {
        assert!(super::symmetry::Classes::of(g.matrices()).is_some(), "{name}: the game has a symmetry to use");
        let fast = super::coupled::recursion(&g, start.clone(), &opts, super::coupled::ANDERSON_DEPTH, true).unwrap();
        let full = super::coupled::recursion(&g, start, &opts, super::coupled::ANDERSON_DEPTH, false).unwrap();
        for i in 0..g.players() {
            assert!(rel(&full.p[i], &fast.p[i]) < 1e-9, "{name} P_{i}: {:e}", rel(&full.p[i], &fast.p[i]));
            assert!(rel(&full.k[i], &fast.k[i]) < 1e-9, "{name} K_{i}: {:e}", rel(&full.k[i], &fast.k[i]));
        }
        let (r48, r49) = g.residuals(&fast.k, &fast.p);
        assert!(r48 < 1e-9 && r49 < 1e-9, "{name}: residuals {r48:e} {r49:e}");
        for i in 0..g.players() {
            let br = g.best_response(i, &fast.k, &opts).unwrap();
            assert!(rel(&br.k, &fast.k[i]) < 1e-7, "{name}: player {i} deviates: {:e}", rel(&br.k, &fast.k[i]));
        }
    }
}

/// One Lyapunov solve for the weighted sum of the players' cost matrices equals the sum of the N solves it
/// replaces (the equation is linear in S), on a faulty 4-player game with unequal weights and a zero weight.
#[test]
fn the_weighted_cost_matrix_is_the_weighted_sum_of_the_players_cost_matrices() {
    let mut gamma = [[1.0; 3]; 4];
    gamma[2] = [0.6, 1.0, 0.9];
    let g = centralized_game(4, &gamma);
    let k = solve_nash(&g, &SolverOptions::default()).unwrap().k;
    let weights = [0.4, 0.0, 0.35, 0.25];
    let mut want = DMatrix::zeros(24, 24);
    for (i, c) in weights.iter().enumerate() {
        want += g.cost_matrix(i, &k).unwrap() * *c;
    }
    let got = g.weighted_cost_matrix(&weights, &k).unwrap();
    assert!(rel(&got, &want) < 1e-10, "{:e}", rel(&got, &want));
}

/// The costs in one dual Lyapunov solve against the players' own: tr(S_i Y) = tr(P_i) for every player
/// of a 5-player team game, with a faulty player, at strategies that are not a Nash equilibrium.
#[test]
fn every_expected_cost_in_one_solve_is_each_players_own() {
    let game = centralized_game(5, &[[1.0; 3], [0.6, 1.0, 1.0], [1.0; 3], [1.0; 3], [1.0; 3]]);
    let nash = solve_nash(&game, &SolverOptions::default()).unwrap();
    let k: Vec<DMatrix<f64>> = nash.k.iter().map(|k| k * 0.9).collect();
    let one = game.expected_costs(&k).unwrap();
    for (i, c) in one.iter().enumerate() {
        let own = cost(&game, i, &k);
        assert!((c - own).abs() <= 1e-10 * own, "player {i}: {c} against {own}");
    }
}
