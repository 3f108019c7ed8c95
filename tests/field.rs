//! The hardened field profile end to end, on kits that `auvtb zenoh-config field` writes: TLS with the
//! kit's own certificates (its make-certs.sh, openssl), user/password authentication, and the ACL with a
//! user per unit. Real processes over loopback; only the kit's /etc/auvtb/ paths are moved into a scratch
//! directory.

mod common;

use auv_plant::wire::TeamId;
use auv_plant::wire::keys;
use common::{Guard, bin, free_port, scratch, short_scenario};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use zenoh::Wait;

/// One field run at a time: each starts up to ten processes doing TLS on a small machine.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// A kit written by `auvtb zenoh-config field` (the router on a free loopback port), its certificates made by its script.
struct Kit {
    dir: PathBuf,
}

impl Kit {
    /// `auvtb zenoh-config field ARGS --listen 127.0.0.1:PORT --connect localhost --out DIR/kit`, then
    /// `sh make-certs.sh`. Without openssl: a failure, or `None` (test skipped) if the run allows skips
    /// (`common::missing_prerequisite`).
    fn make(d: &Path, args: &[&str]) -> Option<Kit> {
        if Command::new("openssl").arg("version").output().is_err() {
            common::missing_prerequisite("no openssl", "apt-get install openssl");
            return None;
        }
        let (dir, port) = (d.join("kit"), free_port());
        let listen = format!("127.0.0.1:{port}");
        let out = Command::new(bin())
            .args(["zenoh-config", "field"])
            .args(args)
            .args(["--listen", &listen, "--connect", "localhost", "--out", dir.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(out.status.success(), "zenoh-config field: {}", String::from_utf8_lossy(&out.stderr));
        let certs = Command::new("sh").arg(dir.join("make-certs.sh")).output().unwrap();
        assert!(certs.status.success(), "make-certs.sh: {}", String::from_utf8_lossy(&certs.stderr));
        for f in ["ca.pem", "router-key.pem", "router-cert.pem"] {
            assert!(dir.join("tls").join(f).is_file(), "make-certs.sh made no tls/{f}");
        }
        Some(Kit { dir })
    }

    /// The kit's `name` as installed: its /etc/auvtb/ paths pointing into the kit's directory, `edit`
    /// applied; written once as `installed-<tag>-<name>` (a running unit may be reading it).
    fn installed(&self, name: &str, tag: &str, edit: &dyn Fn(String) -> String) -> String {
        let text =
            std::fs::read_to_string(self.dir.join(name)).unwrap_or_else(|e| panic!("the kit has no {name}: {e}"));
        let p = self.dir.join(format!("installed-{tag}-{name}"));
        if !p.exists() {
            std::fs::write(&p, edit(text.replace("/etc/auvtb/", &format!("{}/", self.dir.display())))).unwrap();
        }
        p.to_str().unwrap().to_string()
    }

    /// A unit's client config as the kit wrote it.
    fn client(&self, user: &str) -> String {
        self.installed(&format!("{user}.json5"), "as-made", &|t| t)
    }

    /// The router, its transport, TLS and ACL log into `router.log` (see [`Kit::log_tail`]).
    fn router(&self) -> Child {
        let cfg = self.installed("router.json5", "as-made", &|t| t);
        common::router_command(&["--zenoh", &cfg])
            .env("RUST_LOG", "zenoh_transport=debug,zenoh_link_tls=debug,zenoh::net::routing::interceptor=debug")
            .stderr(std::fs::File::create(self.dir.join("router.log")).unwrap())
            .spawn()
            .unwrap()
    }

    fn log_tail(&self) -> String {
        let text = std::fs::read_to_string(self.dir.join("router.log")).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        format!("router log, last lines of {}:\n{}", lines.len(), lines[lines.len().saturating_sub(60)..].join("\n"))
    }
}

/// `auvtb ROLE ARGS --config SCENARIO --zenoh CFG` with a generous barrier (TLS on two cores).
fn unit(args: &[&str], scenario: &str, cfg: &str) -> Command {
    let mut c = Command::new(bin());
    c.args(args).args(["--config", scenario, "--zenoh", cfg, "--barrier-timeout", "30"]);
    c
}

/// The plant with `cfg`, its metrics.json on stdout.
fn plant(scenario: &str, cfg: &str, out: &Path, extra: &[&str]) -> Output {
    unit(&["plant"], scenario, cfg)
        // Up to eleven debug-build processes doing TLS on a shared two-core machine: 30 s for every unit to
        // appear, unless the caller expects one to stay missing.
        .args(if extra.contains(&"--startup-timeout") { &[][..] } else { &["--startup-timeout", "30"][..] })
        .args(["--json", "--out", out.to_str().unwrap()])
        .args(extra)
        .output()
        .unwrap()
}

fn agents(ids: impl Iterator<Item = u16>, scenario: &str, cfg: &dyn Fn(u16) -> String) -> Guard {
    Guard(
        ids.map(|id| {
            unit(&["agent", "--id", &id.to_string()], scenario, &cfg(id)).stdout(Stdio::null()).spawn().unwrap()
        })
        .collect(),
    )
}

fn completed(out: &Output, kit: &Kit, steps: u64) -> serde_json::Value {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "field run failed: {err}\n{}", kit.log_tail());
    let m: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    println!("field run: network {}; plant stderr: {}", m["network"], err.trim());
    assert_eq!(m["stats"]["steps"], steps);
    assert_eq!(m["network"]["missing_summaries"], 0, "{err}");
    m
}

/// A Zenoh session of its own under a kit client's credentials, counting what the router delivers to it:
/// `plant` every sample on `auvtb/<team>/plant/**`, `truth` those on ground truth (through that
/// subscription and through one to the truth key itself).
struct Listener {
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
    _session: zenoh::Session,
    plant: Arc<AtomicUsize>,
    truth: Arc<AtomicUsize>,
}

impl Listener {
    fn open(cfg: &str, team: &str) -> Listener {
        let session = zenoh::open(zenoh::Config::from_file(cfg).unwrap()).wait().unwrap();
        let team = TeamId::new(team).unwrap();
        let (plant, truth) = (Arc::new(AtomicUsize::new(0)), Arc::new(AtomicUsize::new(0)));
        let (p, t, key) = (plant.clone(), truth.clone(), keys::truth(&team));
        let all = session
            .declare_subscriber(keys::plant_any(&team))
            .callback(move |s| {
                p.fetch_add(1, Ordering::SeqCst);
                if s.key_expr().as_str() == key {
                    t.fetch_add(1, Ordering::SeqCst);
                }
            })
            .wait()
            .unwrap();
        let t = truth.clone();
        let direct =
            session.declare_subscriber(keys::truth(&team)).callback(move |_| _ = t.fetch_add(1, Ordering::SeqCst));
        let direct = direct.wait().unwrap();
        Listener { _subs: vec![all, direct], _session: session, plant, truth }
    }

