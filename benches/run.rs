//! A full thesis scenario (5 vehicles, 40 s, 200 steps) in-process, end to end: plant, controllers,
//! recording and metrics. Also the same scenario with 20 vehicles on a ring, in-process and over the embedded
//! Zenoh router (per-step latency = time / 200 steps).

use auv_testbed::config::{DEFAULT_SCENARIO, Scenario};
use auv_testbed::runner;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn scaled(n: usize) -> String {
    // n vehicles on a line across track, 2 m apart, pairs along the ring.
    let mut s = DEFAULT_SCENARIO.split("[[team.vehicles]]").next().unwrap_or_default().to_string();
    s = s.replace(
        "leader_gains = [1.0, 1.0, 1.0, 1.0, 1.0]",
        &format!("leader_gains = [{}]", vec!["1.0"; n].join(", ")),
    );
    for i in 1..=n {
        s.push_str(&format!("[[team.vehicles]]\nid = {i}\ninitial = [0.2, 0.3, 0.1, 0.0, 0.0, 0.0]\n"));
    }
    s.push_str("[formation]\nanchor = { vehicle = 1, offset = [0.0, 0.0, 0.0] }\npairs = [\n");
    for i in 1..n {
        s.push_str(&format!("  {{ from = {}, to = {}, offset = [0.0, -2.0, 0.0] }},\n", i, i + 1));
    }
    s.push_str(&format!("  {{ from = {n}, to = 1, offset = [0.0, {}.0, 0.0] }},\n]\n", 2 * (n - 1)));
    s
}

fn full_run(c: &mut Criterion) {
    let mut g = c.benchmark_group("full_run_40s");
    g.sample_size(20);
    let five = Scenario::parse(DEFAULT_SCENARIO).and_then(|s| s.resolve(None)).expect("default scenario");
    g.bench_function("lqr_5_vehicles", |b| b.iter(|| black_box(runner::run(&five).expect("runs"))));
    let twenty = Scenario::parse(&scaled(20)).and_then(|s| s.resolve(None)).expect("scaled scenario");
    g.bench_function("lqr_20_vehicles", |b| b.iter(|| black_box(runner::run(&twenty).expect("runs"))));
    for scheme in ["mpc-semi", "game-semi"] {
        let r = Scenario::parse(DEFAULT_SCENARIO)
            .and_then(|s| s.resolve(Some(scheme.parse().expect("scheme"))))
            .expect("default scenario");
        g.bench_function(format!("{scheme}_5_vehicles"), |b| b.iter(|| black_box(runner::run(&r).expect("runs"))));
    }
    g.finish();
    let mut z = c.benchmark_group("full_run_40s_over_zenoh");
    z.sample_size(10);
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().expect("tokio");
    let opts = auv_testbed::net::NetOptions::default();
    z.bench_function("lqr_5_vehicles_embedded_router", |b| {
        b.iter(|| black_box(rt.block_on(auv_testbed::net::embedded::run(&five, &opts)).expect("runs")))
    });
    // 20 agents, 22 sessions; the ring's semi-decentralized MPC exchanges a share per agent per step.
    z.bench_function("lqr_20_vehicles_embedded_router", |b| {
        b.iter(|| black_box(rt.block_on(auv_testbed::net::embedded::run(&twenty, &opts)).expect("runs")))
    });
    let twenty_semi = Scenario::parse(&scaled(20))
        .and_then(|s| s.resolve(Some("mpc-semi".parse().expect("scheme"))))
        .expect("scaled scenario");
    z.bench_function("mpc_semi_20_vehicles_embedded_router", |b| {
        b.iter(|| black_box(rt.block_on(auv_testbed::net::embedded::run(&twenty_semi, &opts)).expect("runs")))
    });
    z.finish();
}

criterion_group!(benches, full_run);
criterion_main!(benches);
