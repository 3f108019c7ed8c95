//! Hardware in the loop on vcan: the whole team over the embedded Zenoh router, in real time, with every
//! vehicle's thrust commands going through its bridge onto its own CAN bus (`vcan<id>`) to simulated VESC
//! ECUs and the plant integrating the thrust the ECUs report.
//!
//! Ignored by a plain `cargo test` (reported as ignored, never as passed); `tests/vcan/run-in-qemu.sh` boots
//! a kernel with vcan and runs them with `--include-ignored` and `AUVTB_VCAN` set, vcan1..vcan5 up. `AUVTB_BIN` and `AUVTB_REPO` point at the
//! binary and the configs where the build tree is not available (inside the QEMU guest).

mod common;

use common::{bin_or_env as bin, repo_or_env as repo, scratch};
use std::process::Command;

fn ready() -> bool {
    assert!(
        std::env::var_os("AUVTB_VCAN").is_some(),
        "the HIL tests need vcan1..vcan5: run tests/vcan/run-in-qemu.sh, or set AUVTB_VCAN=1 with them up"
    );
    let missing: Vec<String> = (1..=5)
        .map(|i| format!("vcan{i}"))
        .filter(|i| !std::path::Path::new("/sys/class/net").join(i).exists())
        .collect();
    assert!(missing.is_empty(), "AUVTB_VCAN is set but {missing:?} do not exist");
    true
}

fn run(args: &[&str]) -> serde_json::Value {
    let out = Command::new(bin()).args(args).arg("--json").output().expect("auvtb runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "auvtb {args:?} failed: {err}");
    if !err.trim().is_empty() {
        println!("auvtb {args:?} stderr:\n{err}");
    }
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("metrics JSON: {e}"))
}

fn num(v: &serde_json::Value, path: &[&str]) -> f64 {
    let mut x = v;
    for p in path {
        x = &x[*p];
    }
    x.as_f64().unwrap_or_else(|| panic!("{path:?} is not a number: {x}"))
}

/// A Zenoh subscriber, in a thread of its own, on a run's ROS 2 wrench topics (`--ros2`): it connects
/// (retrying while the run's router comes up) and keeps every sample until [`RosWrenches::finish`].
struct RosWrenches {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: std::thread::JoinHandle<Vec<(String, Vec<u8>)>>,
}

impl RosWrenches {
    fn start(endpoint: &str, expr: &str) -> Self {
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (endpoint, expr, flag) = (endpoint.to_string(), expr.to_string(), stop.clone());
        let thread = std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().unwrap();
            rt.block_on(async move {
                let mut cfg = zenoh::Config::default();
                cfg.insert_json5("mode", "\"client\"").unwrap();
                cfg.insert_json5("connect/endpoints", &format!("[\"{endpoint}\"]")).unwrap();
                cfg.insert_json5("connect/timeout_ms", "{ client: 60000 }").unwrap();
                cfg.insert_json5("scouting/multicast/enabled", "false").unwrap();
                let session = zenoh::open(cfg).await.expect("a session to the HIL run's router");
                let sub = session.declare_subscriber(expr).await.unwrap();
                let mut got = Vec::new();
                while !flag.load(std::sync::atomic::Ordering::SeqCst) {
                    if let Ok(Ok(s)) =
                        tokio::time::timeout(std::time::Duration::from_millis(100), sub.recv_async()).await
                    {
                        got.push((s.key_expr().as_str().to_string(), s.payload().to_bytes().into_owned()));
                    }
                }
                let _ = session.close().await;
                got
            })
        });
        Self { stop, thread }
    }

    fn finish(self) -> Collected {
        self.stop.store(true, std::sync::atomic::Ordering::SeqCst);
        Collected(self.thread.join().expect("the ROS 2 subscriber thread"))
    }
}

/// The samples a [`RosWrenches`] kept: (key, CDR payload).
struct Collected(Vec<(String, Vec<u8>)>);