    /// (samples on the plant's keys, samples of ground truth) so far.
    fn counts(&self) -> (usize, usize) {
        (self.plant.load(Ordering::SeqCst), self.truth.load(Ordering::SeqCst))
    }
}

/// A kit for vehicles 1–5 and a central unit: a distributed run with five vehicles each under its own
/// credentials, in which a session under a vehicle's credentials receives the plant's keys but no ground
/// truth while one under the central unit's receives both; vehicle 3's credentials cannot speak for vehicle 2 (its liveliness token and commands are
/// denied, so the plant names agent 2 as missing); a wrong password cannot join; and mpc-centralized runs
/// with the central unit under user `central` (the field profile had no subject for it before the kit).
#[test]
fn field_kit_for_five_vehicles_and_a_central_unit() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let d = scratch("field");
    let Some(kit) = Kit::make(&d, &["--vehicles", "1-5", "--central"]) else { return };
    let scenario = short_scenario(&d, 3.0);
    let scenario = scenario.to_str().unwrap();
    let _router = Guard(vec![kit.router()]);
    let out = d.join("o");

    // 1. Everybody with their own credentials: the run completes over TLS. Vehicle 4's credentials get the
    // clock and the measurements but no truth; the central unit's (not a vehicle) get truth too.
    let vehicle = Listener::open(&kit.client("vehicle4"), "t1");
    let central = Listener::open(&kit.client("central"), "t1");
    let a = agents(1..=5, scenario, &|id| kit.client(&format!("vehicle{id}")));
    completed(&plant(scenario, &kit.client("plant"), &out, &[]), &kit, 15);
    drop(a);
    std::thread::sleep(std::time::Duration::from_millis(500));
    let (v, c) = (vehicle.counts(), central.counts());
    println!("samples on plant/** (all, truth): vehicle4 {v:?}, central {c:?}");
    assert!(v.0 >= 15 * 6 && v.1 == 0, "vehicle 4's credentials: {v:?} (plant keys, truth)");
    assert!(c.0 >= 15 * 7 && c.1 >= 2 * 15, "the central unit's credentials: {c:?} (plant keys, truth)");
    drop((vehicle, central));

    // 2. Vehicle 3's credentials used for agent 2: the ACL denies its token and keys.
    let a = agents(1..=5, scenario, &|id| kit.client(&format!("vehicle{}", if id == 2 { 3 } else { id })));
    let o = plant(scenario, &kit.client("plant"), &out, &["--startup-timeout", "8"]);
    let err = String::from_utf8_lossy(&o.stderr);
    println!("plant with agent 2 on vehicle 3's credentials: {}", err.trim());
    assert!(!o.status.success(), "the plant ran although agent 2 spoke with vehicle 3's credentials");
    assert!(err.contains("agent 2") && !err.contains("agent 1,"), "{err}\n{}", kit.log_tail());
    drop(a);

    // 3. A wrong password does not get in: the agent gives up with an error.
    let wrong = kit.installed("vehicle1.json5", "wrong", &|t| {
        let at = t.find("password: \"").unwrap() + "password: \"".len();
        let end = at + t[at..].find('"').unwrap();
        format!("{}wrong{}", &t[..at], &t[end..]).replace("timeout_ms: 30000", "timeout_ms: 5000")
    });
    let bad = unit(&["agent", "--id", "1"], scenario, &wrong).args(["--startup-timeout", "3"]).output().unwrap();
    assert!(!bad.status.success(), "an agent with a wrong password ran");
    println!("agent with a wrong password: {}", String::from_utf8_lossy(&bad.stderr).trim());

