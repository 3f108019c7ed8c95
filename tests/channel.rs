//! The acoustic channel as its own role, and config agreement, end to end: real `auvtb` processes over real
//! Zenoh sessions on loopback.

mod common;

use common::{Guard, bin, client_config, free_port, scratch, short_scenario};
use std::process::Command;

/// One multi-process run at a time (seven or eight processes on two cores).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// `auvtb channel` in a process of its own on a lossy acoustic profile: the plant (`--channel external`)
/// and five agents reproduce the in-process run byte for byte, and the link figures come from the one
/// engine the channel ran, equal to the in-process run's.
#[test]
fn a_separate_channel_process_reproduces_the_in_process_run_on_lossy_links() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let d = scratch("channel-process");
    let scenario = short_scenario(&d, 12.0);
    let scenario = scenario.to_str().unwrap();
    let port = free_port();
    let cfg = client_config(&d, port);
    let cfg = cfg.to_str().unwrap();
    let common = ["--config", scenario, "--scheme", "mpc-semi", "--links", "evologics-s2c-im"];
    let net = ["--zenoh", cfg, "--barrier-timeout", "60"];
    let mut guard = Guard(vec![common::router(port)]);
    guard.0.push(Command::new(bin()).arg("channel").args(common).args(net).spawn().unwrap());
    for id in 1..=5 {
        let id = id.to_string();
        guard.0.push(Command::new(bin()).args(["agent", "--id", &id]).args(common).args(net).spawn().unwrap());
    }
    let out = d.join("dist");
    let plant = Command::new(bin())
        .args(["plant", "--channel", "external", "--json", "--out", out.to_str().unwrap()])
        .args(common)
        .args(net)
        .output()
        .unwrap();
    assert!(plant.status.success(), "plant failed: {}", String::from_utf8_lossy(&plant.stderr));
    let m: serde_json::Value = serde_json::from_slice(&plant.stdout).unwrap();
    assert_eq!(m["network"]["missing_summaries"], 0, "{}", m["network"]);
    assert_eq!(m["network"]["silent_steps"], 0, "{}", m["network"]);
    let direct = d.join("direct");
    let run = Command::new(bin())
        .args(["run", "--in-process-direct", "--json", "--out", direct.to_str().unwrap()])
        .args(common)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let md: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let read = |p: &std::path::Path| std::fs::read(p.join("trajectories.csv")).unwrap();
    assert_eq!(
        read(&out),
        read(&direct),
        "the distributed run with the channel process differs from the in-process run"
    );
    // The lossy profile dropped something, and both runs' engines agree on every count.
    let totals = &m["links"]["totals"];
    assert!(totals["delivered"].as_u64().unwrap() > 0, "{totals}");
    assert!(totals["offered"].as_u64().unwrap() > totals["delivered"].as_u64().unwrap(), "nothing lost: {totals}");
    assert_eq!(totals, &md["links"]["totals"], "link totals differ from the in-process run");
    assert_eq!(m["links"]["links"], md["links"]["links"], "per-link figures differ from the in-process run");
}

/// Config agreement: an agent started with another seed, and one with another scenario file, are named by
/// the plant with what differs, and the plant does not start the run.
#[test]
fn units_that_disagree_with_the_plant_are_named_and_the_run_does_not_start() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let d = scratch("disagree");
    let scenario = short_scenario(&d, 3.0);
    let scenario = scenario.to_str().unwrap();
    let other = d.join("other.toml");
    let text = std::fs::read_to_string(scenario).unwrap();
    let changed = text.replace("[vehicle]", "[vehicle]\nmass = [201.0, 250.0, 80.0]");
    assert_ne!(changed, text, "the scenario has no [vehicle] table to change");
    std::fs::write(&other, changed.replace("mass = [200.0, 250.0, 80.0]\n", "")).unwrap();
    let port = free_port();
    let cfg = client_config(&d, port);
    let cfg = cfg.to_str().unwrap();
    let mut guard = Guard(vec![common::router(port)]);
    for id in 1..=5 {
        let id_s = id.to_string();
        let mut a = vec!["agent", "--id", &id_s, "--zenoh", cfg, "--scheme", "mpc-semi", "--startup-timeout", "60"];
        match id {
            3 => a.extend(["--config", scenario, "--seed", "7"]),
            5 => a.extend(["--config", other.to_str().unwrap()]),
            _ => a.extend(["--config", scenario]),
        }
        guard.0.push(Command::new(bin()).args(&a).spawn().unwrap());
    }
    let plant = Command::new(bin())
        .args(["plant", "--config", scenario, "--scheme", "mpc-semi", "--zenoh", cfg, "--json"])
        .args(["--startup-timeout", "30", "--out", d.join("o").to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&plant.stderr);
    assert!(!plant.status.success(), "the plant ran with units that disagree: {err}");
    assert!(err.contains("agent 3 differs on seed (7 vs the plant's 1)"), "{err}");
    assert!(err.contains("agent 5 differs on scenario config"), "{err}");
    for agreeing in ["agent 1 ", "agent 2 ", "agent 4 ", "channel 0 "] {
        assert!(!err.contains(agreeing), "{agreeing} agrees but was named: {err}");
    }
    assert_eq!(err.trim().lines().count(), 1, "not one line: {err}");
}

