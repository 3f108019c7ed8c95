//! Chaos tests of the distributed runtime, bounded in time and on loopback only: the plant killed mid-run,
//! an agent paused, the router restarted, and a total outage of the acoustic channel.

mod common;

use common::{Guard, RealtimePlant, bin, client_config, free_port, missed_runs, scratch, short_scenario, wait_for};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// One chaos run at a time (each starts seven processes on two cores).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Agent `id`, its stderr going to `<dir>/agent<id>.err` (a file, so that warnings can never fill a pipe and
/// block it).
fn agent(dir: &Path, id: u32, scenario: &str, cfg: &str, barrier: &str) -> Child {
    agent_with(dir, id, scenario, cfg, barrier, "30")
}

/// [`agent`] with its start-up timeout (the CLI's default is 30 s).
fn agent_with(dir: &Path, id: u32, scenario: &str, cfg: &str, barrier: &str, startup: &str) -> Child {
    let err = std::fs::File::create(dir.join(format!("agent{id}.err"))).unwrap();
    Command::new(bin())
        .args(["agent", "--id", &id.to_string(), "--scheme", "mpc-semi", "--config", scenario, "--zenoh", cfg])
        .args(["--barrier-timeout", barrier, "--startup-timeout", startup])
        .stdout(Stdio::null())
        .stderr(err)
        .spawn()
        .unwrap()
}

fn signal(child: &Child, sig: i32) {
    // SAFETY: kill(2) on a child we spawned and have not reaped.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
}

fn count(runs: &[(u64, u64)]) -> u64 {
    runs.iter().map(|(a, b)| b - a + 1).sum()
}

fn finite_metrics(m: &serde_json::Value) {
    let metrics = m["metrics"].as_object().expect("metrics");
    for (k, v) in metrics {
        if let Some(x) = v.as_f64() {
            assert!(x.is_finite(), "metric {k} = {x}");
        }
    }
}

/// The plant-gone grace as the book documents it: the `plant gone` row of docs/wire.md's timer table
/// (`| plant gone (…) | 5 s, then … |`), in seconds.
fn documented_grace() -> f64 {
    let wire = common::read_repo("docs/wire.md");
    let row = wire.lines().find(|l| l.starts_with("| plant gone")).expect("docs/wire.md has the plant-gone timer");
    let value = row.split('|').nth(2).expect("a value column").trim();
    value.split(' ').next().and_then(|v| v.parse().ok()).unwrap_or_else(|| panic!("no seconds in {row:?}"))
}

/// How long past the grace an agent may take to exit. The router sees a killed plant's connection close at
/// once (the kernel closes its socket), the token's withdrawal reaches the agents in milliseconds, and after
/// the grace an agent's timer fires and it exits: what can add up to seconds is five debug processes waiting
/// for two loaded cores, which this allows for. An agent that ignored the withdrawal would wait out its own
/// deadline (start-up + barrier: 60.1 s here) and say "nothing from the plant" instead.
const EXIT_SLACK_S: f64 = 5.0;

/// The plant is killed (SIGKILL) 3 s into a real-time run: every agent notices that the plant's liveliness
/// token is gone and exits non-zero with a message naming the cause and the documented 5 s grace, no sooner
/// than the grace after the kill and within it plus [`EXIT_SLACK_S`].
#[test]
fn a_killed_plant_ends_every_agent_with_a_clear_error() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let grace = documented_grace();
    let d = scratch("chaos-plant");
    let scenario = short_scenario(&d, 30.0);
    let scenario = scenario.to_str().unwrap();
    let port = free_port();
    let cfg = client_config(&d, port);
    let cfg = cfg.to_str().unwrap();
    let _router = Guard(vec![common::router(port)]);
    // A long start-up timeout, so that only the grace can end an agent within the bound below.
    let agents: Vec<Child> = (1..=5).map(|id| agent_with(&d, id, scenario, cfg, "0.1", "60")).collect();
    let plant = RealtimePlant::spawn(scenario, cfg, &d.join("o"));
    plant.wait_started();
    let mut plant = Guard(vec![plant.child]);
    std::thread::sleep(Duration::from_secs(3));
    let plant_child = &mut plant.0[0];
    assert!(plant_child.try_wait().unwrap().is_none(), "the plant ended before it was killed");
    plant_child.kill().unwrap();
    let _ = plant_child.wait();
    let killed = Instant::now();
    let limit = Duration::from_secs_f64(grace + EXIT_SLACK_S);
    let mut ended = Vec::new();
    for (i, a) in agents.into_iter().enumerate() {
        let left = limit.saturating_sub(killed.elapsed());
        let out = wait_for(a, left).unwrap_or_else(|| {
            panic!("agent {} still running {limit:?} after the plant died (grace {grace} s)", i + 1)
        });
        ended.push(killed.elapsed().as_secs_f64());
        let err = std::fs::read_to_string(d.join(format!("agent{}.err", i + 1))).unwrap();
        assert!(!out.status.success(), "agent {} exited 0 after the plant died", i + 1);
        let last = err.trim().lines().last().unwrap_or_default();
        assert!(last.starts_with("error: ") && last.contains("the plant left"), "agent {}: {err}", i + 1);
        assert!(
            last.contains(&format!("withdrawn {grace}s ago")),
            "agent {} does not name the {grace} s grace: {last}",
            i + 1
        );
    }
    // A lower bound, not a performance assert: the grace runs from the withdrawal, which follows the kill.
    // (The withdrawal can precede `killed` by the instant `wait` takes to return: 0.25 s covers it.)
    let first = ended.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(first >= grace - 0.25, "an agent ended {first:.2} s after the kill, before the {grace} s grace");
    println!("every agent ended {:.1} s after the plant was killed", killed.elapsed().as_secs_f64());
}

