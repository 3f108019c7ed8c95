//! End-to-end tests of the distributed runtime: real `auvtb` processes (router, plant, agents or the
//! central unit) over real Zenoh sessions on loopback, checked against the in-process run.

mod common;

use auv_testbed::record::replay;
use common::{
    Guard, RealtimePlant, bin, client_config, free_port, missed_runs, scratch, short_scenario, wait_until_alive,
};
use std::path::Path;
use std::process::{Command, Stdio};

/// One distributed run at a time: each starts seven processes, and a loaded machine must not push a unit
/// past its barrier (which would be a legitimate, but non-deterministic, absence).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs `scheme` distributed over separate processes and returns (distributed, in-process) trajectories.
fn distributed_vs_direct(name: &str, scheme: &str, extra: &[&str]) -> (Vec<u8>, Vec<u8>, serde_json::Value) {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let extra: Vec<&str> = extra.to_vec();
    let net_extra: Vec<&str> = extra.iter().copied().chain(["--barrier-timeout", "60"]).collect();
    let d = scratch(name);
    let port = free_port();
    let cfg = client_config(&d, port);
    let cfg = cfg.to_str().unwrap();
    let mut guard = Guard(vec![common::router(port)]);
    // A live recorder joins first, as on a field deployment; it stops by itself at the final acknowledgement.
    let live = d.join("live.mcap");
    let mut a = vec!["--scheme", scheme, "--zenoh", cfg, "--out", live.to_str().unwrap()];
    a.extend_from_slice(&extra);
    let (recorder, rec_lines) = common::recorder(&a);
    let centralized = scheme.ends_with("-centralized") || scheme == "game-cooperative";
    if centralized {
        let mut a = vec!["central", "--scheme", scheme, "--zenoh", cfg];
        a.extend_from_slice(&net_extra);
        guard.0.push(Command::new(bin()).args(&a).spawn().unwrap());
    } else {
        for id in 1..=5 {
            let id = id.to_string();
            let mut a = vec!["agent", "--id", &id, "--scheme", scheme, "--zenoh", cfg];
            a.extend_from_slice(&net_extra);
            guard.0.push(Command::new(bin()).args(&a).spawn().unwrap());
        }
    }
    let out_dist = d.join("dist");
    let mut a = vec!["plant", "--scheme", scheme, "--zenoh", cfg, "--json", "--out", out_dist.to_str().unwrap()];
    a.extend_from_slice(&net_extra);
    let plant = Command::new(bin()).args(&a).output().unwrap();
    assert!(plant.status.success(), "plant failed: {}", String::from_utf8_lossy(&plant.stderr));
    let metrics: serde_json::Value = serde_json::from_slice(&plant.stdout).unwrap();
    assert_eq!(metrics["network"]["silent_steps"], 0, "a unit hit its barrier: {}", metrics["network"]);
    let recorded = common::wait_for(recorder, std::time::Duration::from_secs(60)).expect("record ends on the last ack");
    assert!(recorded.status.success(), "{:?}", rec_lines.rest());
    // The plant's recording and the live one: each equal to a re-run of its own scenario, byte for byte, and
    // to each other.
    for file in [out_dist.join("run.mcap"), live.clone()] {
        let check = Command::new(bin()).args(["replay", "--check", file.to_str().unwrap()]).output().unwrap();
        let out = String::from_utf8_lossy(&check.stdout);
        assert!(
            check.status.success(),
            "replay --check {}: {out}{}",
            file.display(),
            String::from_utf8_lossy(&check.stderr)
        );
    }
    let (plant_rec, live_rec) =
        (replay::read_file(&out_dist.join("run.mcap")).unwrap(), replay::read_file(&live).unwrap());
    let same = replay::compare(&plant_rec, &live_rec);
    assert!(same.differences.is_empty(), "the plant's and the live recording differ: {:?}", same.differences);
    assert!(same.messages >= 1000, "{same:?}");
    let out_direct = d.join("direct");
    let mut a = vec!["run", "--in-process-direct", "--scheme", scheme, "--out", out_direct.to_str().unwrap()];
    a.extend_from_slice(&extra);
    let direct = Command::new(bin()).args(&a).output().unwrap();
    assert!(direct.status.success(), "{}", String::from_utf8_lossy(&direct.stderr));
    (
        std::fs::read(out_dist.join("trajectories.csv")).unwrap(),
        std::fs::read(out_direct.join("trajectories.csv")).unwrap(),
        metrics,
    )
}

