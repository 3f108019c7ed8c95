//! Solve times of the dynamic-game designs and the per-step cost of applying their gains.
//!
//! `cargo bench -p auv-agents --bench game -- --warm-up-time 1 --measurement-time 3`
//! The iteration counts (t_Iter), the redesign after a single-vehicle fault at 5, 10 and 20 players with its
//! growth exponent, and the full design at 50 players are printed once before the timings.

use auv_agents::controller::{Controller, MeasuredState, Observation, Received, Share};
use auv_agents::game::bargaining::nash_bargaining;
use auv_agents::game::centralized::{self, Mode};
use auv_agents::game::lyapunov::expected_cost;
use auv_agents::game::model::{VehicleBlocks, sub_game};
use auv_agents::game::semi::design_exchange;
use auv_agents::game::{decentralized, solve_nash, solve_nash_from};
use auv_agents::scheme::ControlConfig;
use auv_agents::{SchemeKind, Topology};
use auv_plant::State;
use common::design;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

mod common;

fn central_game(n: usize) -> auv_agents::game::LqGame {
    let d = design(n, &Topology::Complete);
    let blocks = VehicleBlocks::new(&d.model, &d.control.game);
    sub_game(&blocks, &d.graph.w(), &(0..n).collect::<Vec<_>>(), &vec![[1.0; 3]; n])
}

fn report_iterations() {
    let opts = ControlConfig::default().game.solver();
    for n in [2, 5, 10, 20] {
        let s = solve_nash(&central_game(n), &opts).expect("Nash");
        eprintln!("t_Iter centralized Nash, {n} players: {} iterations, ρ = {:.4}", s.iterations, s.spectral_radius);
    }
    let g = central_game(5);
    let threat: Vec<f64> = solve_nash(&g, &opts).expect("Nash").p.iter().map(expected_cost).collect();
    let b = nash_bargaining(&g, &threat, &opts, 2000).expect("bargaining");
    eprintln!(
        "Algorithm 3.1, 5 players nominal: {} passes, {} DARE iterations, α = {:?}",
        b.iterations, b.riccati_iterations, b.alpha
    );
    let d = design(5, &Topology::Ring);
    let l = decentralized::local_game(&d, 0, [1.0; 3]).expect("local game");
    eprintln!(
        "t_Iter decentralized local game (3 players, 18 states): {} iterations, ρ = {:.4}",
        l.iterations, l.spectral_radius
    );
    let ex = design_exchange(&d).expect("exchange");
    let dare: usize = ex.agents.iter().map(|a| a.dare_iterations()).sum();
    eprintln!(
        "semi gain exchange, 5-ring: {} rounds, {} messages, {} bytes, {} DARE doublings in all, team ρ = {:.4}",
        ex.stats.rounds, ex.stats.messages, ex.stats.bytes, dare, ex.spectral_radius
    );
}

/// The game of `n` players after a loss of effectiveness on vehicle 2 (Γ = diag(0.6, 1, 1)).
fn faulty_game(n: usize) -> auv_agents::game::LqGame {
    let d = design(n, &Topology::Complete);
    let blocks = VehicleBlocks::new(&d.model, &d.control.game);
    let mut gamma = vec![[1.0; 3]; n];
    gamma[1] = [0.6, 1.0, 1.0];
    sub_game(&blocks, &d.graph.w(), &(0..n).collect::<Vec<_>>(), &gamma)
}

