//! Chapter-4 scenarios with the estimated FDI (`[fdi] mode = "estimated"`, issue 32) on the nonlinear plant
//! with the thesis's noise and current: every LOE is detected within the thesis's t_d = 4 s of t_f on the
//! right vehicle and axis, Γ̂ is within 0.05 of Γ ten seconds after the detection, Scenario 5's three faults
//! are isolated to their three vehicles, and a healthy run raises no alarm.
//!
//! The runs are shortened to t_f + 30 s (the debug test build); `auvtb report thesis` runs them in full.

use auv_agents::SchemeKind;
use auv_agents::fdi::FdiMode;
use auv_lockstep::config::{DEFAULT_SCENARIO, Scenario};
use auv_lockstep::runner::Lockstep;
use auv_plant::VehicleId;
use std::collections::BTreeMap;

const LOE20: &str = include_str!("../../configs/thesis/ch4-loe20-fdi20.toml");
const LOE40: &str = include_str!("../../configs/thesis/ch4-loe40-fdi7.toml");
const MULTI_245: &str = include_str!("../../configs/thesis/ch4-multi-2-4-5.toml");

/// What an estimated-FDI run showed: every delivered decision (vehicle, time, Γ̂) and each vehicle's
/// estimator Γ̂ at every step.
struct Observed {
    decisions: Vec<(VehicleId, f64, [f64; 3])>,
    gamma: BTreeMap<VehicleId, Vec<[f64; 3]>>,
    ts: f64,
    completed: bool,
}

fn run(text: &str, scheme: SchemeKind, duration: f64, seed: u64) -> Observed {
    let mut sc = Scenario::parse(text).expect("parses");
    sc.fdi.mode = FdiMode::Estimated;
    sc.scenario.duration = duration;
    sc.scenario.seed = seed;
    sc.metrics.window = Some([0.0, duration]);
    let r = sc.resolve(Some(scheme)).expect("resolves");
    let mut l = Lockstep::new(&r).expect("builds");
    let mut gamma: BTreeMap<VehicleId, Vec<[f64; 3]>> = BTreeMap::new();
    while l.running() {
        l.step();
        for u in l.units() {
            for (v, e) in u.estimated_fdi() {
                gamma.entry(*v).or_default().push(e.estimator().gamma());
            }
        }
    }
    let mut decisions = Vec::new();
    for u in l.units() {
        for e in u.fdi_events() {
            decisions.push((
                VehicleId::new(i64::from(e.vehicle)).expect("an id"),
                e.step as f64 * r.plant.ts,
                e.gamma_hat,
            ));
        }
    }
    let out = l.finish().expect("finishes");
    Observed { decisions, gamma, ts: r.plant.ts, completed: out.failure.is_none() }
}

/// Checks the faults `(vehicle, Γ)` at t_f = 40 s on the x axis: detected in (t_f, t_f + 4 s], only there,
/// and Γ̂ within 0.05 ten seconds later.
fn check(o: &Observed, faults: &[(u16, f64)], label: &str) {
    assert!(o.completed, "{label}: the run did not complete");
    for (id, g) in faults {
        let v = VehicleId::new(i64::from(*id)).unwrap();
        let (_, t, gh) =
            o.decisions.iter().find(|(w, _, _)| *w == v).unwrap_or_else(|| panic!("{label}: {v} not detected"));
        let td = t - 40.0;
        assert!(td > 0.0 && td <= 4.0, "{label}: {v} detected {td:.2} s after t_f");
        assert!(gh[0] < 0.9 && gh[1] == 1.0 && gh[2] == 1.0, "{label}: {v} isolated to the wrong axis: {gh:?}");
        let k = ((t + 10.0) / o.ts).round() as usize;
        let later = o.gamma[&v][k.min(o.gamma[&v].len() - 1)];
        eprintln!("{label}: {v} t_d = {td:.1} s, first Γ̂ {:.3}, Γ̂ ten seconds later {:.4} (Γ = {g})", gh[0], later[0]);
        assert!((later[0] - g).abs() <= 0.05, "{label}: {v} Γ̂ = {later:?} ten seconds after, Γ = {g}");
    }
    let faulty: Vec<VehicleId> = faults.iter().map(|(i, _)| VehicleId::new(i64::from(*i)).unwrap()).collect();
    let wrong: Vec<_> = o.decisions.iter().filter(|(v, _, _)| !faulty.contains(v)).collect();
    assert!(wrong.is_empty(), "{label}: false alarms {wrong:?}");
    assert!(o.decisions.iter().all(|(_, t, _)| *t > 40.0), "{label}: a decision before the fault: {:?}", o.decisions);
}

