//! The link-experiment scenario (configs/experiments/links-single-leader.toml: one pinned vehicle, shares
//! over the EvoLogics profile every 4 s) in process: the schemes that are meant to ride out slow, lossy
//! links do. Each check fails with the behaviour it guards against put back (see the comments).

mod common;

use auv_agents::SchemeKind;
use auv_testbed::config::{Resolved, Scenario};

fn resolved(scheme: SchemeKind, set: &[(&str, &str)]) -> Resolved {
    let mut t: toml::Table =
        toml::from_str(&common::read_repo("configs/experiments/links-single-leader.toml")).unwrap();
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

/// Over the WHOI Micro-Modem (32 B, 5 s TDMA slots) and the Water Linked M64 (8 B, 1 s slots) at their
/// documented share period, once per own slot, every distributed scheme keeps the formation. Offered every
/// 4 s instead (the EvoLogics period, WHOI's queue holding shares for most of a 25 s cycle) none did on
/// WHOI, and on the M64 nothing fitted before the 8-byte compact frame (J_x 157, 14.9 m off).
#[test]
fn tdma_modems_at_their_documented_period_keep_the_formation() {
    use SchemeKind::*;
    for profile in ["whoi-umodem-fsk", "wl-m64"] {
        for scheme in [LqrDistributed, MpcSemi, MpcDecentralized, GameSemi, GameDecentralized] {
            let r = resolved(scheme, &[("links.profile", profile)]);
            assert_eq!(r.links.schedule(), auv_testbed::links::ShareSchedule::Slots);
            let out = auv_testbed::runner::run(&r).unwrap();
            assert!(out.failure.is_none(), "{scheme}: {:?}", out.failure);
            let fe = auv_testbed::teams::final_error(&out).unwrap();
            let j_x = out.metrics.as_ref().unwrap().j_x;
            println!("{profile} {scheme}: J_x {j_x:.2}, final error {fe:.3} m");
            assert!(fe <= 0.3, "{profile} {scheme}: final error {fe} m");
            assert!(j_x < 20.0, "{profile} {scheme}: J_x {j_x}");
        }
    }
}

/// The centralized schemes over every modem profile stay within 1 m (measured ≤ 0.49 m): a vehicle uses the
/// vessel's command while it is fresh and otherwise tracks its own lane (`runner::SafeLaw`). With the
/// mission's feed-forward u^* as the safe law (the law before) the team drifted 31.8 m off in 40 s; with the
/// commands held for twice the 4 s command period (the default before) it ended 30–75 m off on EvoLogics.
#[test]
fn centralized_schemes_fall_back_to_their_lanes_between_commands() {
    use SchemeKind::*;
    for profile in ["evologics-s2c-im", "whoi-umodem-fsk", "wl-m64"] {
        for scheme in [MpcCentralized, GameCentralized, GameCooperative] {
            let (j_x, fe) = run(scheme, &[("links.profile", profile)]);
            println!("{profile} {scheme}: J_x {j_x:.2}, final error {fe:.3} m");
            assert!(fe <= 1.0 && j_x < 5.0, "{profile} {scheme}: J_x {j_x}, final error {fe} m");
        }
    }
}

/// On ideal timing with 20 % loss the vessel's commands arrive one step after they were computed, and a
/// vehicle uses them (default validity: one step): mpc-centralized keeps the formation on its own design,
/// not on the safe law. With the validity counted the other way (age < validity) no command was ever used,
/// and the run was the lane tracker's, J_x equal to `lqr`'s to the last digit.
#[test]
fn vessel_commands_one_step_late_are_used() {
    let profile = common::scratch("ideal-lossy").join("ideal-lossy.toml");
    let ideal = include_str!("../configs/links/ideal.toml");
    std::fs::write(&profile, format!("{ideal}\n[loss]\nbernoulli = 0.2\n")).unwrap();
    let path = format!("{:?}", profile.to_str().unwrap());
    let set = [("links.profile", path.as_str())];
    let (j_x, fe) = run(SchemeKind::MpcCentralized, &set);
    let (lanes, _) = run(SchemeKind::Lqr, &set);
    println!("mpc-centralized J_x {j_x:.4} ({fe:.3} m), lqr {lanes:.4}");
    assert!(fe <= 0.3 && (j_x - lanes).abs() > 0.05, "J_x {j_x} vs the lanes' {lanes}, final error {fe} m");
}

/// Event-triggered sharing on ideal links with shares every step: a 0.05 m threshold puts at most a fifth
/// of the bytes on air (measured 9–11 %) for a J_x within 10 % of a share every step (measured +0–4 %).
/// A trigger that fired on every turn would put all of them on air; one that never fired after the first
/// share would lose the formation.
#[test]
fn event_triggered_sharing_saves_airtime_not_formation() {
    use SchemeKind::*;
    let every = [("links.profile", "ideal"), ("links.share_period", "0.2")];
    for scheme in [MpcSemi, GameDecentralized] {
        let bytes = |set: &[(&str, &str)]| {
            let out = auv_testbed::runner::run(&resolved(scheme, set)).unwrap();
            let fe = auv_testbed::teams::final_error(&out).unwrap();
            (out.metrics.unwrap().j_x, out.links.unwrap().totals.bytes_on_air, fe)
        };
        let (j0, b0, _) = bytes(&every);
        let triggered = [every[0], every[1], ("links.trigger.threshold", "0.05"), ("links.trigger.heartbeat", "4.0")];
        let (j1, b1, fe) = bytes(&triggered);
        println!("{scheme}: J_x {j0:.3} → {j1:.3}, bytes {b0} → {b1}, final error {fe:.3} m");
        assert!(b1 * 5 <= b0, "{scheme}: {b1} of {b0} bytes");
        assert!(j1 <= 1.1 * j0 && fe <= 0.1, "{scheme}: J_x {j1} vs {j0}, final error {fe}");
    }
}
