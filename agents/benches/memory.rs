//! Heap held per control unit against team size, for every distributed scheme: the bytes a unit keeps after
//! its design, and after 50 steps with its neighbours' shares (a counting allocator, so the figure is exact
//! and independent of the allocator's own overhead and of the process's other memory).
//!
//! `cargo bench -p auv-agents --bench memory` prints one line per scheme and team size.

use auv_agents::controller::{MeasuredState, Observation, Received};
use auv_agents::{SchemeKind, Topology};
use auv_plant::State;
use common::design;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicIsize, Ordering};

mod common;

/// System allocator that keeps the number of bytes currently allocated.
struct Counting;

static LIVE: AtomicIsize = AtomicIsize::new(0);
static PEAK: AtomicIsize = AtomicIsize::new(0);

fn grew(by: isize) {
    let now = LIVE.fetch_add(by, Ordering::Relaxed) + by;
    PEAK.fetch_max(now, Ordering::Relaxed);
}

// SAFETY: every call is forwarded unchanged to the system allocator; only a counter is updated beside it.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        grew(layout.size() as isize);
        // SAFETY: same layout contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size() as isize, Ordering::Relaxed);
        // SAFETY: `ptr` was allocated by `alloc` above with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        grew(new_size as isize - layout.size() as isize);
        // SAFETY: forwarded with the caller's guarantees.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

fn live() -> isize {
    LIVE.load(Ordering::Relaxed)
}

/// (bytes per unit after the design, after 50 steps; peak bytes above the start while designing and stepping).
fn per_unit(scheme: SchemeKind, n: usize) -> (f64, f64, f64) {
    let d = design(n, &Topology::Ring);
    let ids = d.graph.ids().to_vec();
    let before = live();
    PEAK.store(before, Ordering::Relaxed);
    let mut units = scheme.build(&d).expect("build");
    let designed = (live() - before) as f64 / n as f64;
    let states: Vec<MeasuredState> = ids
        .iter()
        .enumerate()
        .map(|(i, id)| MeasuredState {
            vehicle: *id,
            age: 0,
            state: State::new(0.3, 2.0 * i as f64 + 0.2, 0.1, 0.0, 0.0, 0.0),
        })
        .collect();
    let mut shares: Vec<Option<Received>> = vec![None; n];
    for k in 0..50u64 {
        let mut next = vec![None; n];
        for (i, u) in units.iter_mut().enumerate() {
            let nb = d.graph.neighbours(i);
            let received: Vec<Received> = nb.iter().filter_map(|&j| shares[j].clone()).collect();
            let dec = u
                .step(&Observation { step: k, measurements: std::slice::from_ref(&states[i]), received: &received })
                .expect("step");
            next[i] = dec.share.map(|share| Received { from: ids[i], age: 1, share });
        }
        shares = next;
    }
    drop(shares);
    let stepped = (live() - before) as f64 / n as f64;
    let peak = (PEAK.load(Ordering::Relaxed) - before) as f64;
    drop(units);
    (designed, stepped, peak)
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return; // `cargo bench -- --list` and criterion-style discovery
    }
    println!("{:<20} {:>5} {:>16} {:>17} {:>10}", "scheme", "N", "KiB/unit design", "KiB/unit 50 steps", "peak MiB");
    for scheme in [
        SchemeKind::GameSemi,
        SchemeKind::GameDecentralized,
        SchemeKind::MpcSemi,
        SchemeKind::MpcDecentralized,
        SchemeKind::LqrDistributed,
    ] {
        for n in [5, 20, 50, 100] {
            let (a, b, p) = per_unit(scheme, n);
            println!("{:<20} {n:>5} {:>16.1} {:>17.1} {:>10.1}", scheme.name(), a / 1024.0, b / 1024.0, p / 1048576.0);
        }
    }
}
