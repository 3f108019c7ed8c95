//! The link-experiment scenario (configs/experiments/links-single-leader.toml: one pinned vehicle, shares
//! over the EvoLogics profile every 4 s) in process: the schemes that are meant to ride out slow, lossy
//! links do. Each check fails with the behaviour it guards against put back (see the comments).

use auv_agents::SchemeKind;
use auv_testbed::config::{Resolved, Scenario};

fn resolved(scheme: SchemeKind, set: &[(&str, &str)]) -> Resolved {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/experiments/links-single-leader.toml");
    let mut t: toml::Table = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    for (k, v) in set {
        auv_testbed::sweep::set_path(&mut t, k, auv_testbed::sweep::toml_value(v)).unwrap();
    }
    let text = toml::to_string(&t).unwrap();
    Scenario::parse(&text).and_then(|s| s.resolve(Some(scheme))).unwrap_or_else(|e| panic!("{e}"))
}

/// (J_x, largest final position error [m]).
fn run(scheme: SchemeKind, set: &[(&str, &str)]) -> (f64, f64) {
    let out = auv_testbed::runner::run(&resolved(scheme, set)).unwrap();
    assert!(out.failure.is_none(), "{scheme}: {:?}", out.failure);
    let j_x = out.metrics.as_ref().unwrap().j_x;
    (j_x, auv_testbed::teams::final_error(&out).unwrap())
}

/// Over EvoLogics with 4 s shares, the semi-decentralized and decentralized MPC and the decentralized game
/// end within 0.3 m of their places. mpc-semi needs the fading of plans older than its horizon: with the
/// last element held for ever (the behaviour before) it ended 22.8 m off.
#[test]
fn slow_shares_over_evologics_keep_the_formation() {
    for scheme in [SchemeKind::MpcSemi, SchemeKind::MpcDecentralized, SchemeKind::GameDecentralized] {
        let (j_x, fe) = run(scheme, &[]);
        println!("{scheme}: J_x {j_x:.2}, final error {fe:.3} m");
        assert!(fe <= 0.3, "{scheme}: final error {fe} m");
        assert!(j_x < 10.0, "{scheme}: J_x {j_x}");
    }
}

/// On ideal timing with shares every 2 s, mpc-semi stays within 1.5× of its every-step J_x (measured 2.77
/// against 2.20); holding stale plans gave 22.9 and a 5.4 m error.
#[test]
fn mpc_semi_degrades_gracefully_with_the_share_period() {
    let (fast, _) = run(SchemeKind::MpcSemi, &[("links.profile", "ideal"), ("links.share_period", "0.2")]);
    let (two, fe) = run(SchemeKind::MpcSemi, &[("links.profile", "ideal"), ("links.share_period", "2.0")]);
    println!("mpc-semi on ideal links: J_x {fast:.2} every step, {two:.2} every 2 s (final error {fe:.3} m)");
    assert!(two <= 1.5 * fast && fe <= 0.1, "J_x {two} vs {fast}, final error {fe}");
}
