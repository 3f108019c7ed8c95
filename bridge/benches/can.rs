//! The per-period work of a bridge: thruster allocation of one τ, encoding the four commands, decoding
//! feedback frames, and the candump log line of a frame.

use auv_bridge::codec::{Command, Feedback, VescCodec, candump_line};
use auv_bridge::{ThrusterAllocation, ThrusterLayout};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use std::hint::black_box;

fn allocation(c: &mut Criterion) {
    let alloc = ThrusterAllocation::new(ThrusterLayout::vectored_four([400.0, 400.0, 100.0])).expect("layout");
    let mut g = c.benchmark_group("allocation");
    let inside = Vector3::new(170.0, 20.0, 5.0);
    g.bench_function("tau_within_limits", |b| b.iter(|| alloc.allocate(black_box(&inside))));
    let outside = Vector3::new(900.0, -700.0, 300.0);
    g.bench_function("tau_saturated", |b| b.iter(|| alloc.allocate(black_box(&outside))));
    let f = [120.0, 80.0, 110.0, 90.0];
    g.bench_function("achieved_tau", |b| b.iter(|| alloc.achieved(black_box(&f))));
    g.finish();
}

fn codec(c: &mut Criterion) {
    let codec = VescCodec::vesc_default().expect("built-in DBC");
    let mut g = c.benchmark_group("vesc_codec");
    g.bench_function("encode_set_current", |b| b.iter(|| codec.encode_command(23, black_box(&Command::Current(51.0)))));
    let fb =
        codec.encode_feedback(23, &Feedback::Status { erpm: 3000.0, current: 10.0, duty: 0.5 }).expect("STATUS frame");
    g.bench_function("decode_status", |b| b.iter(|| codec.decode(black_box(&fb))));
    g.bench_function("candump_line", |b| b.iter(|| candump_line(black_box(1_797_234_466_744_321), "vcan0", &fb)));
    g.finish();
}

criterion_group!(benches, allocation, codec);
criterion_main!(benches);
