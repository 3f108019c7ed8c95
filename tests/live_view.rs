//! End-to-end tests of the live Foxglove view (`--live`): an independent client (the Python `websockets`
//! package, `tests/interop/live_view_client.py`) subscribes to every channel of `auvtb run --live` and of
//! `auvtb plant --live` and checks what it got (in order, complete from its first message on, poses of the
//! whole team), and the server survives its bad messages; a client that never reads holds up nothing, its
//! frames dropped and counted; `auvtb record --live` serves too; a bad address is one line and exit 2.

mod common;

use common::{Guard, bin, client_config, free_port, scratch, short_scenario};
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::Duration;

/// One live run at a time: each takes both cores of a small machine, and a client has to keep up with it.
static SERIAL: Mutex<()> = Mutex::new(());

const CLIENT: &str = "tests/interop/live_view_client.py";
const LIVE_LINE: &str = "live: foxglove websocket on ws://";

fn have_websockets() -> bool {
    let have = Command::new("python3").args(["-c", "import websockets"]).status().is_ok_and(|s| s.success());
    if !have {
        common::missing_prerequisite("python3 with the websockets package not found", "pip install websockets");
    }
    have
}

/// A process whose stderr is read line by line in a thread: the live server's address as soon as it is
/// printed, and the whole text once it ends.
struct Served {
    child: Child,
    url: String,
    stderr: std::thread::JoinHandle<String>,
}

fn serve(mut cmd: Command) -> Served {
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let mut seen = String::new();
    let url = loop {
        match lines.next() {
            Some(Ok(l)) => {
                seen.push_str(&l);
                seen.push('\n');
                if let Some(rest) = l.strip_prefix(LIVE_LINE) {
                    break format!("ws://{rest}");
                }
            }
            _ => panic!("no `{LIVE_LINE}…` line on stderr: {seen}"),
        }
    };
    let stderr = std::thread::spawn(move || {
        let mut all = seen;
        for l in lines.map_while(Result::ok) {
            all.push_str(&l);
            all.push('\n');
        }
        all
    });
    Served { child, url, stderr }
}

impl Served {
    /// Waits for the process (up to `limit`): its success, stdout and stderr.
    fn finish(self, limit: Duration) -> (bool, Vec<u8>, String) {
        let out = common::wait_for(self.child, limit).expect("the live run did not end in time");
        (out.status.success(), out.stdout, self.stderr.join().unwrap())
    }
}

/// The server's final line, and client 1's `dropped` and `ignored` counts in it.
fn final_line(stderr: &str) -> (&str, u64, u64) {
    let line = stderr
        .lines()
        .find(|l| l.starts_with("live: foxglove websocket on ") && l.contains(" stopped: "))
        .unwrap_or_else(|| panic!("no final line of the live server: {stderr}"));
    let count = |what: &str| -> u64 {
        let rest = line.split("client 1 (").nth(1).unwrap_or_else(|| panic!("no client 1: {line}"));
        let after = rest.split(&format!(" {what} ")).nth(1).unwrap_or_else(|| panic!("no {what}: {line}"));
        after.split(|c: char| !c.is_ascii_digit()).next().unwrap().parse().unwrap()
    };
    (line, count("dropped"), count("ignored"))
}

