//! Closed-loop tests of the dynamic-game schemes on the team simulation, run through the lockstep runner:
//! own measurement of age 0, the central unit every measurement, the agents their neighbours' shares of
//! the previous step (age 1), FDI estimates at t_f + t_d to the units whose information rules allow them.

mod common;

use auv_agents::controller::ControlUnit;
use auv_agents::fdi::FaultEstimate;
use auv_agents::game::LqGame;
use auv_agents::game::centralized::{self, Mode};
use auv_agents::game::decentralized::local_game;
use auv_agents::game::exchange::LINGER_ROUNDS;
use auv_agents::game::model::{VehicleBlocks, sub_game};
use auv_agents::riccati::dare_residual;
use auv_agents::stats::UnitStats;
use auv_agents::{SchemeKind, TeamDesign};
use auv_plant::{PlantModel, VehicleId};
use nalgebra::DMatrix;

const GAMES: [SchemeKind; 4] =
    [SchemeKind::GameCentralized, SchemeKind::GameCooperative, SchemeKind::GameSemi, SchemeKind::GameDecentralized];

#[test]
fn every_game_scheme_tracks_on_both_plants() {
    for scheme in GAMES {
        for model in [PlantModel::Nonlinear, PlantModel::Linear] {
            let out = common::run(common::team(scheme, model, 200, 5, "ring"));
            eprintln!("{scheme} {model:?}: Σ pose error at 40 s = {:.4}", out.final_pose_error);
            assert!(out.final_pose_error < 0.5, "{scheme} on {model:?}: {}", out.final_pose_error);
            if scheme == SchemeKind::GameSemi {
                // The design-time protocol had converged: nothing to exchange online without a fault.
                assert!(out.gain_steps.is_empty(), "{:?}", out.gain_steps);
            }
        }
    }
}

#[test]
fn other_team_sizes_and_topologies() {
    for (n, topo) in [(4, "complete"), (6, "ring")] {
        for scheme in GAMES {
            let out = common::run(common::team(scheme, PlantModel::Nonlinear, 200, n, topo));
            eprintln!("{scheme} n = {n} {topo:?}: Σ pose error {:.4}", out.final_pose_error);
            assert!(out.final_pose_error < 0.5, "{scheme} n = {n}: {}", out.final_pose_error);
        }
    }
}

#[test]
fn accommodation_after_a_loss_of_effectiveness() {
    // 40 % LOE on AUV 2's X axis at t_f = 10 s, Γ̂ reported at t_f + t_d = 14 s with a 7 % error.
    let est =
        FaultEstimate { vehicle: VehicleId::new(2).unwrap(), gamma_hat: [0.6 * 1.07, 1.0, 1.0], delay: Some(4.0) };
    for scheme in GAMES {
        let mut sc = common::team(scheme, PlantModel::Nonlinear, 250, 5, "ring");
        common::loe40(&mut sc, 10.0, true, [0.0, 50.0]);
        let out = common::run(sc);
        let d = &out.design;
        eprintln!("{scheme} after LOE: Σ pose error {:.4}, gain steps {:?}", out.final_pose_error, out.gain_steps);
        assert!(out.final_pose_error < 0.5, "{scheme}: {}", out.final_pose_error);
        check_redesign(scheme, d, &est, &out.reports);
        if scheme == SchemeKind::GameSemi {
            // The protocol re-activated at the estimate, spread over the links and fell quiet again.
            let (first, last) = (out.gain_steps[0], *out.gain_steps.last().unwrap());
            assert_eq!(first, 70);
            assert!(last < 200, "still exchanging at step {last}");
            assert!(out.gain_steps.len() > LINGER_ROUNDS);
        }
    }
}