    // 4. A centralized scheme: the plant and the central unit, each under its own user.
    let central = Guard(vec![
        unit(&["central", "--scheme", "mpc-centralized"], scenario, &kit.client("central"))
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    ]);
    let m = completed(&plant(scenario, &kit.client("plant"), &out, &["--scheme", "mpc-centralized"]), &kit, 15);
    assert_eq!(m["scheme"], "mpc-centralized");
    drop(central);
}

/// The scenario of `short` with vehicles 6 and 7 added to the team, the formation and the leader gains.
fn seven_vehicles(d: &Path, short: &Path) -> PathBuf {
    let text = std::fs::read_to_string(short).unwrap();
    let more = "[[team.vehicles]]\nid = 6\ninitial = [0.2, 0.25, 0.15, 0.0, 0.0, 0.0]\n\
                [[team.vehicles]]\nid = 7\ninitial = [0.3, 0.25, 0.2, 0.0, 0.0, 0.0]\n\n[formation]";
    let text = text
        .replace("leader_gains = [1.0, 1.0, 1.0, 1.0, 1.0]", "leader_gains = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]")
        .replacen("\n[formation]", &format!("\n{more}"), 1)
        .replace(
            "  { from = 5, to = 1, offset = [0.0, 4.0, 0.0] },\n",
            "  { from = 5, to = 1, offset = [0.0, 4.0, 0.0] },\n  { from = 5, to = 6, offset = [0.0, -2.0, 0.0] },\n  \
             { from = 6, to = 7, offset = [0.0, -2.0, 0.0] },\n",
        );
    assert!(text.contains("id = 7") && text.contains("from = 6, to = 7"), "the scenario's text changed:\n{text}");
    let p = d.join("seven.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// A kit for a team of seven (team id `fleet-7`) with a recorder: seven agents, the plant and `auvtb
/// record` each under their own user complete a run, and the recorder, read-only, records it.
#[test]
fn field_kit_for_a_team_of_seven_with_a_recorder() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let d = scratch("field7");
    let Some(kit) = Kit::make(&d, &["--vehicles", "1-7", "--recorder", "--team", "fleet-7"]) else { return };
    let scenario = seven_vehicles(&d, &short_scenario(&d, 3.0));
    let scenario = scenario.to_str().unwrap();
    let _router = Guard(vec![kit.router()]);
    let team = ["--team", "fleet-7"];
    let file = d.join("live.mcap");
    let rec_args = ["--config", scenario, "--zenoh", &kit.client("recorder"), "--out", file.to_str().unwrap()];
    let (recorder, lines) = common::recorder(&[&rec_args[..], &team].concat());
    // Killed if the test fails before it waits for it (an orphan would hold the test's output open).
    let mut recorder = Guard(vec![recorder]);
    let mut a = Guard(Vec::new());
    for id in 1..=7u16 {
        let cfg = kit.client(&format!("vehicle{id}"));
        a.0.push(
            unit(&["agent", "--id", &id.to_string()], scenario, &cfg).args(team).stdout(Stdio::null()).spawn().unwrap(),
        );
    }
    completed(&plant(scenario, &kit.client("plant"), &d.join("o"), &team), &kit, 15);
    let csv = std::fs::read_to_string(d.join("o/trajectories.csv")).unwrap();
    let vehicles: std::collections::BTreeSet<&str> = csv.lines().skip(1).filter_map(|l| l.split(',').nth(1)).collect();
    assert_eq!(vehicles.len(), 7, "{vehicles:?}");
    let recorder = recorder.0.pop().unwrap();
    let pid = recorder.id();
    let ended = common::wait_for(recorder, std::time::Duration::from_secs(60));
    if ended.is_none() {
        // It did not stop on the run's final acknowledgement: say whether that acknowledgement reached its
        // file (wait_for killed it; what it wrote before is in the .partial file) and what it printed.
        let partial = d.join("live.mcap.partial");
        let acks = auv_testbed::record::replay::read_file(&partial)
            .map(|r| r.messages.iter().filter(|m| m.topic.ends_with("/summary_ack")).count());
        panic!(
            "the recorder (pid {pid}) did not end within 60 s of the run: {acks:?} acknowledgements recorded; stderr: {:?}",
            lines.rest()
        );
    }
    let rec = ended.unwrap();
    assert!(rec.status.success(), "recorder: {:?}", lines.rest());
    let recording = auv_testbed::record::replay::read_file(&file).unwrap();
    // Every step's measurements, clock and commands of seven vehicles at least, and ground truth: the
    // recorder, not a vehicle, may read it.
    assert!(recording.messages.len() > 15 * 15, "{} messages recorded", recording.messages.len());
    let truth = recording.messages.iter().filter(|m| m.topic == "auvtb/fleet-7/plant/0/truth").count();
    assert!(truth >= 15, "{truth} truth messages recorded");
    drop(a);
}
