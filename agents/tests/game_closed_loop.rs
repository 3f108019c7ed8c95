//! Closed-loop tests of the dynamic-game schemes on the team simulation, fed as the in-process runner
//! feeds them (src/runner.rs): own measurement of age 0, the central unit every measurement, the agents
//! their neighbours' shares of the previous step (age 1), FDI estimates at t_f + t_d to the units whose
//! information rules allow them.

use auv_agents::controller::{ControlUnit, Controller, MeasuredState, Observation, Received, Share};
use auv_agents::fdi::FaultEstimate;
use auv_agents::game::LqGame;
use auv_agents::game::centralized::{self, Mode};
use auv_agents::game::decentralized::local_game;
use auv_agents::game::exchange::LINGER_ROUNDS;
use auv_agents::game::model::{VehicleBlocks, sub_game};
use auv_agents::riccati::dare_residual;
use auv_agents::scheme::ControlConfig;
use auv_agents::{Formation, FormationGraph, SchemeKind, TeamDesign, Topology, VirtualLeader};
use auv_plant::{
    ActuatorFault, Axis, FaultKind, Input, OperatingPoint, PlantConfig, PlantModel, State, TeamSim, VehicleId,
    VehicleParams, zoh,
};
use nalgebra::DMatrix;
use nalgebra::Vector3;
use std::collections::BTreeMap;
use std::f64::consts::PI;

const GAMES: [SchemeKind; 4] =
    [SchemeKind::GameCentralized, SchemeKind::GameCooperative, SchemeKind::GameSemi, SchemeKind::GameDecentralized];

fn design(scheme: SchemeKind, n: usize, topology: &Topology) -> TeamDesign {
    let ids: Vec<VehicleId> = (1..=n as i64).map(|i| VehicleId::new(i).unwrap()).collect();
    let base = FormationGraph::new(&ids, topology, &vec![1.0; n]).unwrap();
    // The config layer runs the centralized schemes over the complete graph.
    let graph = if scheme.is_centralized() { base.with_topology(&Topology::Complete).unwrap() } else { base };
    let ys = [0.0, -2.0, -4.0, 2.0, 4.0, 6.0, -6.0];
    TeamDesign {
        graph,
        formation: Formation::from_offsets((0..n).map(|i| Vector3::new(0.0, ys[i], 0.0)).collect()),
        model: zoh(&VehicleParams::default(), &OperatingPoint::default(), 0.2),
        leader_initial: State::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0),
        u_star: Input::new(170.0, 0.0, 0.0),
        vehicle: VehicleParams::default(),
        control: ControlConfig::default(),
    }
}

/// Table 3.2's initial poses (zero velocities), cycled for other team sizes.
fn initial(n: usize) -> Vec<State> {
    let t = [
        [0.2, 0.3, PI / 15.0],
        [0.3, 0.3, PI / 20.0],
        [0.25, 0.3, PI / 15.0],
        [0.25, 0.25, PI / 20.0],
        [0.25, 0.3, PI / 20.0],
    ];
    (0..n).map(|i| State::new(t[i % 5][0], t[i % 5][1], t[i % 5][2], 0.0, 0.0, 0.0)).collect()
}

struct Outcome {
    /// Σ_i ‖pose error‖ at the end.
    final_pose_error: f64,
    /// Steps on which some agent broadcast a gain message.
    gain_steps: Vec<u64>,
    units: Vec<Box<dyn Controller>>,
}