impl Collected {
    /// The medians of achieved ÷ commanded surge force, steps with |commanded| ≥ 20 N, before t_f − 1 s and
    /// from t_f + 1 s on.
    fn surge_ratios(&self, t_f: f64) -> (f64, f64) {
        use auv_testbed::runtime::net::ros2::msgs::WrenchStamped;
        let mut commanded = std::collections::BTreeMap::new();
        let mut achieved = std::collections::BTreeMap::new();
        for (key, bytes) in &self.0 {
            let w = WrenchStamped::decode(bytes).unwrap_or_else(|e| panic!("{key}: {e}"));
            let at = (w.header.stamp.secs() * 1000.0).round() as i64;
            if key.contains("/wrench/achieved/") {
                achieved.insert(at, w.force[0]);
            } else {
                commanded.insert(at, w.force[0]);
            }
        }
        assert!(achieved.len() > 50, "only {} achieved wrenches received", achieved.len());
        let median = |mut v: Vec<f64>| {
            assert!(!v.is_empty(), "no samples in a window");
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let ratios = |keep: &dyn Fn(f64) -> bool| {
            achieved
                .iter()
                .filter_map(|(at, a)| commanded.get(at).map(|c| (*at as f64 / 1000.0, a, c)))
                .filter(|(t, _, c)| keep(*t) && c.abs() >= 20.0)
                .map(|(_, a, c)| a / c)
                .collect::<Vec<f64>>()
        };
        (median(ratios(&|t| t < t_f - 1.0)), median(ratios(&|t| t >= t_f + 1.0)))
    }
}

/// What a HIL run's recording (`run.mcap` of its `--out`) says of its buses: every vehicle's CAN frames as
/// its bridge's socket saw them (`bridge/<i>/can`), and the plant's clock, which maps the frames' wall-clock
/// times to simulation time.
struct Recorded {
    /// Per vehicle, its frames in the order the bridge saw them.
    frames: std::collections::BTreeMap<u16, Vec<auv_bridge::msg::CanFrameRecord>>,
    /// Frames the bridges could not fit into their messages.
    lost: u64,
    /// Per vehicle, the bytes of its `bridge/<i>/can` messages.
    bytes: std::collections::BTreeMap<u16, usize>,
    /// (wall clock [ns] when the recorder received clock k, t_k [s]), in step order.
    clock: Vec<(u64, f64)>,
}

impl Recorded {
    fn read(out: &std::path::Path) -> Recorded {
        use auv_plant::wire::keys::{self, Key};
        let rec = auv_testbed::record::replay::read_file(&out.join("run.mcap")).expect("the run's recording");
        let team = auv_plant::wire::TeamId::new(&rec.scenario.team).unwrap();
        let mut frames: std::collections::BTreeMap<u16, Vec<_>> = Default::default();
        let (mut lost, mut clock, mut bytes) = (0, Vec::new(), std::collections::BTreeMap::new());
        for m in &rec.messages {
            match Key::parse(&team, &m.topic) {
                Ok(Key::Can(id)) => {
                    let (_, msg) =
                        auv_plant::wire::decode::<auv_bridge::msg::CanFramesMsg>(&m.data, &team, Some(id.get()))
                            .unwrap_or_else(|e| panic!("{}: {e}", m.topic));
                    assert_eq!(msg.id, id.get());
                    lost += msg.lost;
                    *bytes.entry(id.get()).or_default() += m.data.len();
                    frames.entry(id.get()).or_default().extend(msg.frames);
                }
                Ok(Key::Clock) => clock.push((m.publish_time, m.log_time as f64 * 1e-9)),
                _ => {}
            }
        }
        assert_eq!(rec.counts().get(keys::clock(&team).as_str()).copied(), Some(clock.len() as u64));
        clock.sort_by(|a, b| a.1.total_cmp(&b.1));
        assert!(clock.len() > 100, "{} clock messages in the recording", clock.len());
        Recorded { frames, lost, bytes, clock }
    }

    /// Simulation time at wall-clock time `t_us`: linear between the clock messages around it; `None` before
    /// the first step or after the last.
    fn sim_of(&self, t_us: u64) -> Option<f64> {
        let w = t_us * 1000;
        let i = self.clock.partition_point(|c| c.0 <= w);
        let (a, b) = (self.clock.get(i.checked_sub(1)?)?, self.clock.get(i)?);
        if b.0 <= a.0 {
            return Some(a.1);
        }
        Some(a.1 + (b.1 - a.1) * (w - a.0) as f64 / (b.0 - a.0) as f64)
    }

