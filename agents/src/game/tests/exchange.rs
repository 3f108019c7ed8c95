//! Tests of the distributed gain exchange (the semi-decentralized protocol): its fixed point, lossy links,
//! re-convergence after a fault, the agents' reported index, and the delayed team loop.

use super::*;

#[test]
fn gain_exchange_reaches_a_local_nash_fixed_point() {
    let d = TestTeam::thesis(5).build();
    let ex = design_exchange(&d).unwrap();
    assert!(ex.stats.rounds > 3 && ex.stats.rounds < 30, "{:?}", ex.stats);
    assert!(ex.spectral_radius < 1.0, "{}", ex.spectral_radius);
    assert_eq!(ex.stats.messages, 2 * 5 * ex.stats.rounds);
    assert_eq!(ex.stats.bytes, ex.stats.messages * ex.agents[0].outgoing().encoded_size());
    // Each agent's gain is its best response [3.29]–[3.30] to its neighbours' re-arranged gains.
    let msgs: Vec<_> = ex.agents.iter().map(|a| a.outgoing()).collect();
    let mut deliver = neighbour_delivery(&d.graph);
    let inboxes = deliver(&msgs);
    for (mut a, inbox) in ex.agents.clone().into_iter().zip(inboxes) {
        let k0 = a.gain().clone();
        a.receive(&inbox).unwrap();
        assert!(rel(a.gain(), &k0) < 1e-5, "not a fixed point: {:e}", rel(a.gain(), &k0));
    }
}

#[test]
fn gain_exchange_survives_a_lossy_link() {
    // Drop every message from vehicle 3 on odd rounds: the protocol still converges, just later.
    let d = TestTeam::thesis(5).build();
    let blocks = VehicleBlocks::new(&d.model, &d.control.game);
    let p = d.control.game;
    let mut agents: Vec<GainExchange> = (0..5)
        .map(|i| GainExchange::new(&d.graph, i, blocks.clone(), [1.0; 3], p.solver(), p.exchange_tolerance).unwrap())
        .collect();
    let mut ideal = neighbour_delivery(&d.graph);
    let mut round = 0;
    let three = VehicleId::new(3).unwrap();
    let stats = run_exchange(
        &mut agents,
        |out| {
            round += 1;
            ideal(out)
                .into_iter()
                .map(|inbox| inbox.into_iter().filter(|m| round % 2 == 0 || m.from != three).collect())
                .collect()
        },
        200,
    )
    .unwrap();
    let ideal_rounds = design_exchange(&d).unwrap().stats.rounds;
    assert!(stats.rounds >= ideal_rounds, "{} vs {ideal_rounds}", stats.rounds);
}

#[test]
fn exchange_reconverges_after_a_fault_to_the_accommodated_equilibrium() {
    // Warm: the nominal fixed point, then AUV 2's FDI reports Γ̂; only agent 2 is told, its neighbours learn
    // Γ̂_2 from its messages. Cold: the protocol from the own-error LQR gains with Γ̂_2 from the start.
    let d = TestTeam::thesis(5).build();
    let blocks = VehicleBlocks::new(&d.model, &d.control.game);
    let p = d.control.game;
    let (v2, g2) = (VehicleId::new(2).unwrap(), [0.642, 1.0, 1.0]);
    let mut warm = design_exchange(&d).unwrap().agents;
    assert!(warm[1].set_gamma(v2, g2));
    let stats = run_exchange(&mut warm, neighbour_delivery(&d.graph), 200).unwrap();
    let mut cold: Vec<GainExchange> = (0..5)
        .map(|i| {
            let g = if i == 1 { g2 } else { [1.0; 3] };
            GainExchange::new(&d.graph, i, blocks.clone(), g, p.solver(), p.exchange_tolerance).unwrap()
        })
        .collect();
    run_exchange(&mut cold, neighbour_delivery(&d.graph), 200).unwrap();
    for (w, c) in warm.iter().zip(&cold) {
        assert!(rel(w.gain(), c.gain()) < 1e-4, "{}: {:e}", w.members()[0], rel(w.gain(), c.gain()));
        if let Some(pos) = w.members().iter().position(|m| *m == v2) {
            assert_eq!(w.gamma()[pos], g2, "{} does not know Γ̂_2", w.members()[0]);
        }
    }
    assert!(stats.rounds > 1 && stats.rounds < 50, "{stats:?}");
}

