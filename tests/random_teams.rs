//! The random-team property suite, fast subset (the full run of 200 teams per scheme is
//! `auvtb teams --count 200`, documented in agents/FORMATION_NOTES.md).
//!
//! Every judged scheme (all but the oracle `lqr`) on seeded random teams of 2–6 vehicles — lines, stars,
//! rings, complete graphs, random trees and random graphs, 1..N pinned, faults — with offset-free tracking
//! and the leader observer must keep the whole property: complete, end with every vehicle within 0.1 m of its
//! place, and have J_x within 3× of the best scheme on the team.

mod common;

use auv_agents::SchemeKind;
use auv_plant::PlantModel;
use auv_testbed::report::{Formulation, RunKey, run_key};
use auv_testbed::teams::{Property, TeamOptions, judged_schemes, suite};

/// The first faulty team of 10–12 vehicles from seed 1 on (the draw is a function of the seed: the same team
/// every run).
fn large_faulty_team() -> auv_testbed::teams::Team {
    let opts = TeamOptions { min_vehicles: 10, max_vehicles: 12, duration: 60.0, ..TeamOptions::default() };
    (1..).map(|seed| auv_testbed::teams::random_team(seed, &opts)).find(|t| t.faulty).expect("some seed draws a fault")
}

fn assert_kept(results: &[auv_testbed::teams::TeamResult]) {
    let violations: Vec<&String> = results.iter().flat_map(|r| r.violations.iter().map(|(_, v)| v)).collect();
    assert!(
        violations.is_empty(),
        "{} violation(s):\n{}",
        violations.len(),
        violations.iter().map(|v| v.as_str()).collect::<Vec<_>>().join("\n")
    );
}

/// What a user gets: the teams carry no [control] section, so they run the default formulation.
#[test]
fn every_scheme_keeps_the_formation_on_random_small_teams() {
    let opts = TeamOptions { min_vehicles: 2, max_vehicles: 6, duration: 60.0, ..TeamOptions::default() };
    let property = Property::for_tracking(true);
    let results = suite(1..9, &opts, &judged_schemes(), property, 2, &|_| {});
    assert_eq!(results.len(), 8);
    assert!(results.iter().all(|r| !r.team.toml.contains("[control")), "the teams state no formulation");
    let families: std::collections::BTreeSet<String> = results.iter().map(|r| format!("{:?}", r.team.family)).collect();
    assert!(families.len() >= 3, "the subset covers too few graph families: {families:?}");
    assert!(results.iter().any(|r| r.team.faulty), "the subset has no faulty team");
    assert!(results.iter().any(|r| r.team.pinned < r.team.vehicles), "the subset has no partially pinned team");
    assert_kept(&results);
}

/// A team of 10–12 vehicles with an LOE fault, partially pinned or not, every judged scheme, no [control].
#[test]
fn every_scheme_keeps_the_formation_on_a_large_faulty_team() {
    let team = large_faulty_team();
    assert!(team.vehicles >= 10 && team.faulty && !team.toml.contains("[control"));
    let outcomes: Vec<auv_testbed::teams::Outcome> =
        judged_schemes().into_iter().map(|s| auv_testbed::teams::run_team(&team, s)).collect();
    let property = Property::for_tracking(true);
    let violations = auv_testbed::teams::violations(&team, &outcomes, property.final_bound, property.ratio);
    assert!(violations.is_empty(), "{violations:#?}");
}

/// In the thesis's formulation (no offset-free tracking, no leader observer) the same teams are lost under
/// the thesis's 4 N current: the property is not vacuous, and the switches are what keep them.
#[test]
fn without_offset_free_tracking_the_current_wins() {
    let opts = TeamOptions {
        min_vehicles: 2,
        max_vehicles: 6,
        formulation: Some(auv_agents::Formulation::Thesis),
        ..TeamOptions::default()
    };
    let property = Property { ratio: f64::INFINITY, ..Property::for_tracking(true) };
    let results = suite(1..9, &opts, &judged_schemes(), property, 2, &|_| {});
    let lost = results.iter().map(|r| r.violations.len()).sum::<usize>();
    assert!(lost >= 8, "only {lost} of {} runs missed 0.1 m without offset-free tracking", 8 * judged_schemes().len());
}

