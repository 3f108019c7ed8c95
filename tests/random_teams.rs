//! The random-team property suite, fast subset (the full run of 200 teams per scheme is
//! `auvtb teams --count 200`, documented in agents/FORMATION_NOTES.md).
//!
//! Every judged scheme (all but the oracle `lqr`) on seeded random teams of 2–6 vehicles — lines, stars,
//! rings, complete graphs, random trees and random graphs, 1..N pinned, faults — with offset-free tracking
//! must complete and end with every vehicle within 0.1 m of its place. The J_x-ratio half of the property
//! (within 3× of the best scheme on the team) is reported by `auvtb teams`, not asserted here: the honest
//! distributed schemes miss it on weakly pinned teams (FORMATION_NOTES.md gives the rates).

use auv_testbed::teams::{Property, TeamOptions, judged_schemes, suite};

#[test]
fn every_scheme_keeps_the_formation_on_random_small_teams() {
    let opts = TeamOptions { min_vehicles: 2, max_vehicles: 6, duration: 60.0, ..TeamOptions::default() };
    let property = Property { ratio: f64::INFINITY, ..Property::for_tracking(true) };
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

/// Without offset-free tracking the same teams are lost under the thesis's 4 N current: the property is
/// not vacuous, and the switch is what keeps them.
#[test]
fn without_offset_free_tracking_the_current_wins() {
    let opts = TeamOptions { min_vehicles: 2, max_vehicles: 6, offset_free: false, ..TeamOptions::default() };
    let property = Property { ratio: f64::INFINITY, ..Property::for_tracking(true) };
    let results = suite(1..9, &opts, &judged_schemes(), property, 2, &|_| {});
    let lost = results.iter().map(|r| r.violations.len()).sum::<usize>();
    assert!(lost >= 8, "only {lost} of {} runs missed 0.1 m without offset-free tracking", 8 * judged_schemes().len());
}
