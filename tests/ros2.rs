//! ROS 2 over rmw_zenoh (docs/ros2.md), checked from outside by Python clients that know nothing of the
//! testbed's code: eclipse-zenoh for the transport, `rosbags` for CDR and the RIHS01 type hashes.

mod common;

use common::{Guard, bin, client_config, free_port, scratch, short_scenario};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// One run at a time: each starts several processes, and the real-time one must keep its ticks.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn have_python() -> bool {
    let ok = Command::new("python3").args(["-c", "import zenoh, cbor2, rosbags"]).status().is_ok_and(|s| s.success());
    if !ok {
        common::missing_prerequisite(
            "python3 with eclipse-zenoh, cbor2 and rosbags not found",
            "pip install eclipse-zenoh cbor2 rosbags",
        );
    }
    ok
}

/// Starts a Python script and waits for its "ready" line (its subscriptions and tokens are declared).
fn python_ready(script: &Path, args: &[&str]) -> Child {
    let mut child =
        Command::new("python3").arg(script).args(args).stdout(Stdio::piped()).stderr(Stdio::inherit()).spawn().unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.as_mut().unwrap()).read_line(&mut line).unwrap();
    assert_eq!(line.trim(), "ready", "{} did not get ready", script.display());
    child
}

/// The largest horizontal distance of `vehicle` from its place x_i^*(k) at t ≥ `from` (trajectories.csv).
fn max_error_after(csv: &Path, vehicle: u64, from: f64) -> f64 {
    let text = common::read(csv);
    let mut lines = text.lines();
    let cols: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at = |name: &str| cols.iter().position(|c| *c == name).unwrap();
    let (t, v, px, py, rx, ry) = (at("t"), at("vehicle"), at("px"), at("py"), at("px_ref"), at("py_ref"));
    let mut worst: f64 = 0.0;
    for l in lines {
        let f: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        if f[v] as u64 == vehicle && f[t] >= from - 1e-9 {
            worst = worst.max((f[px] - f[rx]).hypot(f[py] - f[ry]));
        }
    }
    worst
}

/// A deployment of separate processes on loopback: a router now, five agents on [`Deployment::agents`],
/// the plant (`auvtb plant --realtime --ros2 …`) on [`Deployment::plant`]; every process ends with it.
struct Deployment {
    dir: PathBuf,
    scenario: String,
    cfg: String,
    endpoint: String,
    guard: Guard,
}

impl Deployment {
    fn new(name: &str, seconds: f64) -> Self {
        let dir = scratch(name);
        let scenario = short_scenario(&dir, seconds).to_str().unwrap().to_string();
        let port = free_port();
        let cfg = client_config(&dir, port).to_str().unwrap().to_string();
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let guard = Guard(vec![common::router_at(&endpoint)]);
        Self { dir, scenario, cfg, endpoint, guard }
    }

    fn agents(&mut self) {
        for id in 1..=5 {
            let id = id.to_string();
            let a =
                ["agent", "--id", &id, "--config", &self.scenario, "--zenoh", &self.cfg, "--barrier-timeout", "0.1"];
            self.guard.0.push(Command::new(bin()).args(a).spawn().unwrap());
        }
    }