/// `auvtb agent --modem evologics://…`: five agents whose shares go through the EvoLogics S2C protocol
/// simulator (one simulated modem each, over TCP) instead of the channel role. The emulated links carry
/// nothing, every agent received its neighbours' frames through its modem, the simulator saw every step's
/// broadcast from every agent, and the control used them: no neighbour-step went without a share, and the
/// run's J_x is that of the same scenario on ideal links (in process) within 2 % (measured: MARGIN below).
#[test]
fn agents_with_modems_share_through_the_evologics_protocol() {
    use auv_modem::evologics::sim::{Sim, SimConfig};
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let d = scratch("modem");
    let seconds = 3.0;
    let steps = 15u64;
    let scenario = short_scenario(&d, seconds);
    let scenario = scenario.to_str().unwrap();
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().unwrap();
    let sim = rt.block_on(Sim::start(SimConfig::default())).unwrap();
    let port = free_port();
    let cfg = client_config(&d, port);
    let cfg = cfg.to_str().unwrap();
    let guard = Guard(vec![common::router(port)]);
    let mut agents = Vec::new();
    for id in 1..=5u8 {
        let url = format!("evologics://{}", sim.endpoint_for(id).unwrap().socket_addr());
        let id = id.to_string();
        let a = ["agent", "--id", &id, "--config", scenario, "--scheme", "mpc-semi", "--zenoh", cfg, "--modem", &url];
        agents.push(
            Command::new(bin())
                .args(a)
                .args(["--barrier-timeout", "60"])
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap(),
        );
    }
    // Real time: a frame takes the simulator's 20 ms, a step 200 ms, so each step's frames are in before the
    // next step (lockstep would run the 15 steps faster than the frames travel).
    let plant = Command::new(bin())
        .args(["plant", "--realtime", "--config", scenario, "--scheme", "mpc-semi", "--zenoh", cfg, "--json"])
        .args(["--out", d.join("o").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(plant.status.success(), "plant failed: {}", String::from_utf8_lossy(&plant.stderr));
    let m: serde_json::Value = serde_json::from_slice(&plant.stdout).unwrap();
    assert_eq!(m["network"]["missing_summaries"], 0, "{}", m["network"]);
    assert_eq!(m["links"]["totals"]["offered"], 0, "the emulated channel carried shares: {}", m["links"]["totals"]);
    assert_eq!(m["stats"]["absent_neighbour_steps"], 0, "neighbour-steps without a share: {}", m["stats"]);
    let ideal = Command::new(bin())
        .args(["run", "--in-process-direct", "--json", "--config", scenario, "--scheme", "mpc-semi"])
        .args(["--out", d.join("ideal").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(ideal.status.success(), "{}", String::from_utf8_lossy(&ideal.stderr));
    let ideal: serde_json::Value = serde_json::from_slice(&ideal.stdout).unwrap();
    let (jx, jx_ideal) = (m["metrics"]["j_x"].as_f64().unwrap(), ideal["metrics"]["j_x"].as_f64().unwrap());
    const MARGIN: f64 = 0.02;
    assert!(
        (jx - jx_ideal).abs() <= MARGIN * jx_ideal,
        "J_x {jx} through the modems vs {jx_ideal} on ideal links: more than {MARGIN} apart"
    );
    for (i, a) in agents.into_iter().enumerate() {
        let out = a.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "agent {}: {err}", i + 1);
        let line =
            err.lines().find(|l| l.contains("modem evologics://")).unwrap_or_else(|| panic!("agent {}: {err}", i + 1));
        let count = |what: &str| -> u64 {
            let at = line.find(what).unwrap_or_else(|| panic!("{line}"));
            line[..at].trim_end().rsplit([' ', '(']).next().unwrap().parse().unwrap()
        };
        assert_eq!(count("share frames sent"), steps, "{line}");
        // Its four neighbours' frames of (nearly) every step came in through the modem.
        assert!(count("received") >= 4 * (steps - 3), "{line}");
        assert_eq!(count("failed"), 0, "{line}");
    }
    let s = sim.stats();
    assert!(s.sends >= 5 * (steps - 1), "{s:?}");
    assert!(s.deliveries >= 4 * (s.sends - 5), "{s:?}");
    // The router is killed here, by the guard: `drain` would hand its `Child` out, and dropping a `Child`
    // does not end the process (a leaked router holds the test's stdout open, and CI's pipe with it).
    drop(guard);
}