#[test]
fn separate_processes_reproduce_the_in_process_run_semi_mpc() {
    let (dist, direct, m) = distributed_vs_direct("semi", "mpc-semi", &[]);
    assert_eq!(dist, direct, "distributed and in-process trajectories differ");
    assert_eq!(m["transport"], "zenoh");
    assert_eq!(m["status"], "completed");
    assert_eq!(m["network"]["missing_summaries"], 0);
    assert_eq!(m["stats"]["held_commands"], 0);
    // Five agents, 200 steps, each sharing every step.
    assert_eq!(m["stats"]["messages_offered"], 1000);
}

#[test]
fn separate_processes_reproduce_the_in_process_run_central_game() {
    let (dist, direct, m) = distributed_vs_direct("central", "game-centralized", &[]);
    assert_eq!(dist, direct);
    assert_eq!(m["stats"]["held_commands"], 0);
}

#[test]
fn over_a_lossy_link_too() {
    // A modem that fits the shares but loses 30 % of them and takes 0.5 s per packet: received data ages,
    // some neighbours go absent; distributed and in-process runs must still agree packet for packet.
    let d = scratch("lossy-cfg");
    let profile = d.join("lossy-profile.toml");
    std::fs::write(
        &profile,
        "name = \"lossy-test\"\nmax_payload = 512\nairtime = { preamble_s = 0.1, bitrate_bps = 10000.0 }\n\
         propagation = { model = \"distance\" }\nhalf_duplex = false\ncollisions = \"none\"\n[loss]\nbernoulli = 0.3\n",
    )
    .unwrap();
    let base = common::read_repo("configs/thesis/ch3-nominal.toml").replace(
        "[metrics]",
        &format!("[links]\nprofile = {:?}\nmax_age = 1.0\n\n[metrics]", profile.to_str().unwrap()),
    );
    let p = d.join("lossy.toml");
    std::fs::write(&p, base).unwrap();
    let (dist, direct, m) = distributed_vs_direct("lossy", "mpc-semi", &["--config", p.to_str().unwrap()]);
    assert_eq!(dist, direct, "distributed and in-process trajectories differ");
    assert_eq!(m["links"]["profile"], "lossy-test");
    let t = &m["links"]["totals"];
    let (offered, delivered, lost) =
        (t["offered"].as_u64().unwrap(), t["delivered"].as_u64().unwrap(), t["dropped"]["loss"].as_u64().unwrap());
    assert!(delivered > 0 && lost > 0, "{t}");
    // Of the packets that went on air (the rest waited in, or fell out of, the sender's queue), 30 % are lost.
    let rate = lost as f64 / (lost + delivered) as f64;
    assert!((rate - 0.3).abs() < 0.06, "loss rate {rate} of {offered} offered");
    assert_eq!(m["status"], "completed");

    // A centralized scheme on the same links: measurements come up to the vessel and commands go down to
    // the vehicles through the channel; the central process (`auvtb central`) and the in-process run agree.
    let (dist, direct, m) =
        distributed_vs_direct("lossy-central", "game-centralized", &["--config", p.to_str().unwrap()]);
    assert_eq!(dist, direct, "distributed and in-process trajectories of the centralized scheme differ");
    let rows = m["links"]["links"].as_array().unwrap();
    assert!(rows.iter().any(|r| r["src"] == 999) && rows.iter().any(|r| r["dst"] == 999), "no vessel links: {rows:?}");
    let t = &m["links"]["totals"];
    assert!(t["delivered"].as_u64().unwrap() > 0 && t["dropped"]["loss"].as_u64().unwrap() > 0, "{t}");
    assert_eq!(m["status"], "completed");
}