/// [4.37]: a semi-decentralized agent reports its predicted post-fault cost when its own estimate arrives,
/// and the prediction grows with the detection delay (same error history, t_d = 2/4/6 s).
#[test]
fn semi_agent_reports_its_index_and_it_grows_with_the_delay() {
    use crate::controller::{MeasuredState, Observation, Received};
    let d = TestTeam::thesis(5).build();
    let ids = d.graph.ids().to_vec();
    let mut by_delay = Vec::new();
    for t_d in [2.0, 4.0, 6.0] {
        let mut agents = semi::build(&d).unwrap();
        assert_eq!(agents.len(), 5);
        let mut leader = crate::formation::VirtualLeader::new(d.model.clone(), d.leader_initial, d.u_star);
        let mut shares: Vec<Option<crate::controller::Share>> = vec![None; 5];
        // 40 steps with a growing surge offset on every vehicle so the error history is not zero.
        for k in 0..40u64 {
            let xs = leader.at(k);
            let mut next = vec![None; 5];
            for (i, a) in agents.iter_mut().enumerate() {
                let mut x = d.formation.desired(i, &xs);
                x[0] += 0.05 * (k as f64) * (i as f64 + 1.0) / 5.0;
                let meas = [MeasuredState { vehicle: ids[i], age: 0, state: x }];
                let received: Vec<Received> = d
                    .graph
                    .neighbours(i)
                    .iter()
                    .filter_map(|&j| shares[j].clone().map(|share| Received { from: ids[j], age: 1, share }))
                    .collect();
                next[i] = a.step(&Observation { step: k, measurements: &meas, received: &received }).unwrap().share;
            }
            shares = next;
        }
        let est = crate::fdi::FaultEstimate { vehicle: ids[1], gamma_hat: [0.642, 1.0, 1.0], delay: Some(t_d) };
        agents[1].on_fault_estimate(&est).unwrap();
        let r = agents[1].design_report();
        assert_eq!(r.redesigns, 1);
        let pc = agents[1].predicted_cost().expect("agent 2 predicts its post-fault cost");
        assert_eq!(r.predicted_cost, Some(pc.total), "the statistics carry the index's total");
        assert_eq!(pc.delay_steps, (t_d / 0.2_f64).round() as u64);
        assert!(pc.gamma_assumed && pc.total.is_finite() && pc.delay > 0.0 && pc.nominal > 0.0, "{pc:?}");
        // Agents without a fault of their own predict nothing.
        assert!(agents[0].design_report().predicted_cost.is_none());
        by_delay.push(pc.total);
    }
    eprintln!("semi agent 2, 40 % LOE surge: [4.37] by t_d = 2/4/6 s: {by_delay:?}");
    assert!(by_delay.windows(2).all(|w| w[1] > w[0]), "{by_delay:?}");
}

/// The delayed team loop of game-semi ([`super::semi::delayed_team_closed_loop`]): taken fresh it has the
/// spectral radius of the fresh-error prediction (the same loop in δX instead of E coordinates); with the
/// protocol's one-step delays it is what a linear run does. On the thesis ring every vehicle pinned it is
/// stable with the full gains (c = 1, the thesis's design unchanged); on a 5-vehicle complete graph with 2
/// pins the full gains are unstable once delayed (1.39) although the fresh prediction says 0.905 — a linear
/// run saturates yaw in a limit cycle — and the chosen scale (0.45) makes the delayed loop stable (0.96).
#[test]
fn game_semi_delayed_loop_agrees_fresh_and_finds_the_complete_graph_instability() {
    use super::semi::{choose_gain_scale, delayed_team_closed_loop};
    let gains_of = |d: &TeamDesign| {
        let ex = design_exchange(d).unwrap();
        let g: Vec<_> = ex
            .agents
            .iter()
            .map(|a| (a.members().iter().filter_map(|m| d.graph.index_of(*m)).collect::<Vec<_>>(), a.gain().clone()))
            .collect();
        (ex, g)
    };
    let ring = TestTeam::thesis(5).build();
    let blocks = VehicleBlocks::new(&ring.model, &ring.control.game);
    let (ex, g) = gains_of(&ring);
    let gamma = vec![[1.0; 3]; 5];
    let fresh = riccati::spectral_radius(&delayed_team_closed_loop(&blocks, &ring.graph.w(), &g, &gamma, 1.0, false));
    assert!((fresh - ex.spectral_radius).abs() < 1e-9, "{fresh} vs {}", ex.spectral_radius);
    let (c, rho) = choose_gain_scale(&blocks, &ring.graph.w(), &g, &gamma);
    assert_eq!(c, 1.0);
    assert!(rho < 1.0 && rho > fresh, "delayed {rho}, fresh {fresh}");
    assert_eq!(ex.gain_scale, (c, rho));

    // 5 vehicles, complete graph, vehicles 1 and 2 pinned.
    let n = 5;
    let pins: Vec<f64> = (0..n).map(|i| if i < 2 { 1.0 } else { 0.0 }).collect();
    let d = TestTeam::thesis(n).topology(Topology::Complete).pinning(&pins).build();
    let (ex, g) = gains_of(&d);
    let gamma = vec![[1.0; 3]; n];
    let w = d.graph.w();
    let fresh = riccati::spectral_radius(&delayed_team_closed_loop(&blocks, &w, &g, &gamma, 1.0, false));
    assert!((fresh - ex.spectral_radius).abs() < 1e-9 && fresh < 1.0, "{fresh}");
    let full = riccati::spectral_radius(&delayed_team_closed_loop(&blocks, &w, &g, &gamma, 1.0, true));
    assert!(full >= 1.0, "delayed loop with the full gains: {full}");
    let (c, rho) = ex.gain_scale;
    assert!(c < 1.0 && rho < 1.0, "c = {c}, ρ = {rho}");
}
