//! One control step of each MPC scheme (thesis scenario, ring, g = 1), and how the centralized and
//! semi-decentralized steps scale with team size.
//!
//! `cargo bench -p auv-agents --bench mpc_step -- --warm-up-time 1 --measurement-time 3`

use auv_agents::controller::{Controller, MeasuredState, Observation, Received};
use auv_agents::scheme::{SchemeKind, TeamDesign};
use auv_agents::testing::TestTeam;
use auv_plant::State;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{Vector3, Vector6};
use std::f64::consts::PI;
use std::hint::black_box;

/// n vehicles on a ring, every one pinned, on a line 2 m apart centred on the leader.
fn design(n: usize) -> TeamDesign {
    TestTeam::thesis(n).offsets(|i| Vector3::new(0.0, 2.0 * i as f64 - (n as f64 - 1.0), 0.0)).build()
}

fn initial(n: usize) -> Vec<State> {
    let base = [[0.2, 0.3, PI / 15.0], [0.3, 0.3, PI / 20.0], [0.25, 0.3, PI / 15.0], [0.25, 0.25, PI / 20.0]];
    (0..n).map(|i| Vector6::new(base[i % 4][0], base[i % 4][1], base[i % 4][2], 0.0, 0.0, 0.0)).collect()
}

/// The unit under test (the central unit, or agent 0) with the observation it sees each step; one warm-up
/// step of every unit provides the neighbour shares an agent receives.
fn setup(kind: SchemeKind, n: usize) -> (Box<dyn Controller>, Vec<MeasuredState>, Vec<Received>) {
    let d = design(n);
    let ids = d.graph.ids().to_vec();
    let mut units = kind.build(&d).expect("build");
    let all: Vec<MeasuredState> =
        initial(n).into_iter().enumerate().map(|(i, state)| MeasuredState { vehicle: ids[i], age: 0, state }).collect();
    let mut shares = Vec::new();
    for (i, u) in units.iter_mut().enumerate() {
        let meas = if kind.is_centralized() { all.clone() } else { vec![all[i]] };
        let dec = u.step(&Observation { step: 0, measurements: &meas, received: &[] }).expect("warm-up step");
        if let Some(s) = dec.share {
            shares.push(Received { from: ids[i], age: 1, share: s });
        }
    }
    let unit = units.swap_remove(0);
    if kind.is_centralized() {
        (unit, all, Vec::new())
    } else {
        let nb = d.graph.neighbours(0);
        let received = shares.into_iter().filter(|r| nb.iter().any(|&j| ids[j] == r.from)).collect();
        (unit, vec![all[0]], received)
    }
}

/// One step of `kind`'s unit on an `n`-vehicle ring. The design is built on first use, so a filtered run
/// (`-- mpc_step_n5`) does not pay for the large teams' designs.
fn bench_step(c: &mut Criterion, group: &str, kind: SchemeKind, n: usize, samples: usize) {
    let mut state = None;
    let mut k = 1u64;
    let mut g = c.benchmark_group(group);
    g.sample_size(samples);
    g.bench_function(BenchmarkId::new(kind.name(), n), |b| {
        let (unit, meas, received) = state.get_or_insert_with(|| setup(kind, n));
        b.iter(|| {
            let obs = Observation { step: k, measurements: meas, received };
            k += 1;
            black_box(unit.step(black_box(&obs)).expect("step"))
        })
    });
    g.finish();
}

fn schemes(c: &mut Criterion) {
    for kind in [SchemeKind::MpcCentralized, SchemeKind::MpcSemi, SchemeKind::MpcDecentralized] {
        bench_step(c, "mpc_step_n5", kind, 5, 100);
    }
}

/// Team sizes 5 … 100 on a ring. At N = 100 the centralized QP has 300 variables and a 5 400-row
/// prediction (its design takes a minute), so the large sizes take few samples.
fn scaling(c: &mut Criterion) {
    for kind in [SchemeKind::MpcCentralized, SchemeKind::MpcSemi] {
        for n in [5, 10, 20, 50, 100] {
            bench_step(c, "mpc_step_scaling", kind, n, if n >= 50 { 10 } else { 100 });
        }
    }
}

criterion_group!(benches, schemes, scaling);
criterion_main!(benches);