/// The bar on the thesis's team with a single leader (g = [1, 0, 0, 0, 0]): with offset-free tracking
/// and the leader observer every scheme's J_x is within 1.5× of its all-pinned J_x and J_x^s ≤ 0.2; in the
/// thesis's formulation some scheme misses it (the half that shows the check can fail).
#[test]
fn the_single_leader_team_stays_within_one_and_a_half_times_the_all_pinned_one() {
    let run = |config: &'static str, scheme: SchemeKind, formulation: Formulation| {
        let key =
            RunKey { config, scheme, plant: PlantModel::Nonlinear, fdi_error: None, formulation, estimated: false };
        let m = run_key(&key).unwrap().metrics.unwrap_or_else(|| panic!("{config} {scheme} did not complete"));
        (m.j_x, m.j_x_s)
    };
    // The shipped files as a user would run them with the `formulation` line taken out: the default.
    let as_user = |config: &str, scheme: SchemeKind| {
        let text = common::read_repo(&format!("configs/thesis/{config}"));
        let without = text.replace("formulation = \"thesis\"\n", "");
        assert_ne!(without, text, "{config} states the thesis formulation");
        let r = auv_lockstep::config::Scenario::parse(&without).unwrap().resolve(Some(scheme)).unwrap();
        assert_eq!(r.design.control.formulation_report().label, "robust");
        let m = auv_lockstep::runner::run(&r).unwrap().metrics.unwrap_or_else(|| panic!("{config} {scheme}"));
        (m.j_x, m.j_x_s)
    };
    let mut thesis_misses = 0;
    for scheme in judged_schemes() {
        let (all, _) = as_user("ch3-nominal.toml", scheme);
        let (one, one_s) = as_user("ch3-single-leader.toml", scheme);
        assert!(one <= 1.5 * all && one_s <= 0.2, "{scheme}: J_x {all:.3} → {one:.3}, J_x^s {one_s:.3}");
        let (all_t, _) = run("ch3-nominal.toml", scheme, Formulation::Thesis);
        let (one_t, one_ts) = run("ch3-single-leader.toml", scheme, Formulation::Thesis);
        thesis_misses += usize::from(!(one_t.is_finite() && one_t <= 1.5 * all_t && one_ts <= 0.2));
    }
    assert!(thesis_misses >= 4, "only {thesis_misses} schemes miss the bar in the thesis's formulation");
}

/// The MPC fast path (issue 16) against Clarabel, closed loop, on every shipped thesis scenario in both
/// formulations and on random teams, for every MPC scheme:
/// - per step: with `solver = "checked"` Clarabel solves each step's QP beside the fast path (whose input is
///   applied), and the two inputs agree to 1e-6 N on every step of every run;
/// - per run, on the offset-free formulation and the random teams: a Clarabel-only run gives the same
///   commands as the fast run to 1e-6 N at every step and the same measures to 1e-6 relative, wherever the
///   formation is kept (where it is lost the loop amplifies any round-off, and two runs part as two Clarabel
///   runs with other tolerances would);
/// - the fast runs solve no QP by Clarabel unless the scenario asks for the terminal equality, and the bounds
///   are active somewhere (the active set is exercised, not only the interior law).
#[test]
fn the_mpc_fast_path_agrees_with_clarabel_on_every_scenario_and_random_teams() {
    use auv_agents::mpc::QpSolverKind;
    use auv_lockstep::config::Scenario;
    let mut scenarios: Vec<(String, Scenario, bool)> = Vec::new();
    for (name, text) in auv_testbed::report::THESIS_CONFIGS {
        for offset_free in [false, true] {
            let mut sc = Scenario::parse(text).unwrap();
            sc.control.set_formulation(if offset_free { Formulation::Robust } else { Formulation::Thesis });
            scenarios.push((format!("{name} (offset-free {offset_free})"), sc, offset_free));
        }
    }
    let opts = TeamOptions { min_vehicles: 2, max_vehicles: 6, duration: 30.0, ..TeamOptions::default() };
    for seed in 1..5 {
        let team = auv_testbed::teams::random_team(seed, &opts);
        scenarios.push((format!("random team {seed}"), Scenario::parse(&team.toml).unwrap(), true));
    }
    let cases: Vec<(&(String, Scenario, bool), SchemeKind)> = scenarios
        .iter()
        .flat_map(|s| [SchemeKind::MpcSemi, SchemeKind::MpcDecentralized, SchemeKind::MpcCentralized].map(|k| (s, k)))
        .collect();
    // (failures, active-set solves, whole-run comparisons) of one case.
    let check = |((name, sc, whole), scheme): &(&(String, Scenario, bool), SchemeKind)| {
        let run = |solver| {
            let mut sc = sc.clone();
            sc.control.mpc.solver = solver;
            auv_lockstep::runner::run(&sc.resolve(Some(*scheme)).unwrap()).unwrap()
        };
        let what = format!("{name}, {scheme}");
        let mut failures = Vec::new();
        let fast = run(QpSolverKind::Checked);
        let s = &fast.stats.units;
        let equality = matches!(sc.control.mpc.terminal.name(), "equality" | "soft");
        if !equality && (s.qp_clarabel != 0 || s.qp_unconstrained == 0) {
            failures.push(format!("{what}: {} Clarabel and {} interior solves", s.qp_clarabel, s.qp_unconstrained));
        }
        if s.qp_unconstrained + s.qp_active_set > 0 {
            match s.qp_check_difference {
                Some(d) if d <= 1e-6 => {}
                d => failures.push(format!("{what}: per-step |Δu| {d:?} N")),
            }
        }
        let kept = auv_testbed::teams::final_error(&fast).is_some_and(|e| e <= 0.1);
        if !(*whole && kept) {
            return (failures, s.qp_active_set, 0);
        }
        let reference = run(QpSolverKind::Clarabel);
        let sb = &reference.stats.units;
        if sb.qp_unconstrained + sb.qp_active_set != 0 || sb.qp_check_difference.is_some() {
            failures.push(format!("{what}: the reference took the fast path"));
        }
        if s.qp_unconstrained + s.qp_active_set + s.qp_clarabel != sb.qp_clarabel
            || fast.recording.samples.len() != reference.recording.samples.len()
        {
            failures.push(format!("{what}: the runs differ in length"));
        }
        let worst = fast
            .recording
            .samples
            .iter()
            .zip(&reference.recording.samples)
            .flat_map(|(a, b)| a.command.iter().zip(&b.command).map(|(u, v)| (u - v).amax()))
            .fold(0.0f64, f64::max);
        if worst > 1e-6 {
            failures.push(format!("{what}: run commands differ by {worst:e} N"));
        }
        match (fast.metrics.as_ref(), reference.metrics.as_ref()) {
            (Some(ma), Some(mb)) => {
                for (key, x, y) in numbers(&serde_json::to_value(ma).unwrap(), &serde_json::to_value(mb).unwrap()) {
                    if (x - y).abs() > 1e-6 * x.abs().max(y.abs()).max(1e-9) {
                        failures.push(format!("{what}: {key} {x} vs {y}"));
                    }
                }
            }
            _ => failures.push(format!("{what}: metrics of one run only")),
        }
        (failures, s.qp_active_set, 1)
    };
    let (cases, check) = (&cases, &check);
    let results: Vec<(Vec<String>, u64, usize)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..2)
            .map(|w| scope.spawn(move || cases.iter().skip(w).step_by(2).map(check).collect::<Vec<_>>()))
            .collect();
        workers.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    let failures: Vec<&String> = results.iter().flat_map(|r| &r.0).collect();
    let active_set: u64 = results.iter().map(|r| r.1).sum();
    let whole: usize = results.iter().map(|r| r.2).sum();
    assert!(
        failures.is_empty(),
        "{} disagreement(s):\n{}",
        failures.len(),
        failures.iter().map(|s| s.as_str()).collect::<Vec<_>>().join("\n")
    );
    assert_eq!(results.len(), scenarios.len() * 3);
    assert!(whole >= 30, "only {whole} runs kept the formation and were compared whole");
    assert!(active_set > 0, "no run saturated an input: the active set was never exercised");
    eprintln!("{} runs checked per step, {whole} compared whole; {active_set} active-set solves", results.len());
}