    /// Vehicle `id`'s frames as (wall µs, frame).
    fn of(&self, id: u16) -> Vec<(u64, auv_bridge::codec::Frame)> {
        self.frames.get(&id).map_or_else(Vec::new, |f| f.iter().map(|r| (r.t_us, r.frame())).collect())
    }
}

/// The chapter-3 thesis scenario with the `lqr` baseline, HIL against simulated actuators: the run
/// completes, the thrust reports cover almost every tick, the formation settles within the spec, and J_x
/// stays close to the simulated actuators' (the ECUs' 0.1 s thrust lag and the 20 ms bridge period make the
/// HIL thrust lag the command by about half a sample, which costs a little tracking). Every vehicle's
/// candump log holds command and status frames in the format canplayer reads.
#[test]
#[ignore = "needs vcan1..vcan5: tests/vcan/run-in-qemu.sh runs it (cargo test -- --include-ignored with AUVTB_VCAN=1)"]
fn hil_thesis_scenario_matches_simulated_actuators() {
    if !ready() {
        return;
    }
    let cfg = repo().join("configs/thesis/ch3-nominal.toml");
    let cfg = cfg.to_str().unwrap();
    let d = scratch("nominal");
    let sim = run(&["run", "--config", cfg, "--in-process-direct", "--out", d.join("sim").to_str().unwrap()]);
    let logs = d.join("can");
    let hil = run(&[
        "run",
        "--config",
        cfg,
        "--hil",
        "vcan{id}",
        "--can-log",
        logs.to_str().unwrap(),
        "--out",
        d.join("hil").to_str().unwrap(),
    ]);
    assert_eq!(hil["status"], "completed", "{hil}");
    let (jx_sim, jx_hil) = (num(&sim, &["metrics", "j_x"]), num(&hil, &["metrics", "j_x"]));
    let (js_sim, js_hil) = (num(&sim, &["metrics", "j_x_s"]), num(&hil, &["metrics", "j_x_s"]));
    let steps = num(&hil, &["stats", "steps"]);
    let missing = num(&hil, &["network", "thrust_missing"]);
    let reports = num(&hil, &["network", "thrust_reports"]);
    println!(
        "HIL vs simulated actuators: J_x {jx_hil:.3} vs {jx_sim:.3} ({:+.1} %), J_x^s {js_hil:.3} vs {js_sim:.3}; \
         thrust reports {reports} ({:.1} per vehicle tick), ticks without a report {missing}, deadline misses {}, overruns {}",
        (jx_hil / jx_sim - 1.0) * 100.0,
        reports / (5.0 * steps),
        hil["network"]["deadline_misses"],
        hil["network"]["overruns"],
    );
    assert!(missing <= 0.05 * 5.0 * steps, "{missing} vehicle ticks without thrust reports");
    assert!(js_hil <= 0.2, "HIL J_x^s {js_hil} outside the spec");
    assert!(jx_hil <= 1.5 * jx_sim && jx_hil >= 0.67 * jx_sim, "HIL J_x {jx_hil} far from simulated {jx_sim}");
    for v in hil["hil"].as_array().expect("hil section") {
        assert!(v["commands_accepted"].as_u64().unwrap() > 0, "{v}");
        assert_eq!(v["rejected"].as_u64(), Some(0), "{v}");
    }
    let recorded = Recorded::read(&d.join("hil"));
    assert_eq!(recorded.lost, 0, "frames the bridges could not publish");
    let mcap = d.join("hil").join("run.mcap");
    let export =
        Command::new(bin()).args(["replay", mcap.to_str().unwrap(), "--candump"]).arg(d.join("exported")).output();
    let export = export.expect("auvtb replay runs");
    assert!(export.status.success(), "replay --candump: {}", String::from_utf8_lossy(&export.stderr));
    println!("{}", String::from_utf8_lossy(&export.stdout).trim());
    for id in 1..=5u16 {
        let text = std::fs::read_to_string(logs.join(format!("vcan{id}.log"))).expect("candump log");
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines.len() > 1000, "vcan{id}: {} frames", lines.len());
        assert!(lines.iter().all(|l| auv_bridge::codec::parse_candump_line(l).is_ok()), "vcan{id}: unparsable line");
        assert!(
            lines.iter().any(|l| l.contains(" vcan") && l.contains("00000101#")),
            "vcan{id}: no SET_CURRENT to node 1"
        );
        // The recording's frames of this vehicle are the bridge socket's lines of the log (which also holds
        // the ECUs' socket's), same times and bytes: the log written by the bus, the recording by the
        // bridge over Zenoh. (In the order the bridge handled them: a received frame's time is the kernel's
        // receive stamp, so it can be earlier than that of a frame the bridge sent just before reading it.)
        let mut logged: std::collections::HashMap<(u64, String), usize> = Default::default();
        for (t, _, f) in lines.iter().map(|l| auv_bridge::codec::parse_candump_line(l).unwrap()) {
            *logged.entry((t, format!("{f:?}"))).or_default() += 1;
        }
        let mine = recorded.of(id);
        assert!(mine.len() > 1000, "vcan{id}: {} frames in the recording", mine.len());
        for (t, f) in &mine {
            let n = logged.get_mut(&(*t, format!("{f:?}"))).unwrap_or_else(|| {
                panic!("vcan{id}: the recording has ({t} µs, {f:?}), which the candump log does not")
            });
            assert!(*n > 0, "vcan{id}: ({t} µs, {f:?}) recorded more often than logged");
            *n -= 1;
        }
        // `auvtb replay --candump` writes the recording's frames back as a log: the same lines, character
        // for character.
        let exported = std::fs::read_to_string(d.join("exported").join(format!("vcan{id}.log"))).expect("exported log");
        let logged_lines: std::collections::HashSet<&str> = lines.iter().copied().collect();
        assert_eq!(exported.lines().count(), mine.len(), "vcan{id}: exported lines");
        if let Some(l) = exported.lines().find(|l| !logged_lines.contains(l)) {
            panic!("vcan{id}: replay --candump wrote {l:?}, which the candump log does not hold");
        }
        let sent = recorded.frames[&id].iter().filter(|r| r.tx).count();
        let wall = num(&hil, &["stats", "wall_time"]);
        println!("vcan{id}: bridge/{id}/can carried {:.1} kB/s", recorded.bytes[&id] as f64 / wall / 1e3);
        println!(
            "vcan{id}: {} frames in the log, {} in the recording ({sent} sent by the bridge)",
            lines.len(),
            mine.len()
        );
        assert!(sent > 0 && sent < mine.len(), "vcan{id}: {sent} of {} recorded frames sent", mine.len());
    }
}

