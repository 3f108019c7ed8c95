//! Closed-loop tests of the dynamic-game schemes on the team simulation, fed as the in-process runner
//! feeds them (src/runner.rs): own measurement of age 0, the central unit every measurement, the agents
//! their neighbours' shares of the previous step (age 1), FDI estimates at t_f + t_d to the units whose
//! information rules allow them.

use auv_agents::controller::{ControlUnit, Controller, MeasuredState, Observation, Received, Share};
use auv_agents::fdi::FaultEstimate;
use auv_agents::game::exchange::LINGER_ROUNDS;
use auv_agents::scheme::ControlConfig;
use auv_agents::{Formation, FormationGraph, SchemeKind, TeamDesign, Topology, VirtualLeader};
use auv_plant::{
    ActuatorFault, Axis, FaultKind, Input, OperatingPoint, PlantConfig, PlantModel, State, TeamSim, VehicleId,
    VehicleParams, zoh,
};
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
        let iters: usize = out.units.iter().map(|u| u.design_report().riccati_iterations).sum();
        assert!(iters > 0);
        if scheme == SchemeKind::GameSemi {
            // The protocol re-activated at the estimate, spread over the links and fell quiet again.
            let (first, last) = (out.gain_steps[0], *out.gain_steps.last().unwrap());
            assert_eq!(first, 70);
            assert!(last < 200, "still exchanging at step {last}");
            assert!(out.gain_steps.len() > LINGER_ROUNDS);
        }
    }
}
