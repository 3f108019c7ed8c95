//! Plant benchmarks: one team step (RK4, 10 sub-steps, noise and currents) for several team sizes, and
//! the linear prediction-model plant for comparison.

use auv_plant::{Input, PlantConfig, PlantModel, State, TeamSim};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn team_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("plant_step");
    for model in [PlantModel::Nonlinear, PlantModel::Linear] {
        for n in [5usize, 20, 100] {
            let cfg = PlantConfig { model, ..PlantConfig::thesis(1) };
            let initial = vec![State::new(0.0, 0.0, 0.1, 1.0, 0.0, 0.0); n];
            let mut sim = TeamSim::new(cfg.clone(), initial.clone()).expect("valid plant");
            let u = vec![Input::new(170.0, 0.0, 0.0); n];
            g.bench_with_input(BenchmarkId::new(format!("{model:?}"), n), &n, |b, _| {
                b.iter(|| {
                    if sim.step_index() > 10_000 {
                        sim = TeamSim::new(cfg.clone(), initial.clone()).expect("valid plant");
                    }
                    black_box(sim.step(black_box(&u)).expect("stable"));
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, team_step);
criterion_main!(benches);
