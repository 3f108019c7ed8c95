//! The random-team property suite, fast subset (the full run of 200 teams per scheme is
//! `auvtb teams --count 200`, documented in agents/FORMATION_NOTES.md).
//!
//! Every judged scheme (all but the oracle `lqr`) on seeded random teams of 2–6 vehicles — lines, stars,
//! rings, complete graphs, random trees and random graphs, 1..N pinned, faults — with offset-free tracking
//! and the leader observer must keep the whole property: complete, end with every vehicle within 0.1 m of its
//! place, and have J_x within 3× of the best scheme on the team.

use auv_agents::SchemeKind;
use auv_plant::PlantModel;
use auv_testbed::report::{Formulation, RunKey, run_key};
use auv_testbed::teams::{Property, TeamOptions, judged_schemes, suite};

#[test]
fn every_scheme_keeps_the_formation_on_random_small_teams() {
    let opts = TeamOptions { min_vehicles: 2, max_vehicles: 6, duration: 60.0, ..TeamOptions::default() };
    let property = Property::for_tracking(true);
    let results = suite(1..9, &opts, &judged_schemes(), property, 2, &|_| {});
    assert_eq!(results.len(), 8);
    let families: std::collections::BTreeSet<String> = results.iter().map(|r| format!("{:?}", r.team.family)).collect();
    assert!(families.len() >= 3, "the subset covers too few graph families: {families:?}");
    let violations: Vec<&String> = results.iter().flat_map(|r| r.violations.iter().map(|(_, v)| v)).collect();
    assert!(
        violations.is_empty(),
        "{} violation(s):\n{}",
        violations.len(),
        violations.iter().map(|v| v.as_str()).collect::<Vec<_>>().join("\n")
    );
}

/// In the thesis's formulation (no offset-free tracking, no leader observer) the same teams are lost under
/// the thesis's 4 N current: the property is not vacuous, and the switches are what keep them.
#[test]
fn without_offset_free_tracking_the_current_wins() {
    let opts = TeamOptions {
        min_vehicles: 2,
        max_vehicles: 6,
        offset_free: false,
        leader_observer: false,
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
        let key = RunKey { config, scheme, plant: PlantModel::Nonlinear, fdi_error: None, formulation };
        let m = run_key(&key).unwrap().metrics.unwrap_or_else(|| panic!("{config} {scheme} did not complete"));
        (m.j_x, m.j_x_s)
    };
    let mut thesis_misses = 0;
    for scheme in judged_schemes() {
        let (all, _) = run("ch3-nominal.toml", scheme, Formulation::OffsetFree);
        let (one, one_s) = run("ch3-single-leader.toml", scheme, Formulation::OffsetFree);
        assert!(one <= 1.5 * all && one_s <= 0.2, "{scheme}: J_x {all:.3} → {one:.3}, J_x^s {one_s:.3}");
        let (all_t, _) = run("ch3-nominal.toml", scheme, Formulation::Thesis);
        let (one_t, one_ts) = run("ch3-single-leader.toml", scheme, Formulation::Thesis);
        thesis_misses += usize::from(!(one_t.is_finite() && one_t <= 1.5 * all_t && one_ts <= 0.2));
    }
    assert!(thesis_misses >= 4, "only {thesis_misses} schemes miss the bar in the thesis's formulation");
}