/// What the units report after the estimate `est` reached them, against an independent re-solve of the
/// accommodated game: the units the information rules let see the estimate redesigned exactly once, the
/// others not at all; the redesign's Riccati iterations are the ones the accommodated game takes when solved
/// from the nominal design (centralized: the warm start, whose gains equal a fresh solve's), and the fresh
/// solve is a fixed point of the coupled Riccati equations [2.48]–[2.49] (centralized:
/// [3.13]–[3.14] / [3.18]–[3.19] with B̄_j Γ̂_j, Problems 4.2–4.3; decentralized: [3.37]–[3.38] with B Γ̂_i,
/// Problem 4.7) to the solver's tolerance; and every count stays below the iteration budget.
fn check_redesign(scheme: SchemeKind, d: &TeamDesign, est: &FaultEstimate, reports: &[(ControlUnit, UnitStats)]) {
    let nominal = scheme.build(d).unwrap();
    let opts = d.control.game.solver();
    let i = d.graph.index_of(est.vehicle).unwrap();
    let mut gamma = vec![[1.0; 3]; d.graph.len()];
    gamma[i] = est.gamma_hat;
    let blocks = VehicleBlocks::new(&d.model, &d.control.game);
    for ((unit, r), u0) in reports.iter().zip(&nominal) {
        let r0 = u0.design_report();
        let told = match unit {
            ControlUnit::Central => true,
            ControlUnit::Agent(id) => *id == est.vehicle,
        };
        assert_eq!(r.redesigns, u64::from(told), "{scheme} {:?}: redesigns", unit);
        assert_eq!(r.riccati_iterations, r0.riccati_iterations + r.redesign_iterations, "{scheme} {:?}", unit);
        if let Some(rho) = r.predicted_spectral_radius {
            assert!(rho < 1.0, "{scheme} {:?}: predicted ρ {rho}", unit);
        }
        if !told {
            if scheme == SchemeKind::GameSemi {
                // The faulty vehicle's neighbours re-run their best responses on its gain messages.
                let ControlUnit::Agent(id) = *unit else { unreachable!("semi has agents only") };
                let j = d.graph.index_of(id).unwrap();
                if d.graph.neighbours(i).contains(&j) {
                    assert!(r.redesign_iterations > 0, "{scheme}: neighbour {id} did not follow");
                }
            } else {
                assert_eq!(r.redesign_iterations, 0, "{scheme} {:?}", unit);
            }
            continue;
        }
        assert!(r.redesign_iterations > 0, "{scheme} {:?}", unit);
        let sol_iters = match scheme {
            SchemeKind::GameCentralized | SchemeKind::GameCooperative => {
                let mode = if scheme == SchemeKind::GameCentralized { Mode::NonCooperative } else { Mode::Cooperative };
                let c = centralized::design(d, mode, &gamma).unwrap();
                // The unit redesigns warm-started from its nominal design: the same equilibrium as the fresh
                // solve, in fewer iterations.
                let before = centralized::design(d, mode, &vec![[1.0; 3]; d.graph.len()]).unwrap();
                let warm = centralized::design_from(d, mode, &gamma, Some(&before.nash)).unwrap();
                let gap = (&warm.k - &c.k).amax() / c.k.amax();
                assert!(gap < 1e-8, "{scheme}: warm-started redesign differs from the fresh solve by {gap:e}");
                assert!(
                    warm.nash.iterations() < c.nash.iterations(),
                    "{scheme}: warm start {} vs fresh {} iterations",
                    warm.nash.iterations(),
                    c.nash.iterations()
                );
                let all: Vec<usize> = (0..d.graph.len()).collect();
                let game = sub_game(&blocks, &d.graph.w(), &all, &gamma);
                let nash = c.nash.to_dense();
                let (r48, r49) = game.residuals(&nash.k, &nash.p);
                assert!(
                    r48 < opts.tolerance && r49 < opts.tolerance,
                    "{scheme}: [3.13]–[3.14] residuals {r48:e} {r49:e}"
                );
                if let Some(b) = &c.bargain {
                    // The applied Pareto gains solve the single DARE [3.18]–[3.19] at the re-bargained α,
                    // and the unit reports that α.
                    let (bb, q, rr) = pareto_dare(&game, &b.alpha);
                    let res = dare_residual(&game.a, &bb, &q, &rr, &b.solution.p);
                    assert!(res < 1e-9, "{scheme}: Pareto DARE [3.19] residual {res:e}");
                    // The unit bargained on its warm-started threat point: its α is the warm design's to the
                    // last bits, and the fresh design's to the Nash solve's tolerance.
                    let got = r.alpha.as_ref().expect("cooperative unit reports α");
                    let warm_alpha = &warm.bargain.as_ref().expect("cooperative warm design bargains").alpha;
                    assert!(
                        got.iter().zip(warm_alpha).all(|(x, y)| (x - y).abs() < 1e-12),
                        "{got:?} vs {warm_alpha:?}"
                    );
                    assert!(got.iter().zip(&b.alpha).all(|(x, y)| (x - y).abs() < 1e-9), "{got:?} vs {:?}", b.alpha);
                    assert!(b.alpha[i] < 0.2, "the faulty vehicle's weight drops: {:?}", b.alpha);
                }
                warm.iterations as u64
            }
            SchemeKind::GameDecentralized => {
                let members = d.graph.closed_neighbourhood(i);
                let mut g = vec![[1.0; 3]; members.len()];
                g[0] = est.gamma_hat;
                let game = sub_game(&blocks, &d.graph.w(), &members, &g);
                let s = local_game(d, i, est.gamma_hat).unwrap();
                let (r48, r49) = game.residuals(&s.k, &s.p);
                assert!(
                    r48 < opts.tolerance && r49 < opts.tolerance,
                    "{scheme}: [3.37]–[3.38] residuals {r48:e} {r49:e}"
                );
                assert!(s.iterations > 10, "{scheme}: {} iterations", s.iterations);
                s.iterations as u64
            }
            _ => r.redesign_iterations,
        };
        eprintln!("{scheme} {:?}: redesign iterations {} (nominal design {})", unit, sol_iters, r0.riccati_iterations);
        assert_eq!(r.redesign_iterations, sol_iters, "{scheme}: redesign iterations vs an independent re-solve");
        assert!(sol_iters < opts.max_iter as u64, "{scheme}: {sol_iters} iterations (budget {})", opts.max_iter);
    }
}

/// The stacked (B̄, Σ α_i Q_i, blkdiag(α_i R_i)) of the Pareto DARE [3.18]–[3.19] (Remark 3.3).
fn pareto_dare(game: &LqGame, alpha: &[f64]) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let n = game.a.nrows();
    let mt: usize = game.b.iter().map(|b| b.ncols()).sum();
    let (mut b, mut r, mut q) = (DMatrix::zeros(n, mt), DMatrix::zeros(mt, mt), DMatrix::zeros(n, n));
    let mut off = 0;
    for (j, bj) in game.b.iter().enumerate() {
        let m = bj.ncols();
        b.columns_mut(off, m).copy_from(bj);
        r.view_mut((off, off), (m, m)).copy_from(&(&game.r[j] * alpha[j]));
        q += &game.q[j] * alpha[j];
        off += m;
    }
    (b, q, r)
}