/// When the ECUs on a bus actually produced less thrust than commanded, in simulated seconds (`sim_of` maps
/// a frame's wall-clock time to simulation time through the plant's clock): the frames alone decide, each
/// STATUS frame's thrust against the thrust a healthy ECU would report by then — the command frames to the
/// same node passed through the ECUs' nominal first-order lag (0.1 s, on the frames' own wall-clock times)
/// — summed over the nodes in 0.2 s bins. The onset is the first bin from which the ratio stays below 0.8
/// for a whole second; `None` if it never does. Also returns the median ratio of the bins before the onset
/// (≈ 1 for healthy ECUs). Against the raw last command, a healthy ECU still ramping up after a step of the
/// command (the formation's first seconds, and longer on a loaded host, where commands come late) read as
/// a deficit: once an onset was found before any healthy bin (vcan suite under load, 2026-12-22). And wall
/// time after the plant's start line over the mean wall seconds per simulated second put the onset at 14 s
/// on a loaded host whose slow ticks came early: simulated time is what the plant's clock says it is.
fn thrust_deficit_onset(
    what: &str,
    frames: &[(u64, auv_bridge::codec::Frame)],
    sim_of: &dyn Fn(u64) -> Option<f64>,
) -> (Option<f64>, f64) {
    use auv_bridge::codec::{Message, VescCodec};
    let codec = VescCodec::vesc_default().unwrap();
    let file = auv_bridge::config::BridgeFile::default_for(auv_plant::VehicleParams::default().tau_max);
    let curve = |node: u8| file.curve.iter().find(|c| c.node == node).unwrap_or_else(|| panic!("node {node}"));
    const LAG_S: f64 = 0.1;
    // Per node: the last commanded thrust, and the healthy ECU's thrust (the lagged command) at time t.
    let mut commanded: std::collections::HashMap<u8, (f64, f64, u64)> = std::collections::HashMap::new();
    let advance = |e: &mut (f64, f64, u64), t_us: u64| {
        let dt = t_us.saturating_sub(e.2) as f64 * 1e-6;
        e.1 += (e.0 - e.1) * (1.0 - (-dt / LAG_S).exp());
        e.2 = e.2.max(t_us);
    };
    // (Σ |reported thrust|, Σ |commanded thrust|) per 0.2 s bin after start_us.
    let mut bins: Vec<(f64, f64)> = Vec::new();
    let mut statuses = 0;
    for &(t_us, frame) in frames {
        let Ok((node, msg)) = codec.decode(&frame) else { continue };
        match msg {
            Message::Command(c) => {
                if let Some(v) = curve(node).value_of(&c) {
                    let e = commanded.entry(node).or_insert((0.0, 0.0, t_us));
                    advance(e, t_us);
                    e.0 = curve(node).thrust(v);
                }
            }
            Message::Feedback(fb) => {
                let (Some(reported), Some(e)) = (curve(node).thrust_from_feedback(&fb), commanded.get_mut(&node))
                else {
                    continue;
                };
                advance(e, t_us);
                let cmd = e.1;
                statuses += 1;
                let Some(t) = sim_of(t_us) else { continue };
                let bin = (t / 0.2) as usize;
                if bins.len() <= bin {
                    bins.resize(bin + 1, (0.0, 0.0));
                }
                bins[bin].0 += f64::abs(reported);
                bins[bin].1 += f64::abs(cmd);
            }
        }
    }
    assert!(statuses > 1000, "{what}: {statuses} STATUS frames after a command");
    // Bins with almost no commanded thrust say nothing about effectiveness.
    let ratio: Vec<Option<f64>> = bins.iter().map(|&(r, c)| (c > 5.0).then(|| r / c)).collect();
    let low = |i: usize| ratio[i].is_some_and(|x| x < 0.8);
    let onset = (0..ratio.len().saturating_sub(5)).find(|&i| (i..i + 5).all(low));
    let mut before: Vec<f64> = ratio[..onset.unwrap_or(ratio.len())].iter().flatten().copied().collect();
    let first: Vec<String> =
        ratio.iter().take(25).map(|r| r.map_or_else(|| "-".to_string(), |x| format!("{x:.2}"))).collect();
    assert!(
        before.len() > 10,
        "{what}: {} informative bins before the onset {onset:?}; the first bins' ratios: {}",
        before.len(),
        first.join(" ")
    );
    before.sort_by(f64::total_cmp);
    (onset.map(|i| i as f64 * 0.2), before[before.len() / 2])
}