fn median_secs(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let t0 = std::time::Instant::now();
            f();
            t0.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

/// The centralized redesign after a single-vehicle fault, warm-started from the nominal design (what
/// `game-centralized` does on an FDI report): median times, the growth exponent between team sizes, and the
/// full (cold) design at 50 players.
fn report_redesign() {
    let opts = ControlConfig::default().game.solver();
    let mut last: Option<(usize, f64)> = None;
    for n in [5, 10, 20] {
        let p0 = solve_nash(&central_game(n), &opts).expect("Nash").p;
        let g = faulty_game(n);
        let t = median_secs(5, || {
            black_box(solve_nash_from(&g, p0.clone(), &opts).expect("redesign"));
        });
        let growth = last.map_or(String::new(), |(m, tm)| {
            format!(", growth exponent {:.2} from {m}", (t / tm).ln() / (n as f64 / m as f64).ln())
        });
        eprintln!("redesign after one LOE, {n} players: {:.2} ms median{growth}", t * 1e3);
        last = Some((n, t));
    }
    let g50 = central_game(50);
    let t = median_secs(1, || {
        black_box(solve_nash(&g50, &opts).expect("Nash"));
    });
    eprintln!("full centralized Nash design, 50 players (300 states): {t:.2} s");
}

/// What the central unit runs on an FDI report: `centralized::design_from` with the faulty vehicle's Γ̂,
/// warm-started from the nominal design, on the complete graph — solved on the team game's classes
/// (`game::class_game`), non-cooperative and cooperative; median times and growth exponents up to 200.
fn report_unit_redesign() {
    for mode in [Mode::NonCooperative, Mode::Cooperative] {
        let mut last: Option<(usize, f64)> = None;
        for n in [5, 10, 20, 50, 100, 200] {
            let d = design(n, &Topology::Complete);
            let nominal = centralized::design(&d, mode, &vec![[1.0; 3]; n]).expect("nominal");
            let mut gamma = vec![[1.0; 3]; n];
            gamma[1] = [0.6, 1.0, 1.0];
            let t = median_secs(5, || {
                black_box(centralized::design_from(&d, mode, &gamma, Some(&nominal.nash)).expect("redesign"));
            });
            let growth = last.map_or(String::new(), |(m, tm)| {
                format!(", growth exponent {:.2} from {m}", (t / tm).ln() / (n as f64 / m as f64).ln())
            });
            eprintln!("central unit redesign ({mode:?}) after one LOE, {n} players: {:.3} ms median{growth}", t * 1e3);
            last = Some((n, t));
        }
    }
}

fn bench_solves(c: &mut Criterion) {
    report_iterations();
    report_redesign();
    report_unit_redesign();
    let opts = ControlConfig::default().game.solver();
    {
        let game = central_game(20);
        let mut g20 = c.benchmark_group("coupled_riccati_20");
        g20.sample_size(10);
        g20.bench_function("centralized_nash_20_players", |b| b.iter(|| solve_nash(black_box(&game), &opts)));
        for n in [10, 20] {
            let p0 = solve_nash(&central_game(n), &opts).expect("Nash").p;
            let faulty = faulty_game(n);
            g20.bench_function(format!("redesign_after_one_loe_{n}_players"), |b| {
                b.iter(|| solve_nash_from(black_box(&faulty), p0.clone(), &opts))
            });
        }
        for n in [10, 20] {
            let d = design(n, &Topology::Complete);
            let nominal = centralized::design(&d, Mode::NonCooperative, &vec![[1.0; 3]; n]).expect("nominal");
            let mut gamma = vec![[1.0; 3]; n];
            gamma[1] = [0.6, 1.0, 1.0];
            g20.bench_function(format!("central_unit_redesign_after_one_loe_{n}_players"), |b| {
                b.iter(|| centralized::design_from(black_box(&d), Mode::NonCooperative, &gamma, Some(&nominal.nash)))
            });
        }
        g20.finish();
    }
    let mut g = c.benchmark_group("coupled_riccati");
    for n in [2, 5, 10] {
        let game = central_game(n);
        g.bench_function(format!("centralized_nash_{n}_players"), |b| b.iter(|| solve_nash(black_box(&game), &opts)));
    }
    let d = design(5, &Topology::Ring);
    g.bench_function("decentralized_local_game_per_neighbourhood", |b| {
        b.iter(|| decentralized::local_game(black_box(&d), 0, [1.0; 3]))
    });
    g.bench_function("semi_exchange_5_ring_all_rounds", |b| b.iter(|| design_exchange(black_box(&d))));
    let ex = design_exchange(&d).expect("exchange");
    let msgs: Vec<_> = ex.agents.iter().map(|a| a.outgoing()).collect();
    let inbox: Vec<_> = msgs.iter().filter(|m| m.from.get() == 2 || m.from.get() == 5).cloned().collect();
    g.bench_function("semi_exchange_one_round_per_neighbourhood", |b| {
        b.iter_batched(|| ex.agents[0].clone(), |mut a| a.receive(black_box(&inbox)), criterion::BatchSize::SmallInput)
    });
    let game = central_game(5);
    let threat: Vec<f64> = solve_nash(&game, &opts).expect("Nash").p.iter().map(expected_cost).collect();
    g.sample_size(10);
    g.bench_function("cooperative_bargaining_5_players", |b| {
        b.iter(|| nash_bargaining(black_box(&game), &threat, &opts, 2000))
    });
    g.finish();
}

fn bench_steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("apply_gains_per_step");
    for (scheme, topo) in [
        (SchemeKind::GameCentralized, Topology::Complete),
        (SchemeKind::GameSemi, Topology::Ring),
        (SchemeKind::GameDecentralized, Topology::Ring),
    ] {
        let d = design(5, &topo);
        let mut units = scheme.build(&d).expect("build");
        let ids = d.graph.ids().to_vec();
        let states: Vec<MeasuredState> = ids
            .iter()
            .enumerate()
            .map(|(i, id)| MeasuredState {
                vehicle: *id,
                age: 0,
                state: State::new(0.3, 2.0 * i as f64 + 0.2, 0.1, 0.0, 0.0, 0.0),
            })
            .collect();
        let received: Vec<Received> = ids[1..]
            .iter()
            .enumerate()
            .map(|(j, id)| Received {
                from: *id,
                age: 1,
                share: Share {
                    state: Some(states[j + 1].state.into()),
                    error: Some([0.1; 6]),
                    gamma_hat: Some([1.0; 3]),
                    ..Share::default()
                },
            })
            .collect();
        let unit: &mut Box<dyn Controller> = &mut units[0];
        let own: Vec<MeasuredState> = if scheme.is_centralized() { states.clone() } else { vec![states[0]] };
        let mut k = 10;
        g.bench_function(scheme.name(), |b| {
            b.iter(|| {
                k += 1;
                unit.step(&Observation { step: k, measurements: black_box(&own), received: &received })
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench_solves, bench_steps);
criterion_main!(benches);