/// The check client on `url`; returns once it has subscribed, with the process (its stdout the summary).
fn check_client(url: &str) -> (Child, std::thread::JoinHandle<String>) {
    let mut c = Command::new("python3")
        .arg(common::repo().join(CLIENT))
        .args([url, "check"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(c.stderr.take().unwrap()).lines();
    let mut seen = String::new();
    loop {
        match lines.next() {
            Some(Ok(l)) if l.contains("live_view_client: subscribed") => break,
            Some(Ok(l)) => seen.push_str(&l),
            _ => panic!("the client never subscribed: {seen}"),
        }
    }
    let rest = std::thread::spawn(move || lines.map_while(Result::ok).collect::<Vec<_>>().join("\n"));
    (c, rest)
}

fn client_summary(c: Child, stderr: std::thread::JoinHandle<String>) -> serde_json::Value {
    let out = common::wait_for(c, Duration::from_secs(120)).expect("the client did not end");
    let err = stderr.join().unwrap();
    assert!(out.status.success(), "the client's checks failed: {err}");
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("client summary: {e}: {err}"))
}

/// The chapter-3 scenario over 600 s (3000 steps): a lockstep run long enough (seconds of wall time) for a
/// client started after it to join it.
fn long_run(d: &std::path::Path) -> Command {
    let sc = short_scenario(d, 600.0);
    let mut cmd = Command::new(bin());
    cmd.args(["run", "--config", sc.to_str().unwrap(), "--scheme", "mpc-semi", "--live", "127.0.0.1:0"]).args([
        "--record",
        "off",
        "--out",
        d.join("o").to_str().unwrap(),
    ]);
    cmd
}

#[test]
fn a_client_of_run_live_gets_every_channel_in_order_and_complete_and_survives_bad_messages() {
    if !have_websockets() {
        return;
    }
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let d = scratch("live-run");
    let run = serve(long_run(&d));
    let (client, client_err) = check_client(&run.url);
    let v = client_summary(client, client_err);
    let (ok, _, err) = run.finish(Duration::from_secs(300));
    assert!(ok, "{err}");
    // The channels run.mcap has at --record full: 30 wire keys (truth, clock, summary acknowledgements, the
    // channel's events and summary, and per vehicle measurement, command, tx, rx and summary) and 2 poses.
    assert_eq!(v["advertised"], 32, "{v}");
    assert_eq!(v["subscribed"], 32, "{v}");
    assert_eq!(v["vehicles"], 5);
    assert_eq!(v["measurement_channels"], 5, "{v}");
    let ch = &v["channels"];
    for topic in ["/foxglove/truth", "/foxglove/desired"] {
        assert_eq!(ch[topic]["encoding"], "json");
        // To the end of the run: step 2999 at 599.8 s.
        assert_eq!(ch[topic]["last"], 599_800_000_000u64, "{topic}: {}", ch[topic]);
    }
    assert_eq!(ch["auvtb/t1/plant/3/measurement"]["encoding"], "cbor");
    assert_eq!(ch["auvtb/t1/plant/3/measurement"]["last"], 599_800_000_000u64);
    // It joined a running run and saw a good part of it, every step from its first on.
    assert!(v["steps_seen"].as_u64().unwrap() >= 100, "{v}");
    // The three bad messages were answered and counted; nothing was dropped for a client that reads.
    let (line, dropped, ignored) = final_line(&err);
    assert_eq!((dropped, ignored), (0, 3), "{line}");
    assert!(line.contains("1 clients"), "{line}");
}

#[test]
fn a_client_that_never_reads_holds_up_nothing_and_its_frames_are_dropped() {
    if !have_websockets() {
        return;
    }
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let d = scratch("live-stall");
    let run = serve(long_run(&d));
    let mut stall = Command::new("python3")
        .arg(common::repo().join(CLIENT))
        .args([&run.url, "stall"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(stall.stdout.take().unwrap()).read_line(&mut line).unwrap();
    assert!(line.contains("stalled_after_channels"), "the stalling client did not subscribe: {line:?}");
    let _guard = Guard(vec![stall]);
    let (ok, _, err) = run.finish(Duration::from_secs(300));
    assert!(ok, "the run did not succeed with a client that never reads: {err}");
    assert!(d.join("o/metrics.json").exists());
    let (line, dropped, _) = final_line(&err);
    assert!(dropped > 0, "nothing dropped for a client that never reads: {line}");
}

/// `auvtb plant --realtime --live`: a client subscribed before any unit exists gets the distributed run
/// paced to real time, the same channels as `auvtb run`, every step of the poses (advertised from the start)
/// and every step of each wire channel from the one it was advertised in (or the next) to the last.
#[test]
fn a_client_of_plant_live_gets_the_whole_real_time_run_paced_to_the_clock() {
    if !have_websockets() {
        return;
    }
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let d = scratch("live-plant");
    let scenario = short_scenario(&d, 3.0);
    let scenario = scenario.to_str().unwrap();
    let port = free_port();
    let cfg = client_config(&d, port);
    let cfg = cfg.to_str().unwrap();
    let common = ["--config", scenario, "--scheme", "mpc-semi", "--zenoh", cfg];
    let mut guard = Guard(vec![common::router(port)]);
    let mut plant = Command::new(bin());
    plant.arg("plant").args(common).args(["--realtime", "--live", "127.0.0.1:0", "--json"]);
    plant.args(["--out", d.join("o").to_str().unwrap()]);
    let plant = serve(plant);
    let (client, client_err) = check_client(&plant.url);
    for id in 1..=5 {
        let id = id.to_string();
        let agent = ["agent", "--id", &id, "--barrier-timeout", "0.1"];
        guard.0.push(Command::new(bin()).args(agent).args(common).spawn().unwrap());
    }
    let v = client_summary(client, client_err);
    let (ok, _, err) = plant.finish(Duration::from_secs(300));
    assert!(ok, "{err}");
    assert_eq!(v["advertised"], 32, "{v}");
    assert_eq!(v["measurement_channels"], 5, "{v}");
    let ch = &v["channels"];
    let (steps, last) = (15u64, 2_800_000_000u64);
    for topic in ["/foxglove/truth", "/foxglove/desired"] {
        let c = &ch[topic];
        assert_eq!((c["first"].as_u64(), c["last"].as_u64(), c["count"].as_u64()), (Some(0), Some(last), Some(steps)));
        // 14 ticks of 0.2 s from the first pose to the last: paced by the plant's clock (a lower bound).
        assert!(c["wall_span"].as_f64().unwrap() >= 0.8 * 14.0 * 0.2, "{topic}: {c}");
    }
    for id in 1..=5 {
        let m = &ch[format!("auvtb/t1/plant/{id}/measurement")];
        let first = m["first"].as_u64().unwrap();
        assert!(first <= 200_000_000, "vehicle {id}'s measurements from {first} ns on: {m}");
        assert_eq!(m["last"].as_u64(), Some(last), "{m}");
        assert_eq!(m["count"].as_u64(), Some(steps - first / 200_000_000), "{m}");
    }
    let (line, dropped, ignored) = final_line(&err);
    assert_eq!((dropped, ignored), (0, 3), "{line}");
}

/// `auvtb record --live` serves from the recorder's session: with no plant, the two pose channels, and a
/// clean stop at --max-seconds.
#[test]
fn record_live_serves_and_stops_with_the_recording() {
    if !have_websockets() {
        return;
    }
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let d = scratch("live-record");
    let port = free_port();
    let cfg = client_config(&d, port);
    let _guard = Guard(vec![common::router(port)]);
    let mut rec = Command::new(bin());
    rec.args(["record", "--zenoh", cfg.to_str().unwrap(), "--out", d.join("r.mcap").to_str().unwrap()]).args([
        "--max-seconds",
        "3",
        "--live",
        "127.0.0.1:0",
    ]);
    let rec = serve(rec);
    let (client, client_err) = check_client(&rec.url);
    let v = client_summary(client, client_err);
    let (ok, _, err) = rec.finish(Duration::from_secs(60));
    assert!(ok, "{err}");
    assert_eq!(v["advertised"], 2, "{v}");
    assert!(d.join("r.mcap").exists());
    let (line, _, ignored) = final_line(&err);
    assert_eq!(ignored, 3, "{line}");
}

#[test]
fn a_bad_live_address_is_one_line_and_exit_2() {
    let out = Command::new(bin()).args(["run", "--live", "notanaddress"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("notanaddress") && err.contains("HOST:PORT"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "not one line: {err}");
    // An address already taken: the run refuses before it starts.
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let d = scratch("live-taken");
    let sc = short_scenario(&d, 1.0);
    let out = Command::new(bin())
        .args(["run", "--config", sc.to_str().unwrap(), "--live", &addr, "--out", d.join("o").to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains(&format!("--live {addr}: cannot listen")), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "not one line: {err}");
    assert!(!d.join("o/metrics.json").exists());
}