#[test]
fn single_loe_detected_within_the_thesis_delay() {
    for scheme in [SchemeKind::Lqr, SchemeKind::LqrDistributed] {
        check(&run(LOE20, scheme, 70.0, 1), &[(2, 0.8)], &format!("20 % LOE, {}", scheme.name()));
        check(&run(LOE40, scheme, 70.0, 1), &[(2, 0.6)], &format!("40 % LOE, {}", scheme.name()));
    }
}

#[test]
fn scenario_5_faults_are_isolated_to_their_vehicles() {
    check(&run(MULTI_245, SchemeKind::Lqr, 70.0, 1), &[(2, 0.6), (4, 0.8), (5, 0.6)], "Scenario 5, lqr");
    check(
        &run(MULTI_245, SchemeKind::GameDecentralized, 70.0, 2),
        &[(2, 0.6), (4, 0.8), (5, 0.6)],
        "Scenario 5, game-decentralized",
    );
}

/// The chapter-3 scenario (no fault), a few seeds and schemes: no decision at all.
#[test]
fn no_false_alarm_on_healthy_runs() {
    for (scheme, seed) in [(SchemeKind::Lqr, 1), (SchemeKind::LqrDistributed, 2), (SchemeKind::GameSemi, 3)] {
        let o = run(DEFAULT_SCENARIO, scheme, 40.0, seed);
        assert!(o.completed);
        assert!(o.decisions.is_empty(), "{} seed {seed}: {:?}", scheme.name(), o.decisions);
        assert!(o.gamma.values().all(|h| h.iter().all(|g| g.iter().all(|x| *x > 0.95))), "{}", scheme.name());
    }
}

/// The delivery path is the emulator's: a run whose units get no FDI of their own (`mode = "feedback"`,
/// no telemetry in simulation) but are handed, from outside, exactly the emulator's reports at the
/// emulator's steps reproduces the emulated run bit for bit. So a run with estimates differs from the
/// emulated one only by what the estimates say and when.
#[test]
fn estimates_fed_the_emulators_truth_reproduce_the_emulated_run() {
    let mut sc = Scenario::parse(MULTI_245).unwrap();
    sc.scenario.duration = 60.0;
    sc.metrics.window = Some([0.0, 60.0]);
    for scheme in [SchemeKind::Lqr, SchemeKind::GameSemi] {
        let emulated = auv_lockstep::runner::run(&sc.clone().resolve(Some(scheme)).unwrap()).unwrap();
        let mut fed = sc.clone();
        fed.fdi.mode = FdiMode::Feedback;
        let r = fed.resolve(Some(scheme)).unwrap();
        let reports = r.fdi_emulator();
        let mut l = Lockstep::new(&r).unwrap();
        let mut t_prev = None;
        while l.running() {
            let k = l.step_index();
            let t = k as f64 * r.plant.ts;
            let due: Vec<_> = reports.due(t_prev, t).copied().collect();
            t_prev = Some(t);
            for rep in due {
                let vehicle = r.ids[rep.vehicle];
                let est = auv_agents::fdi::FaultEstimate {
                    vehicle,
                    gamma_hat: rep.gamma_hat,
                    delay: Some(r.scenario.fdi.delay),
                };
                for u in l.units_mut() {
                    let mine = match u.unit() {
                        auv_agents::ControlUnit::Central => true,
                        auv_agents::ControlUnit::Agent(id) => id == vehicle,
                    };
                    if mine {
                        u.deliver(k, &est);
                    }
                }
            }
            l.step();
        }
        let out = l.finish().unwrap();
        assert_eq!(out.stats.units.fdi_events, emulated.stats.units.fdi_events, "{}", scheme.name());
        assert!(!out.stats.units.fdi_events.is_empty());
        assert_eq!(out.recording.samples, emulated.recording.samples, "{}: the runs differ", scheme.name());
    }
}

