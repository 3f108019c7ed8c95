//! Channel-engine throughput: packets offered and decided per second for the EvoLogics S2C profile, with
//! 5 and 20 modems on a 100 m grid, each offering a 48 B share every 0.2 s (the thesis's Ts) for 60 s of
//! simulated time, advanced once per step as the lockstep runtime does.
//!
//! `channel_step`: the cost of one channel step per vehicle with the physical layer (`link::physics`) on
//! and off, the same profile otherwise, for 5, 20 and 100 modems: criterion's elements are vehicle-steps,
//! so its time per element is the channel step's cost per vehicle (issue 31: physics on must stay cheap).

use auv_agents::link::{AcousticChannel, LinkProfile};
use auv_plant::VehicleId;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;

const STEPS: u64 = 300;
const TS: f64 = 0.2;

fn run(profile: &LinkProfile, nodes: &[VehicleId]) -> u64 {
    let pos = |v: VehicleId| {
        let i = f64::from(v.get() - 1);
        ((i % 5.0) * 100.0, (i / 5.0).floor() * 100.0)
    };
    let dist = |a: VehicleId, b: VehicleId, _: f64| {
        let ((xa, ya), (xb, yb)) = (pos(a), pos(b));
        (xa - xb).hypot(ya - yb)
    };
    let Ok(mut ch) = AcousticChannel::new(profile.clone(), nodes, 1) else { return 0 };
    let mut delivered = 0;
    for k in 0..STEPS {
        let t = k as f64 * TS;
        for &v in nodes {
            let _ = ch.offer(t, v, 48, k);
        }
        delivered += ch.advance(t, dist).map_or(0, |d| d.len() as u64);
    }
    delivered + ch.drain(dist).map_or(0, |d| d.len() as u64)
}

fn throughput(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/links/evologics-s2c-im.toml");
    let profile = LinkProfile::load(std::path::Path::new(path)).expect("evologics profile");
    let mut g = c.benchmark_group("link_evologics");
    for n in [5u16, 20] {
        let nodes: Vec<VehicleId> = (1..=n).filter_map(|i| VehicleId::new(i64::from(i)).ok()).collect();
        g.throughput(Throughput::Elements(STEPS * u64::from(n)));
        g.bench_function(format!("{n}_nodes"), |b| b.iter(|| black_box(run(&profile, &nodes))));
    }
    g.finish();
    let mut g = c.benchmark_group("channel_step");
    for (label, on) in [("physics_off", false), ("physics_on", true)] {
        let mut p = profile.clone();
        if let Some(ph) = p.physics.as_mut() {
            ph.enabled = on;
        }
        for n in [5u16, 20, 100] {
            let nodes: Vec<VehicleId> = (1..=n).filter_map(|i| VehicleId::new(i64::from(i)).ok()).collect();
            g.throughput(Throughput::Elements(STEPS * u64::from(n)));
            g.bench_function(format!("{label}/{n}_vehicles"), |b| b.iter(|| black_box(run(&p, &nodes))));
        }
    }
    g.finish();
}

criterion_group!(benches, throughput);
criterion_main!(benches);