fn run(
    scheme: SchemeKind,
    d: &TeamDesign,
    model: PlantModel,
    steps: u64,
    faults: Vec<ActuatorFault>,
    fdi: Option<(u64, Vec<FaultEstimate>)>,
) -> Outcome {
    let n = d.graph.len();
    let mut cfg = PlantConfig::thesis(7);
    cfg.model = model;
    cfg.faults = faults;
    let mut sim = TeamSim::new(cfg, initial(n)).unwrap();
    let mut units = scheme.build(d).unwrap();
    let ids = d.graph.ids().to_vec();
    let mut leader = VirtualLeader::new(d.model.clone(), d.leader_initial, d.u_star);
    let mut last_share: BTreeMap<VehicleId, (u64, Share)> = BTreeMap::new();
    let mut held = vec![d.u_star; n];
    let mut gain_steps = Vec::new();
    for k in 0..steps {
        if let Some((at, est)) = &fdi {
            if *at == k {
                for e in est {
                    for u in units.iter_mut() {
                        let relevant = match u.unit() {
                            ControlUnit::Central => true,
                            ControlUnit::Agent(id) => id == e.vehicle,
                        };
                        if relevant {
                            u.on_fault_estimate(e).unwrap();
                        }
                    }
                }
            }
        }
        let measured: Vec<MeasuredState> = sim
            .measurements()
            .iter()
            .zip(&ids)
            .map(|(m, id)| MeasuredState { vehicle: *id, age: 0, state: m.state })
            .collect();
        let mut new_shares = Vec::new();
        for unit in units.iter_mut() {
            let (own, received): (Vec<MeasuredState>, Vec<Received>) = match unit.unit() {
                ControlUnit::Central => (measured.clone(), Vec::new()),
                ControlUnit::Agent(id) => {
                    let i = d.graph.index_of(id).unwrap();
                    let rec = d
                        .graph
                        .neighbours(i)
                        .into_iter()
                        .filter_map(|j| {
                            last_share.get(&ids[j]).map(|(sent, s)| Received {
                                from: ids[j],
                                age: k - sent,
                                share: s.clone(),
                            })
                        })
                        .collect();
                    (vec![measured[i]], rec)
                }
            };
            let dec = unit.step(&Observation { step: k, measurements: &own, received: &received }).unwrap();
            for (id, u) in dec.commands {
                held[d.graph.index_of(id).unwrap()] = u;
            }
            if let (Some(s), ControlUnit::Agent(id)) = (dec.share, unit.unit()) {
                new_shares.push((id, s));
            }
        }
        if new_shares.iter().any(|(_, s)| s.gains.is_some()) {
            gain_steps.push(k);
        }
        for (id, s) in new_shares {
            last_share.insert(id, (k, s));
        }
        sim.step(&held).unwrap();
    }
    let xstar = leader.at(steps);
    let final_pose_error = sim
        .truth()
        .iter()
        .enumerate()
        .map(|(i, x)| {
            let r = d.formation.desired(i, &xstar);
            let mut e = (x - r).fixed_rows::<3>(0).into_owned();
            e[2] = (e[2] + PI).rem_euclid(2.0 * PI) - PI;
            e.norm()
        })
        .sum();
    Outcome { final_pose_error, gain_steps, units }
}