/// Float, lock-in-place and hard-over on AUV 2's surge at t_f = 40 s, estimated FDI, lqr: the estimator's Γ̂
/// stays in [0.05, 1], the run completes whenever the emulated run does, and what it reports is what
/// docs/fdi-estimator.md says: a float is declared as a near-total loss; a hard-over to the maximum makes the
/// controller command the other way, so it too is declared at Γ̂ ≈ 0.05; a lock-in-place below the cruise
/// command is declared with Γ̂ ≈ stuck level / command.
#[test]
fn non_loe_faults_never_diverge_because_of_the_estimate() {
    for (kind, extra) in [("float", ""), ("lock-in-place", "value = 100.0\n"), ("hard-over", "side = \"max\"\n")] {
        let text = LOE40.replace("kind = \"loe\"\nloss = 0.4\n", &format!("kind = \"{kind}\"\n{extra}"));
        assert_ne!(text, LOE40);
        let mut sc = Scenario::parse(&text).unwrap();
        sc.scenario.duration = 80.0;
        sc.metrics.window = Some([40.0, 80.0]);
        let emulated = auv_lockstep::runner::run(&sc.clone().resolve(Some(SchemeKind::Lqr)).unwrap()).unwrap();
        let o = run(&text, SchemeKind::Lqr, 80.0, 1);
        if emulated.failure.is_none() {
            assert!(o.completed, "{kind}: the estimated run diverged where the emulated one did not");
        }
        let v2 = VehicleId::new(2).unwrap();
        assert!(o.gamma.values().flatten().flatten().all(|g| (0.05..=1.0).contains(g)), "{kind}");
        let first = o.decisions.iter().find(|(v, _, _)| *v == v2);
        eprintln!("{kind}: first decision on AUV 2 {first:?}, Γ̂ at the end {:?}", o.gamma[&v2].last());
        match kind {
            "float" => {
                assert!(first.is_some_and(|(_, t, g)| *t > 40.0 && *t <= 44.0 && g[0] < 0.2), "{kind}: {first:?}")
            }
            // The vehicle is pushed ahead at τ_max; the controller commands the opposite way, so the axis
            // "produces the wrong sign": Γ̂ at the floor, declared as a near-total loss.
            "hard-over" => {
                assert!(first.is_some_and(|(_, t, g)| *t > 40.0 && *t <= 44.0 && g[0] < 0.2), "{kind}: {first:?}")
            }
            // Stuck at 100 N under a command of about 170 N: Γ̂ ≈ 100/170 at first, then wandering with the command.
            _ => assert!(first.is_some_and(|(_, t, g)| *t > 40.0 && g[0] < 0.9), "{kind}: {first:?}"),
        }
    }
}

/// The false-alarm count: healthy seeded runs of the chapter-3 scenarios (all pinned, single leader)
/// with every scheme, on ideal links and over the EvoLogics profile, estimated FDI: no decision at all.
/// 2 scenarios × 9 schemes × 2 link profiles × `AUVTB_FDI_SEEDS` seeds (default 6: 216 runs of 40 s).
/// Heavy for the debug suite: `cargo test --release -p auv-lockstep --test fdi_estimated -- --ignored`.
#[test]
#[ignore]
fn no_false_alarm_in_two_hundred_healthy_runs() {
    let seeds: u64 = std::env::var("AUVTB_FDI_SEEDS").ok().and_then(|s| s.parse().ok()).unwrap_or(6);
    let single = include_str!("../../configs/thesis/ch3-single-leader.toml");
    let (mut runs, mut alarms, mut incomplete) = (0, Vec::new(), 0);
    for (name, text) in [("ch3-nominal", DEFAULT_SCENARIO), ("ch3-single-leader", single)] {
        for profile in ["ideal", "evologics-s2c-im"] {
            for scheme in SchemeKind::ALL {
                for seed in 1..=seeds {
                    let mut sc = Scenario::parse(text).unwrap();
                    sc.links.profile = profile.to_string();
                    sc.fdi.mode = FdiMode::Estimated;
                    sc.scenario.seed = seed;
                    let Ok(r) = sc.resolve(Some(*scheme)) else { continue };
                    let out = auv_lockstep::runner::run(&r).unwrap();
                    runs += 1;
                    incomplete += usize::from(out.failure.is_some());
                    for e in &out.stats.units.fdi_events {
                        alarms.push(format!("{name} {profile} {} seed {seed}: {e:?}", scheme.name()));
                    }
                }
            }
        }
    }
    eprintln!("{runs} healthy runs ({incomplete} did not complete), {} false alarms", alarms.len());
    assert!(runs >= 200, "{runs} runs");
    assert!(alarms.is_empty(), "false alarms:\n{}", alarms.join("\n"));
}