/// Agent 3 is paused (SIGSTOP) for 5 s of a 12 s real-time run, then continued: the others keep their ticks,
/// the plant holds vehicle 3's command for about 25 ticks, and agent 3 catches up with the plant's newest
/// step instead of replaying the stale ones, so it is on time again well before the end.
#[test]
fn a_paused_agent_rejoins_at_the_current_tick() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let d = scratch("chaos-pause");
    let scenario = short_scenario(&d, 12.0);
    let scenario = scenario.to_str().unwrap();
    let port = free_port();
    let cfg = client_config(&d, port);
    let cfg = cfg.to_str().unwrap();
    let _router = Guard(vec![common::router(port)]);
    let agents = Guard((1..=5).map(|id| agent(&d, id, scenario, cfg, "0.1")).collect());
    let plant = RealtimePlant::spawn(scenario, cfg, &d.join("o"));
    plant.wait_started();
    std::thread::sleep(Duration::from_millis(2500));
    signal(&agents.0[2], libc::SIGSTOP);
    std::thread::sleep(Duration::from_secs(5));
    signal(&agents.0[2], libc::SIGCONT);
    let (status, stdout, err) = plant.finish(Duration::from_secs(60)).expect("the plant did not finish");
    assert!(status.success(), "{err}");
    let m: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
    assert_eq!(m["status"], "completed");
    assert_eq!(m["stats"]["steps"], 60);
    finite_metrics(&m);
    let net = &m["network"];
    let third = missed_runs(&m, 3);
    let n3 = count(&third);
    assert!((18..=40).contains(&n3), "vehicle 3 missed {n3} ticks: {net}");
    let last = third.last().unwrap().1;
    assert!(last <= 52, "vehicle 3 still missing its ticks at step {last} of 60: {net}");
    for id in [1, 2, 4, 5] {
        let n = count(&missed_runs(&m, id));
        assert!(n <= 6, "vehicle {id} missed {n} ticks while vehicle 3 was paused: {net}");
    }
    assert_eq!(net["missing_summaries"], 0, "{net}");
    println!("vehicle 3 missed {n3} ticks in runs {third:?}; skipped steps {}", net["skipped_steps"]);
}

/// The router is killed 3 s into a 20 s real-time run and restarted on the same port 2 s later: the
/// clients reconnect, the agents catch up with the plant's current step, and the run completes with
/// every summary, the outage visible as held commands.
#[test]
fn a_restarted_router_is_survived() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let d = scratch("chaos-router");
    let scenario = short_scenario(&d, 20.0);
    let scenario = scenario.to_str().unwrap();
    let port = free_port();
    let cfg = client_config(&d, port);
    let cfg = cfg.to_str().unwrap();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut routers = Guard(vec![common::router_at(&endpoint)]);
    let _agents = Guard((1..=5).map(|id| agent(&d, id, scenario, cfg, "0.1")).collect());
    let plant = RealtimePlant::spawn(scenario, cfg, &d.join("o"));
    plant.wait_started();
    std::thread::sleep(Duration::from_secs(3));
    let first = &mut routers.0[0];
    first.kill().unwrap();
    let _ = first.wait();
    std::thread::sleep(Duration::from_secs(2));
    routers.0.push(common::router_at(&endpoint));
    let (status, stdout, err) = plant.finish(Duration::from_secs(90)).expect("the plant did not finish");
    assert!(status.success(), "{err}");
    let m: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
    assert_eq!(m["status"], "completed", "{err}");
    assert_eq!(m["stats"]["steps"], 100);
    finite_metrics(&m);
    let net = &m["network"];
    assert_eq!(net["missing_summaries"], 0, "{net}");
    // The outage shows as held commands for every vehicle, and every vehicle commands again after it.
    for id in 1..=5 {
        let runs = missed_runs(&m, id);
        assert!(count(&runs) >= 5, "vehicle {id}: no held commands during a 2 s router outage: {net}");
        assert!(runs.last().unwrap().1 <= 90, "vehicle {id} never recovered: {net}");
    }
    assert!(d.join("o").join("metrics.json").exists());
    println!("router restart: network {net}");
}