    /// The real-time plant with `extra` flags; its metrics.json (it must succeed) and its output folder.
    fn plant(&self, extra: &[&str]) -> (serde_json::Value, PathBuf) {
        let out_dir = self.dir.join("o");
        let plant = Command::new(bin())
            .args(["plant", "--realtime", "--ros2", "--config", &self.scenario, "--zenoh", &self.cfg, "--json"])
            .args(extra)
            .args(["--out", out_dir.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(plant.status.success(), "{}", String::from_utf8_lossy(&plant.stderr));
        (serde_json::from_slice(&plant.stdout).unwrap(), out_dir)
    }
}

/// The done-when check of the topics: router, five agents and `auvtb plant --realtime --ros2` as separate
/// processes; the Python client decodes every message of every vehicle at every step, verifies each key's
/// RIHS01 hash against rosbags' own, finds the node's and every publisher's token in rmw_zenoh's grammar
/// and the 33-byte attachment on every sample, and compares each odometry with the CBOR ground truth of
/// its step (the NED → ENU map).
#[test]
fn a_real_time_deployment_is_visible_to_an_independent_ros2_client() {
    if !have_python() {
        return;
    }
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut dep = Deployment::new("ros2-topics", 3.0);
    let script = common::repo().join("tests/interop/ros2_check.py");
    let check = python_ready(&script, &[&dep.endpoint, "0", "t1", "5", "15", "0.2", "120"]);
    dep.agents();
    let (m, _) = dep.plant(&[]);
    let out = check.wait_with_output().unwrap();
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("ros2_check prints JSON");
    assert_eq!(report["error_count"], 0, "{report}");
    // 5 vehicles × 5 topics + /clock, each once per step of the 15; nothing missing.
    assert_eq!(report["missing_steps"], serde_json::json!({}), "{report}");
    assert_eq!(report["per_topic"].as_object().unwrap().len(), 26, "{report}");
    assert_eq!(report["samples"], 26 * 15, "{report}");
    assert_eq!(report["publisher_tokens"], 26, "{report}");
    assert_eq!(report["node_tokens"], 1, "{report}");
    assert_eq!(report["bad_tokens"], serde_json::json!([]), "{report}");
    assert_eq!(report["unannounced"], serde_json::json!([]), "{report}");
    assert_eq!(report["hashes"].as_object().unwrap().len(), 5, "{report}");
    for (ty, h) in report["hashes"].as_object().unwrap() {
        assert_eq!(h["key"], h["rosbags"], "{ty}");
    }
    assert_eq!(report["truth_steps"], 15, "{report}");
    assert!(report["max_frame_error"].as_f64().unwrap() == 0.0, "{report}");
    assert_eq!(report["node_gone"], true, "the plant's node token outlived the run: {report}");
    assert_eq!(m["network"]["ros2"]["published"], 26 * 15, "{}", m["network"]);
}

/// An embedded run whose vehicle `vehicle` is driven by `script` from outside; returns metrics.json and
/// the run's folder.
fn run_with_outsider(
    name: &str,
    seconds: f64,
    script: &str,
    args: &[&str],
    extra: &[&str],
) -> (serde_json::Value, PathBuf) {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let d = scratch(name);
    let scenario = short_scenario(&d, seconds);
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let out_dir = d.join("o");
    let run = Command::new(bin())
        .args(["run", "--ros2", "--ros2-listen", &endpoint, "--config", scenario.to_str().unwrap(), "--json"])
        .args(["--out", out_dir.to_str().unwrap()])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The script connects once the run's router listens (it retries for 30 s); the plant waits for its
    // publisher's token before the first step.
    let mut args: Vec<&str> = args.to_vec();
    args.insert(0, &endpoint);
    let outsider = python_ready(&common::repo().join(script), &args);
    let _guard = Guard(vec![outsider]);
    let out = common::wait_for(run, std::time::Duration::from_secs(300)).expect("the run did not end in 300 s");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    (serde_json::from_slice(&out.stdout).unwrap(), out_dir)
}

/// The README's example: a 43-line Python node (eclipse-zenoh + rosbags' CDR) holds AUV 3 in its place of
/// the thesis's formation, in lockstep: every step's command is its own, and from t = 10 s the vehicle
/// stays within 0.3 m of x_3^*(k).
#[test]
fn the_readme_example_holds_its_vehicle_in_the_formation_from_outside() {
    if !have_python() {
        return;
    }
    let (m, dir) = run_with_outsider(
        "ros2-hold",
        20.0,
        "examples/ros2/hold_vehicle.py",
        &["t1", "3"],
        &["--external-controller", "3"],
    );
    let ros = &m["network"]["ros2"];
    assert_eq!(ros["external_commands"], 100, "{ros}");
    assert_eq!(ros["external_held"], 0, "{ros}");
    assert_eq!(ros["external_fallback"], 0, "{ros}");
    let worst = max_error_after(&dir.join("trajectories.csv"), 3, 10.0);
    assert!(worst < 0.3, "AUV 3 strayed {worst:.3} m from its place after t = 10 s");
    assert_eq!(m["status"], "completed", "{}", m["status"]);
}

/// The same controller in real time: a deployment of separate processes (router, five agents,
/// `auvtb plant --realtime --ros2 --external-controller 3`), the plant ticking on the wall clock. The
/// controller answers inside each 0.2 s tick, so (nearly) every step's command is its own and AUV 3 keeps
/// its place.
#[test]
fn the_external_controller_keeps_up_in_real_time() {
    if !have_python() {
        return;
    }
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut dep = Deployment::new("ros2-realtime-outside", 16.0);
    let controller = python_ready(&common::repo().join("examples/ros2/hold_vehicle.py"), &[&dep.endpoint, "t1", "3"]);
    dep.guard.0.push(controller);
    dep.agents();
    let (m, out_dir) = dep.plant(&["--external-controller", "3"]);
    let ros = &m["network"]["ros2"];
    // Every tick's command is counted once, as the controller's own, its last one held, or the unit's.
    let counted = ["external_commands", "external_held", "external_fallback"].map(|k| ros[k].as_u64().unwrap());
    assert_eq!(counted.iter().sum::<u64>(), 80, "{ros}");
    // Commands really arrive within their tick: at most one tick in ten missed (as for the testbed's own
    // units in real time, tests/distributed.rs). A miss holds the last command or, before the first one
    // (a loaded machine's first ticks), falls back to the unit's.
    assert!(counted[0] >= 72, "the controller missed {} of 80 ticks: {ros}", 80 - counted[0]);
    let worst = max_error_after(&out_dir.join("trajectories.csv"), 3, 10.0);
    assert!(worst < 0.3, "AUV 3 strayed {worst:.3} m from its place after t = 10 s");
}

/// A controller that sends bad input and then falls silent: each bad sample is counted under its cause
/// and never applied; the silent controller's last command is held for the validity (5 steps), then its
/// vehicle's own unit takes over, and the run ends with the vehicle back in its place.
#[test]
fn bad_input_from_outside_is_counted_and_a_silent_controller_is_replaced() {
    if !have_python() {
        return;
    }
    let stop = 20u64;
    let (m, dir) = run_with_outsider(
        "ros2-outsider",
        20.0,
        "tests/interop/ros2_outsider.py",
        &["t1", "2", &stop.to_string()],
        &["--external-controller", "2"],
    );
    let ros = &m["network"]["ros2"];
    assert_eq!(ros["external_commands"], stop, "{ros}");
    assert_eq!(ros["rejected_malformed"], 1, "{ros}");
    assert_eq!(ros["rejected_type"], 1, "{ros}");
    assert_eq!(ros["rejected_vehicle"], 1, "{ros}");
    assert_eq!(ros["rejected_value"], 1, "{ros}");
    assert_eq!(ros["external_held"], 5, "{ros}");
    assert_eq!(ros["external_fallback"], 100 - stop - 5, "{ros}");
    let worst = max_error_after(&dir.join("trajectories.csv"), 2, 15.0);
    assert!(worst < 0.5, "AUV 2 strayed {worst:.3} m after its unit took over");
}

/// Bad flags name the problem.
#[test]
fn ros2_flags_are_checked() {
    let out = Command::new(bin()).args(["run", "--ros2", "--ros-domain", "300"]).output().unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("domain ids are 0..=232"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = Command::new(bin())
        .args(["run", "--ros2", "--external-controller", "9", "--ros2-listen", "tcp/127.0.0.1:1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--external-controller 9"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = Command::new(bin()).args(["run", "--external-controller", "2"]).output().unwrap();
    assert!(!out.status.success(), "--external-controller without --ros2 must be refused");
}