/// A 40 % LOE injected into AUV 2's ECUs at t_f = 15 s travels through the real CAN path: the ECUs' own
/// frames show the thrust deficit starting at t_f (and none on the other vehicles' buses), the agent's
/// feedback FDI finds Γ̂_u ≈ 0.6 a few seconds later, the controller is redesigned, and the team stays
/// within the degraded spec.
#[test]
#[ignore = "needs vcan1..vcan5: tests/vcan/run-in-qemu.sh runs it (cargo test -- --include-ignored with AUVTB_VCAN=1)"]
fn hil_ecu_fault_is_detected_and_accommodated() {
    if !ready() {
        return;
    }
    let cfg = repo().join("configs/hil/ch4-loe40-hil.toml");
    let d = scratch("fault");
    let logs = d.join("can");
    let out = d.join("out");
    // The run also speaks ROS 2 (`--ros2`); a subscriber collects AUV 2's commanded and achieved wrenches.
    let endpoint = format!("tcp/127.0.0.1:{}", common::free_port());
    let wrenches = RosWrenches::start(&endpoint, "0/t1/auv2/wrench/**");
    let hil = run(&[
        "run",
        "--config",
        cfg.to_str().unwrap(),
        "--hil",
        "vcan{id}",
        "--can-log",
        logs.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--ros2",
        "--ros2-listen",
        &endpoint,
    ]);
    assert_eq!(hil["status"], "completed", "{hil}");
    // ROS 2 in HIL: `wrench` is what AUV 2's unit asked, `wrench/achieved` what its ECUs produced. Their
    // surge ratio is ≈ 1 before the 40 % LOE at t_f = 15 s and ≈ 0.6 after it.
    let (before, after) = wrenches.finish().surge_ratios(15.0);
    println!("ROS 2 wrench/achieved ÷ wrench (surge), median: {before:.3} before t_f, {after:.3} after");
    assert!((before - 1.0).abs() < 0.1, "achieved/commanded before the fault: {before}");
    assert!((after - 0.6).abs() < 0.1, "achieved/commanded after the fault: {after}");

    // The buses as the bridges published them, on the plant's clock.
    let recorded = Recorded::read(&out);
    assert_eq!(recorded.lost, 0, "frames the bridges could not publish");
    let sim_of = |t_us: u64| recorded.sim_of(t_us);
    let (onset, healthy) = thrust_deficit_onset("vcan2", &recorded.of(2), &sim_of);
    let onset = onset.expect("AUV 2's ECUs never produced less thrust than commanded");
    println!("AUV 2's ECU frames: thrust deficit from t = {onset:.1} s, thrust/command before it {healthy:.3}");
    assert!((onset - 15.0).abs() <= 0.6, "AUV 2's ECUs applied the fault at t = {onset} s, not at t_f = 15 s");
    assert!((healthy - 1.0).abs() < 0.1, "AUV 2's ECUs before the fault: thrust/command {healthy}");
    for id in [1, 3, 4, 5] {
        let (other, healthy) = thrust_deficit_onset(&format!("vcan{id}"), &recorded.of(id), &sim_of);
        assert_eq!(other, None, "AUV {id}'s ECUs lost thrust too (thrust/command {healthy})");
    }
    // The candump log and the recording agree on the bus (checked frame by frame in the nominal test): the
    // log, judged on the same clock, finds the same onset.
    let text = std::fs::read_to_string(logs.join("vcan2.log")).expect("candump log");
    let logged: Vec<(u64, auv_bridge::codec::Frame)> = text
        .lines()
        .map(|l| auv_bridge::codec::parse_candump_line(l).map(|(t, _, f)| (t, f)).expect("candump line"))
        .collect();
    // (The log also holds the ECUs' socket's copies of every frame, received a few µs off the bridge's.)
    let (onset_log, _) = thrust_deficit_onset("vcan2.log", &logged, &sim_of);
    assert!(
        onset_log.is_some_and(|t| (t - onset).abs() <= 0.21),
        "the candump log puts the onset at {onset_log:?}, the recording at {onset} s"
    );

    let events = hil["stats"]["fdi_events"].as_array().expect("FDI events");
    let e = events.iter().find(|e| e["vehicle"] == 2).unwrap_or_else(|| panic!("no estimate for AUV 2: {events:?}"));
    let g = e["gamma_hat"][0].as_f64().unwrap();
    let t = e["step"].as_f64().unwrap() * 0.2;
    println!("HIL fault: estimate Γ̂ = {} at t = {t:.1} s; J_x^s {}", e["gamma_hat"], hil["metrics"]["j_x_s"]);
    assert!((g - 0.6).abs() < 0.1, "Γ̂_u = {g}");
    assert!(t > 15.0 && t < 21.0, "detected at {t} s");
    assert!(events.iter().all(|e| e["vehicle"] == 2), "false alarms: {events:?}");
    assert!(num(&hil, &["stats", "redesigns"]) >= 1.0, "the controller of AUV 2 was not redesigned");
    assert!(num(&hil, &["stats", "fdi_deliveries"]) >= 1.0);
    assert!(num(&hil, &["metrics", "j_x_s"]) <= 0.2, "J_x^s outside the degraded spec");
}
