//! Start-up: the design time (`SchemeKind::build`, every unit of the team designed, the team-loop checks
//! included) of the distributed schemes at N = 20, 50, 100, 200 vehicles on the ring (the centralized ones
//! on the complete graph, as `centralized_topology` has it), every vehicle pinned, in the default (robust)
//! formulation; and of a partially pinned ring (every fourth vehicle
//! pinned), where the leader observer and the graph coupling of mpc-semi do their work. Prints the median of
//! `DESIGN_REPS` builds per cell and the growth exponent between consecutive N.
//!
//! `cargo bench -p auv-agents --bench design` (release). `DESIGN_N=20,50,100`,
//! `DESIGN_SCHEMES=mpc-semi,game-semi` and `DESIGN_REPS=3` choose what runs. The centralized schemes solve
//! one problem over the whole team (N·6 states, a 3N-input QP or N coupled Riccati equations) and are not
//! in the default set: `DESIGN_SCHEMES=game-centralized DESIGN_N=5,10,20` times them.

use auv_agents::design::ControlConfig;
use auv_agents::testing::TestTeam;
use auv_agents::{SchemeKind, Topology};
use nalgebra::Vector3;
use std::time::Instant;

fn list(var: &str, default: &str) -> Vec<String> {
    std::env::var(var).unwrap_or_else(|_| default.to_string()).split(',').map(|s| s.trim().to_string()).collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let ns: Vec<usize> = list("DESIGN_N", "20,50,100,200").iter().filter_map(|s| s.parse().ok()).collect();
    let schemes: Vec<SchemeKind> =
        list("DESIGN_SCHEMES", "lqr-distributed,mpc-semi,mpc-decentralized,game-semi,game-decentralized")
            .iter()
            .map(|s| SchemeKind::ALL.iter().copied().find(|k| k.name() == s).unwrap_or_else(|| panic!("no scheme {s}")))
            .collect();
    let reps: usize = list("DESIGN_REPS", "3").first().and_then(|s| s.parse().ok()).unwrap_or(3).max(1);
    for (label, every) in [("all pinned", 1usize), ("every 4th pinned", 4)] {
        println!("\ndesign time [s], ring, {label}, median of {reps}");
        print!("{:<20}", "scheme");
        for n in &ns {
            print!("{:>10}", format!("N={n}"));
        }
        println!("{:>12}", "exponent");
        for &scheme in &schemes {
            print!("{:<20}", scheme.name());
            let mut times = Vec::new();
            for &n in &ns {
                let g: Vec<f64> = (0..n).map(|i| if i % every == 0 { 1.0 } else { 0.0 }).collect();
                // The centralized schemes run on `centralized_topology`, the complete graph in every shipped config.
                let topology = if scheme.is_centralized() { Topology::Complete } else { Topology::Ring };
                let design = TestTeam::thesis(n)
                    .topology(topology)
                    .pinning(&g)
                    .offsets(|i| Vector3::new(0.0, 2.0 * i as f64, 0.0))
                    .control(ControlConfig::default())
                    .build();
                let t: Vec<f64> = (0..reps)
                    .map(|_| {
                        let t0 = Instant::now();
                        let units = scheme.build(&design);
                        let dt = t0.elapsed().as_secs_f64();
                        // A design that fails is not a time: say so and stop.
                        let units = units.unwrap_or_else(|e| panic!("{scheme} at N = {n} ({label}): {e}"));
                        std::hint::black_box(units.len());
                        dt
                    })
                    .collect();
                let m = median(t);
                times.push(m);
                print!("{m:>10.3}");
            }
            let exponents: Vec<String> = (1..ns.len())
                .map(|k| format!("{:.1}", (times[k] / times[k - 1]).ln() / (ns[k] as f64 / ns[k - 1] as f64).ln()))
                .collect();
            println!("{:>12}", exponents.join(" "));
        }
    }
}