#[test]
fn every_game_scheme_tracks_on_both_plants() {
    for scheme in GAMES {
        let d = design(scheme, 5, &Topology::Ring);
        for model in [PlantModel::Nonlinear, PlantModel::Linear] {
            let out = run(scheme, &d, model, 200, Vec::new(), None);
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
    for (n, topo) in [(4, Topology::Complete), (6, Topology::Ring)] {
        for scheme in GAMES {
            let d = design(scheme, n, &topo);
            let out = run(scheme, &d, PlantModel::Nonlinear, 200, Vec::new(), None);
            eprintln!("{scheme} n = {n} {topo:?}: Σ pose error {:.4}", out.final_pose_error);
            assert!(out.final_pose_error < 0.5, "{scheme} n = {n}: {}", out.final_pose_error);
        }
    }
}

#[test]
fn accommodation_after_a_loss_of_effectiveness() {
    // 40 % LOE on AUV 2's X axis at t_f = 10 s, Γ̂ reported at t_f + t_d = 14 s with a 7 % error.
    let fault = ActuatorFault { vehicle: 1, axis: Axis::X, t_f: 10.0, kind: FaultKind::Loe { loss: 0.4 } };
    let est =
        FaultEstimate { vehicle: VehicleId::new(2).unwrap(), gamma_hat: [0.6 * 1.07, 1.0, 1.0], delay: Some(4.0) };
    for scheme in GAMES {
        let d = design(scheme, 5, &Topology::Ring);
        let out = run(scheme, &d, PlantModel::Nonlinear, 250, vec![fault], Some((70, vec![est])));
        eprintln!("{scheme} after LOE: Σ pose error {:.4}, gain steps {:?}", out.final_pose_error, out.gain_steps);
        assert!(out.final_pose_error < 0.5, "{scheme}: {}", out.final_pose_error);
        check_redesign(scheme, &d, &est, &out.units);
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
/// afresh, and that solve is a fixed point of the coupled Riccati equations [2.48]–[2.49] (centralized:
/// [3.13]–[3.14] / [3.18]–[3.19] with B̄_j Γ̂_j, Problems 4.2–4.3; decentralized: [3.37]–[3.38] with B Γ̂_i,
/// Problem 4.7) to the solver's tolerance; and every count stays below the iteration budget.
fn check_redesign(scheme: SchemeKind, d: &TeamDesign, est: &FaultEstimate, units: &[Box<dyn Controller>]) {
    let nominal = scheme.build(d).unwrap();
    let opts = d.control.game.solver();
    let i = d.graph.index_of(est.vehicle).unwrap();
    let mut gamma = vec![[1.0; 3]; d.graph.len()];
    gamma[i] = est.gamma_hat;
    let blocks = VehicleBlocks::new(&d.model, &d.control.game);
    for (u, u0) in units.iter().zip(&nominal) {
        let (r, r0) = (u.design_report(), u0.design_report());
        let told = match u.unit() {
            ControlUnit::Central => true,
            ControlUnit::Agent(id) => id == est.vehicle,
        };
        assert_eq!(r.redesigns, usize::from(told), "{scheme} {:?}: redesigns", u.unit());
        assert_eq!(r.riccati_iterations, r0.riccati_iterations + r.redesign_iterations, "{scheme} {:?}", u.unit());
        if let Some(rho) = r.predicted_spectral_radius {
            assert!(rho < 1.0, "{scheme} {:?}: predicted ρ {rho}", u.unit());
        }
        if !told {
            if scheme == SchemeKind::GameSemi {
                // The faulty vehicle's neighbours re-run their best responses on its gain messages.
                let ControlUnit::Agent(id) = u.unit() else { unreachable!("semi has agents only") };
                let j = d.graph.index_of(id).unwrap();
                if d.graph.neighbours(i).contains(&j) {
                    assert!(r.redesign_iterations > 0, "{scheme}: neighbour {id} did not follow");
                }
            } else {
                assert_eq!(r.redesign_iterations, 0, "{scheme} {:?}", u.unit());
            }
            continue;
        }
        assert!(r.redesign_iterations > 0, "{scheme} {:?}", u.unit());
        let sol_iters = match scheme {
            SchemeKind::GameCentralized | SchemeKind::GameCooperative => {
                let mode = if scheme == SchemeKind::GameCentralized { Mode::NonCooperative } else { Mode::Cooperative };
                let c = centralized::design(d, mode, &gamma).unwrap();
                let all: Vec<usize> = (0..d.graph.len()).collect();
                let game = sub_game(&blocks, &d.graph.w(), &all, &gamma);
                let (r48, r49) = game.residuals(&c.nash.k, &c.nash.p);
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
                    let got = r.alpha.as_ref().expect("cooperative unit reports α");
                    assert!(got.iter().zip(&b.alpha).all(|(x, y)| (x - y).abs() < 1e-12), "{got:?} vs {:?}", b.alpha);
                    assert!(b.alpha[i] < 0.2, "the faulty vehicle's weight drops: {:?}", b.alpha);
                }
                c.iterations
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
                s.iterations
            }
            _ => r.redesign_iterations,
        };
        eprintln!(
            "{scheme} {:?}: redesign iterations {} (nominal design {})",
            u.unit(),
            sol_iters,
            r0.riccati_iterations
        );
        assert_eq!(r.redesign_iterations, sol_iters, "{scheme}: redesign iterations vs a fresh solve");
        assert!(sol_iters < opts.max_iter, "{scheme}: {sol_iters} iterations (budget {})", opts.max_iter);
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