/// Pairs of numbers at the same place in two JSON values (key paths joined by '.').
fn numbers(a: &serde_json::Value, b: &serde_json::Value) -> Vec<(String, f64, f64)> {
    fn walk(a: &serde_json::Value, b: &serde_json::Value, path: String, out: &mut Vec<(String, f64, f64)>) {
        use serde_json::Value::*;
        match (a, b) {
            (Number(x), Number(y)) => out.push((path, x.as_f64().unwrap(), y.as_f64().unwrap())),
            (Object(x), Object(y)) => {
                assert_eq!(x.len(), y.len(), "{path}");
                for (k, v) in x {
                    walk(v, &y[k], format!("{path}.{k}"), out);
                }
            }
            (Array(x), Array(y)) => {
                assert_eq!(x.len(), y.len(), "{path}");
                for (i, (v, w)) in x.iter().zip(y).enumerate() {
                    walk(v, w, format!("{path}[{i}]"), out);
                }
            }
            _ => assert_eq!(a, b, "{path}"),
        }
    }
    let mut out = Vec::new();
    walk(a, b, String::new(), &mut out);
    out
}

/// Random faulty teams (an LOE on a random vehicle and axis) with the estimated FDI (`[fdi] mode =
/// "estimated"`): every judged scheme keeps the formation, and no decision names a vehicle or axis without a
/// fault (a sway or yaw LOE in cruise may go undetected: those axes are hardly commanded, see
/// docs/fdi-estimator.md; offset-free tracking then carries the loss).
#[test]
fn every_scheme_keeps_the_formation_on_faulty_teams_with_the_estimated_fdi() {
    let opts = TeamOptions {
        min_vehicles: 2,
        max_vehicles: 5,
        duration: 60.0,
        fault_probability: 1.0,
        fdi_mode: Some(auv_agents::fdi::FdiMode::Estimated),
        ..TeamOptions::default()
    };
    let results = suite(1..5, &opts, &judged_schemes(), Property::for_tracking(true), 2, &|_| {});
    assert!(results.iter().all(|r| r.team.faulty && r.team.toml.contains("mode = \"estimated\"")));
    assert_kept(&results);
    let alarms: Vec<String> = results
        .iter()
        .flat_map(|r| {
            r.outcomes.iter().filter(|o| o.false_alarms > 0).map(move |o| format!("team {} {}", r.team.seed, o.scheme))
        })
        .collect();
    assert!(alarms.is_empty(), "false alarms: {alarms:?}");
}