#[test]
fn the_plant_names_missing_agents() {
    let d = scratch("missing");
    let port = free_port();
    let cfg = client_config(&d, port);
    let mut guard = Guard(Vec::new());
    guard.0.push(common::router(port));
    guard.0.push(Command::new(bin()).args(["agent", "--id", "1", "--zenoh", cfg.to_str().unwrap()]).spawn().unwrap());
    // Agent 1 must be up before the plant's 3 s start, so that only 2–5 are missing.
    wait_until_alive(&cfg, "agent", 1);
    let out = Command::new(bin())
        // The test counts the plant's stderr lines: no zenoh log in between.
        .env_remove("RUST_LOG")
        .args([
            "plant",
            "--zenoh",
            cfg.to_str().unwrap(),
            "--startup-timeout",
            "3",
            "--out",
            d.join("o").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("agent 2") && err.contains("agent 5") && !err.contains("agent 1,"), "{err}");
}

/// A Python eclipse-zenoh client reads and writes the wire format of the Rust processes. Without the Python
/// packages it fails, unless the run allows skips (`common::missing_prerequisite`).
#[test]
fn python_client_interoperates() {
    let have = Command::new("python3").args(["-c", "import zenoh, cbor2"]).status().is_ok_and(|s| s.success());
    if !have {
        common::missing_prerequisite(
            "python3 with eclipse-zenoh and cbor2 not found",
            "pip install eclipse-zenoh cbor2",
        );
        return;
    }
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let d = scratch("python");
    let port = free_port();
    let cfg = client_config(&d, port);
    let cfg = cfg.to_str().unwrap();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut guard = Guard(Vec::new());
    guard.0.push(common::router_at(&endpoint));
    std::thread::sleep(std::time::Duration::from_millis(500));
    let script = common::repo().join("tests/interop/monitor.py");
    let py = Command::new("python3").arg(&script).args([&endpoint, "120"]).stdout(Stdio::piped()).spawn().unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    for id in 1..=5 {
        let id = id.to_string();
        guard.0.push(
            Command::new(bin())
                .args(["agent", "--id", &id, "--zenoh", cfg, "--barrier-timeout", "60"])
                .spawn()
                .unwrap(),
        );
    }
    let out_dir = d.join("dist");
    let plant = Command::new(bin())
        .args(["plant", "--zenoh", cfg, "--barrier-timeout", "60", "--json", "--out", out_dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(plant.status.success(), "{}", String::from_utf8_lossy(&plant.stderr));
    let m: serde_json::Value = serde_json::from_slice(&plant.stdout).unwrap();
    let py = py.wait_with_output().unwrap();
    let report: serde_json::Value = serde_json::from_slice(&py.stdout).expect("monitor prints JSON");
    assert_eq!(report["errors"].as_array().unwrap().len(), 0, "Python could not decode: {report}");
    assert_eq!(report["sent"], true);
    assert_eq!(report["seen"]["measurement"], 1000, "{report}");
    // 1000 commands of the agents and the probe's own late one (its wrong-team probe is not counted).
    assert_eq!(report["seen"]["command"].as_u64().unwrap(), 1000 + 1, "{report}");
    // The Rust plant rejected the wrong team and decoded the late command as late.
    assert!(m["network"]["rejected"].as_u64().unwrap() >= 1, "{}", m["network"]);
    assert!(m["network"]["late_commands"].as_u64().unwrap() >= 1, "{}", m["network"]);
    assert_eq!(m["stats"]["held_commands"], 0);
}

/// Router, plant and agents in three network namespaces joined by veth pairs, as on three machines. Needs
/// root and iproute2; fails without them unless the run allows skips (`common::missing_prerequisite`).
#[test]
fn across_network_namespaces() {
    let ok = Command::new("ip").args(["netns", "add", "auvtb-probe"]).status().is_ok_and(|s| s.success());
    let _ = Command::new("ip").args(["netns", "del", "auvtb-probe"]).status();
    if !ok {
        common::missing_prerequisite("cannot create network namespaces", "run as root with iproute2 installed");
        return;
    }
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let tag = std::process::id() % 10000;
    let (nr, np, na) = (format!("auvtb{tag}r"), format!("auvtb{tag}p"), format!("auvtb{tag}a"));
    struct Netns(Vec<String>);
    impl Drop for Netns {
        fn drop(&mut self) {
            for n in &self.0 {
                let _ = Command::new("ip").args(["netns", "del", n]).status();
            }
        }
    }
    let _ns = Netns(vec![nr.clone(), np.clone(), na.clone()]);
    let sh = |cmd: &str| {
        let st = Command::new("sh").args(["-c", cmd]).status().unwrap();
        assert!(st.success(), "{cmd}");
    };
    for n in [&nr, &np, &na] {
        sh(&format!("ip netns add {n} && ip -n {n} link set lo up"));
    }
    // The test hosts' own link addresses: vessel (router) 10.213.1.1 / 10.213.2.1, plant 10.213.1.2,
    // vehicles 10.213.2.2. Nothing leaves the namespaces.
    for (peer, net) in [(&np, 1), (&na, 2)] {
        let (a, b) = (format!("v{tag}r{net}"), format!("v{tag}x{net}"));
        sh(&format!("ip link add {a} netns {nr} type veth peer name {b} netns {peer}"));
        sh(&format!("ip -n {nr} addr add 10.213.{net}.1/30 dev {a} && ip -n {nr} link set {a} up"));
        sh(&format!("ip -n {peer} addr add 10.213.{net}.2/30 dev {b} && ip -n {peer} link set {b} up"));
    }
    let d = scratch("netns");
    let client = |net: u8, name: &str| {
        let p = d.join(name);
        std::fs::write(
            &p,
            format!(
                "{{ mode: \"client\", connect: {{ endpoints: [\"tcp/10.213.{net}.1:7447\"], timeout_ms: 30000, retry: {{ period_init_ms: 100, period_max_ms: 1000 }} }}, scouting: {{ multicast: {{ enabled: false }} }} }}"
            ),
        )
        .unwrap();
        p.to_str().unwrap().to_string()
    };
    let (pc, ac) = (client(1, "plant.json5"), client(2, "agents.json5"));
    let mut guard = Guard(Vec::new());
    guard.0.push(
        Command::new("ip")
            .args(["netns", "exec", &nr, bin(), "router", "--listen", "tcp/0.0.0.0:7447"])
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    for id in 1..=5 {
        let id = id.to_string();
        guard.0.push(
            Command::new("ip")
                .args(["netns", "exec", &na, bin(), "agent", "--id", &id, "--scheme", "game-semi", "--zenoh", &ac])
                .args(["--barrier-timeout", "60"])
                .spawn()
                .unwrap(),
        );
    }
    let out_dist = d.join("dist");
    let plant = Command::new("ip")
        .args(["netns", "exec", &np, bin(), "plant", "--scheme", "game-semi", "--zenoh", &pc, "--json"])
        .args(["--barrier-timeout", "60", "--out", out_dist.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(plant.status.success(), "{}", String::from_utf8_lossy(&plant.stderr));
    let out_direct = d.join("direct");
    let direct = Command::new(bin())
        .args(["run", "--in-process-direct", "--scheme", "game-semi", "--out", out_direct.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(direct.status.success());
    let a = std::fs::read(out_dist.join("trajectories.csv")).unwrap();
    let b = std::fs::read(out_direct.join("trajectories.csv")).unwrap();
    assert!(a == b, "trajectories across namespaces differ from the in-process run");
}

#[test]
fn real_time_mode_ticks_on_the_wall_clock() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let d = scratch("realtime");
    let scenario = short_scenario(&d, 3.0);
    let scenario = scenario.to_str().unwrap();
    let port = free_port();
    let cfg = client_config(&d, port);
    let cfg = cfg.to_str().unwrap();
    let mut guard = Guard(Vec::new());
    let endpoint = format!("tcp/127.0.0.1:{port}");
    guard.0.push(common::router_at(&endpoint));
    for id in 1..=5 {
        let id = id.to_string();
        let a = ["agent", "--id", &id, "--config", scenario, "--zenoh", cfg, "--barrier-timeout", "0.1"];
        guard.0.push(Command::new(bin()).args(a).spawn().unwrap());
    }
    let started = std::time::Instant::now();
    let out = Command::new(bin())
        .args(["plant", "--realtime", "--config", scenario, "--zenoh", cfg, "--json"])
        .args(["--out", d.join("o").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // 15 ticks of 0.2 s cannot take less than 3 s of wall time (a lower bound, not a performance assert).
    assert!(started.elapsed().as_secs_f64() >= 2.9);
    let m: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(m["stats"]["steps"], 15);
    let misses = m["network"]["deadline_misses"].as_u64().unwrap();
    // The misses against the recording, which the plant writes from the commands it applied (not from its
    // network counters): a held tick applies the previous tick's command again, bit for bit, and a freshly
    // decided MPC command repeats the previous one exactly only when it sits on a thrust bound on every
    // axis that changed. So every missed tick repeats, and every repeat off the bounds was missed.
    let missed: std::collections::BTreeSet<(u64, u64)> = (1..=5)
        .flat_map(|v| common::missed_runs(&m, v).into_iter().flat_map(move |(a, b)| (a..=b).map(move |k| (v, k))))
        .collect();
    assert_eq!(missed.len() as u64, misses, "missed_runs and deadline_misses disagree: {}", m["network"]);
    let tau_max =
        auv_testbed::config::Scenario::parse(&std::fs::read_to_string(scenario).unwrap()).unwrap().vehicle.tau_max;
    let (repeats, on_bounds) =
        repeated_commands(&std::fs::read_to_string(d.join("o/trajectories.csv")).unwrap(), tau_max);
    for (v, k) in missed.iter().filter(|(_, k)| *k > 0) {
        assert!(repeats.contains(&(*v, *k)), "vehicle {v}'s tick {k} was missed but a new command was applied");
    }
    for vk in repeats.difference(&on_bounds) {
        assert!(missed.contains(vk), "vehicle-tick {vk:?} repeated its command without a recorded miss");
    }
    // Commands really arrive within their tick: at most one vehicle-tick in ten is missed.
    assert!(misses * 10 <= 15 * 5, "{misses} of 75 vehicle-ticks missed: {}", m["network"]);
}

/// (vehicle, step) pairs.
type Ticks = std::collections::BTreeSet<(u64, u64)>;

/// From a run's trajectories.csv: the (vehicle, step) pairs, step ≥ 1, whose applied command is the previous
/// step's bit for bit, and those of them whose command is on a thrust bound (±τ_max) on some axis. The last
/// sample (the state after the final step, which repeats the last command) is left out.
fn repeated_commands(csv: &str, tau_max: [f64; 3]) -> (Ticks, Ticks) {
    let mut by_vehicle: std::collections::BTreeMap<u64, Vec<[f64; 3]>> = Default::default();
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let tau = [f[14], f[15], f[16]].map(|x| x.parse::<f64>().unwrap());
        by_vehicle.entry(f[1].parse().unwrap()).or_default().push(tau);
    }
    let (mut repeats, mut on_bounds) = (std::collections::BTreeSet::new(), std::collections::BTreeSet::new());
    for (v, taus) in &by_vehicle {
        let decided = &taus[..taus.len() - 1];
        for k in 1..decided.len() {
            let same = (0..3).all(|a| decided[k][a].to_bits() == decided[k - 1][a].to_bits());
            if same {
                repeats.insert((*v, k as u64));
                if (0..3).any(|a| decided[k][a].abs() == tau_max[a]) {
                    on_bounds.insert((*v, k as u64));
                }
            }
        }
    }
    (repeats, on_bounds)
}

#[test]
fn a_killed_and_restarted_agent_is_survived_and_reported() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let d = scratch("restart");
    let scenario = short_scenario(&d, 8.0);
    let scenario = scenario.to_str().unwrap().to_string();
    let port = free_port();
    let cfg = client_config(&d, port);
    let cfg = cfg.to_str().unwrap().to_string();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut guard = Guard(Vec::new());
    guard.0.push(common::router_at(&endpoint));
    // Each agent's stderr goes to a file, shown when the rejoin fails.
    let agent = |id: &str| {
        let n = std::fs::read_dir(&d).map_or(0, |r| r.count());
        Command::new(bin())
            .args(["agent", "--id", id, "--scheme", "mpc-semi", "--config", &scenario, "--zenoh", &cfg])
            .args(["--barrier-timeout", "0.1"])
            .env("RUST_LOG", "warn")
            .stderr(std::fs::File::create(d.join(format!("agent{id}-{n}.log"))).unwrap())
            .spawn()
            .unwrap()
    };
    let logs = || {
        let mut names: Vec<_> = std::fs::read_dir(&d).unwrap().flatten().map(|e| e.path()).collect();
        names.retain(|p| p.extension().is_some_and(|x| x == "log"));
        names.sort();
        let tail = |p: &Path| {
            let t = std::fs::read_to_string(p).unwrap_or_default();
            let lines: Vec<&str> = t.lines().collect();
            lines[lines.len().saturating_sub(8)..].join("\n")
        };
        names.iter().map(|p| format!("{}:\n{}", p.display(), tail(p))).collect::<Vec<_>>().join("\n")
    };
    for id in ["1", "2", "4", "5"] {
        guard.0.push(agent(id));
    }
    let mut third = agent("3");
    let plant = RealtimePlant::spawn(&scenario, &cfg, &d.join("o"));
    // Kill vehicle 3's agent 2 s into the 8 s run (into the run, not into the process: the plant first
    // waits for every unit) and start it again 2 s later.
    plant.wait_started();
    std::thread::sleep(std::time::Duration::from_millis(2000));
    let _ = third.kill();
    let _ = third.wait();
    std::thread::sleep(std::time::Duration::from_millis(2000));
    guard.0.push(agent("3"));
    let (status, stdout, err) = plant.finish(std::time::Duration::from_secs(120)).expect("the plant did not finish");
    assert!(status.success(), "{err}");
    let m: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
    assert_eq!(m["status"], "completed");
    // Vehicle 3 was away for 2 s (10 ticks) plus its restart: one run of missed ticks, ended by its rejoining
    // well before the end (it commanded again, on time, for the last ticks).
    let net = &m["network"];
    let third = missed_runs(&m, 3);
    let missed: u64 = third.iter().map(|(a, b)| b - a + 1).sum();
    assert!((8..=25).contains(&missed), "vehicle 3 missed {missed} ticks: {net}\n{}", logs());
    let (first, last) = (third[0].0, third.last().unwrap().1);
    assert!(last - first < 30, "vehicle 3's misses spread over steps {first}..{last}: {net}\n{}", logs());
    assert!(last < 35, "vehicle 3 had not rejoined by step {last} of 40: {net}\n{}", logs());
    for id in [1, 2, 4, 5] {
        let n: u64 = missed_runs(&m, id).iter().map(|(a, b)| b - a + 1).sum();
        assert!(n <= 4, "vehicle {id} missed {n} ticks: {net}");
    }
    assert!(m["metrics"]["j_x"].as_f64().unwrap().is_finite());
}

/// A unit may be up long before the run starts. Agent 1 waits with a startup timeout of 6 s (its own
/// deadline for step 0: 7 s after it began to wait, with the 1 s barrier) while the plant is up and waits
/// for agents 2–5, which come only after agent 1's own deadline has passed. A present plant makes agent 1
/// wait out the plant's own startup budget (presence and config agreement, 2 × 6 s + 1 s from its
/// appearance), and the run completes with all five. Before, agent 1 gave up at step 0 with "nothing from
/// the plant for step 0", as the HIL agents did on a loaded QEMU guest while their plant was still checking
/// agreement.
///
/// Driven by events, not sleeps: each process is waited for by its liveliness token, and "agent 1's own
/// deadline has passed" is a control unit's exit: agent C, started after agent 1 was up, with the same
/// scenario and a startup timeout ½ s longer, on a router with no plant, so that it can only give up at
/// its own deadline, which is later than agent 1's. When C has given up, agent 1 must still be waiting.
#[test]
fn an_early_unit_waits_for_a_plant_that_is_still_starting() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let d = scratch("early-unit");
    let scenario = short_scenario(&d, 2.0);
    let scenario = scenario.to_str().unwrap();
    let port = free_port();
    let cfg_path = client_config(&d, port);
    let cfg = cfg_path.to_str().unwrap();
    let lonely = d.join("lonely");
    std::fs::create_dir_all(&lonely).unwrap();
    let lonely_port = free_port();
    let lonely_cfg = client_config(&lonely, lonely_port);
    let mut guard = Guard(vec![common::router(port), common::router(lonely_port)]);
    let agent = |id: &str, startup: &str, cfg: &str| {
        Command::new(bin())
            .args(["agent", "--id", id, "--zenoh", cfg, "--config", scenario, "--scheme", "mpc-semi"])
            .args(["--startup-timeout", startup, "--barrier-timeout", "1"])
            .env_remove("RUST_LOG")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let mut first = agent("1", "6", cfg);
    common::wait_until_alive(&cfg_path, "agent", 1);
    let control = agent("1", "6.5", lonely_cfg.to_str().unwrap());
    common::wait_until_alive(&lonely_cfg, "agent", 1);
    let plant = Command::new(bin())
        .args(["plant", "--config", scenario, "--scheme", "mpc-semi", "--zenoh", cfg, "--json"])
        .args(["--startup-timeout", "30", "--out", d.join("o").to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    common::wait_until_alive(&cfg_path, "plant", 0);
    // C gives up at its own deadline (nothing can extend it: no plant on its router).
    let control = common::wait_for(control, std::time::Duration::from_secs(120)).expect("the control agent ended");
    let control_err = String::from_utf8_lossy(&control.stderr);
    assert!(
        !control.status.success() && control_err.contains("nothing from the plant for step 0"),
        "the control agent did not give up at its own deadline: {control_err}"
    );
    assert!(
        first.try_wait().unwrap().is_none(),
        "agent 1 ended by its own deadline although the plant was present and still starting"
    );
    for id in ["2", "3", "4", "5"] {
        guard.0.push(agent(id, "30", cfg));
    }
    let out = common::wait_for(plant, std::time::Duration::from_secs(120)).expect("the plant finished");
    let first = common::wait_for(first, std::time::Duration::from_secs(30)).expect("agent 1 finished");
    let err = String::from_utf8_lossy(&first.stderr);
    assert!(first.status.success(), "agent 1 gave up on a plant that was still starting: {err}");
    assert!(out.status.success(), "plant: {}", String::from_utf8_lossy(&out.stderr));
    let m: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(m["status"], "completed", "{m}");
    assert_eq!(m["stats"]["steps"], 10, "{m}");
}