/// A 10 s total outage of the acoustic channel (every link, t = 10–20 s) over the embedded Zenoh: no NaN,
/// no stall, the formation recovers — single-leader team, so the unpinned vehicles depend on the links.
/// Offset-free tracking is on: without it the unpinned vehicles, which do not know x^*, cannot resist the
/// 4 N current and the thesis's formulation loses this team even on ideal links (FORMATION_NOTES.md).
#[test]
fn a_total_link_outage_is_survived_and_the_formation_recovers() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let d = scratch("chaos-outage");
    let ideal = common::read_repo("configs/links/ideal.toml");
    let outage = d.join("outage.toml");
    std::fs::write(
        &outage,
        ideal.replace("name = \"ideal\"", "name = \"ideal-outage\"") + "\n[[outages]]\nstart = 10.0\nend = 20.0\n",
    )
    .unwrap();
    let text = common::read_repo("configs/thesis/ch3-single-leader.toml").replace("duration = 40.0", "duration = 50.0");
    let text =
        text.replace("window = [0.0, 40.0]", "window = [0.0, 50.0]") + "\n[control.offset_free]\nenabled = true\n";
    let scenario = d.join("single-leader-50.toml");
    std::fs::write(&scenario, text).unwrap();
    let run = |links: &Path, name: &str| {
        let out = Command::new(bin())
            .args(["run", "--config", scenario.to_str().unwrap(), "--scheme", "game-decentralized", "--json"])
            .args(["--links", links.to_str().unwrap(), "--out", d.join(name).to_str().unwrap()])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let m: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(m["status"], "completed", "{m}");
        finite_metrics(&m);
        let csv = std::fs::read_to_string(d.join(name).join("trajectories.csv")).unwrap();
        (m, final_errors(&csv))
    };
    let (base, e_base) = run(&common::repo().join("configs/links/ideal.toml"), "ideal");
    let (cut, e_cut) = run(&outage, "outage");
    let links = &cut["links"];
    println!("final errors: ideal {e_base:?}, outage {e_cut:?}; links {}", links["totals"]);
    // Each agent broadcasts a share every step, heard by the 4 others: 20 directed links × 50 steps of outage.
    let lost = links["totals"]["dropped"]["outage"].as_u64().expect("outage drops");
    assert_eq!(lost, 1000, "shares lost to the outage: {}", links["totals"]);
    assert_eq!((e_base.len(), e_cut.len()), (5, 5), "one final error per vehicle in each run");
    for (i, (a, b)) in e_base.iter().zip(&e_cut).enumerate() {
        assert!(*b <= a + 0.05, "vehicle {}: final error {b:.3} m after the outage vs {a:.3} m without", i + 1);
    }
    let (jb, jc) = (base["metrics"]["j_x"].as_f64().unwrap(), cut["metrics"]["j_x"].as_f64().unwrap());
    // Measured 2.459 without and 2.597 with the outage (+5.6 %): the agents ride through 10 s blind on their
    // last shares and the offset-free observer. A quarter more is the bound; the outage must cost something
    // (an outage that never reached the controllers would leave J_x unchanged to the digit).
    assert!(jc <= 1.25 * jb, "J_x {jc} with the outage vs {jb} without (measured +5.6 %, bound +25 %)");
    assert!(jc > jb, "J_x {jc} with a 10 s outage is not above {jb} without: the outage reached no controller");
}

/// Each vehicle's final position error ‖p − p_ref‖ from trajectories.csv (the last step's rows).
fn final_errors(csv: &str) -> Vec<f64> {
    let rows: Vec<Vec<f64>> =
        csv.lines().skip(1).map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect()).collect();
    let t_end = rows.last().unwrap()[0];
    rows.iter().filter(|r| r[0] == t_end).map(|r| ((r[2] - r[8]).powi(2) + (r[3] - r[9]).powi(2)).sqrt()).collect()
}
