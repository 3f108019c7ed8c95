//! Helpers shared by the integration tests: the `auvtb` binary and the repository's files, scratch
//! directories, and for the end-to-end tests that start real `auvtb` processes, routers, clients and plants.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Kills and reaps its processes when dropped (a failing test leaves nothing running).
pub struct Guard(pub Vec<Child>);

impl Drop for Guard {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The `auvtb` binary cargo built for the tests.
pub fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_auvtb")
}

/// The repository's root (configs/, docs/, tests/interop/ …).
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// [`bin`], or `$AUVTB_BIN` where it is set: a test run where the build tree is not available (the HIL
/// tests inside the QEMU guest) points at the binary.
pub fn bin_or_env() -> PathBuf {
    std::env::var_os("AUVTB_BIN").map_or_else(|| PathBuf::from(bin()), PathBuf::from)
}

/// [`repo`], or `$AUVTB_REPO` where it is set (as [`bin_or_env`], for the configs).
pub fn repo_or_env() -> PathBuf {
    std::env::var_os("AUVTB_REPO").map_or_else(repo, PathBuf::from)
}

/// The text of `path`; a failure names the file.
pub fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The text of the repository's file `relative` (`"configs/thesis/ch3-nominal.toml"`).
pub fn read_repo(relative: &str) -> String {
    read(&repo().join(relative))
}

/// A path of this test process's own under the temporary directory, for `name`, with nothing there (what
/// an earlier run left is removed): for a command that must create it itself.
pub fn fresh(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("auvtb-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// An empty scratch directory of this test process's own for `name` ([`fresh`], created).
pub fn scratch(name: &str) -> PathBuf {
    let d = fresh(name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

pub fn client_config(dir: &Path, port: u16) -> PathBuf {
    let p = dir.join("client.json5");
    std::fs::write(
        &p,
        format!(
            "{{ mode: \"client\", connect: {{ endpoints: [\"tcp/127.0.0.1:{port}\"], timeout_ms: 30000, retry: {{ period_init_ms: 100, period_max_ms: 1000 }} }}, scouting: {{ multicast: {{ enabled: false }}, delay: 0 }} }}"
        ),
    )
    .unwrap();
    p
}

/// The chapter-3 scenario cut to `seconds` (metrics window included), written into `dir`.
pub fn short_scenario(dir: &Path, seconds: f64) -> PathBuf {
    let text = read_repo("configs/thesis/ch3-nominal.toml")
        .replace("duration = 40.0", &format!("duration = {seconds:?}"))
        .replace("window = [0.0, 40.0]", &format!("window = [0.0, {seconds:?}]"));
    let path = dir.join("short.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// Vehicle `id`'s runs of missed ticks `(first, last)` (steps whose command a real-time plant held), from
/// metrics.json's `network.missed_runs`.
pub fn missed_runs(m: &serde_json::Value, id: u64) -> Vec<(u64, u64)> {
    m["network"]["missed_runs"]
        .as_array()
        .expect("missed_runs")
        .iter()
        .filter(|r| r[0].as_u64() == Some(id))
        .map(|r| (r[1].as_u64().unwrap(), r[2].as_u64().unwrap()))
        .collect()
}

/// A real-time plant whose stderr is read as it comes, so that a test acts a fixed time into the run
/// itself, not into the process: before its clock starts the plant waits for every unit, and on a loaded
/// machine that alone can take longer than the test's offsets.
pub struct RealtimePlant {
    pub child: Child,
    started: std::sync::mpsc::Receiver<()>,
    stderr: std::thread::JoinHandle<String>,
}

/// The line the plant prints when every unit is present and its real-time clock starts.
pub const STARTED: &str = "real-time run of";

impl RealtimePlant {
    pub fn spawn(scenario: &str, cfg: &str, out: &Path) -> Self {
        let mut child = Command::new(bin())
            .args(["plant", "--realtime", "--scheme", "mpc-semi", "--config", scenario, "--zenoh", cfg, "--json"])
            .args(["--out", out.to_str().unwrap()])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let err = child.stderr.take().unwrap();
        let (tx, started) = std::sync::mpsc::channel();
        let stderr = std::thread::spawn(move || {
            use std::io::BufRead;
            let mut all = String::new();
            for line in std::io::BufReader::new(err).lines().map_while(Result::ok) {
                if line.contains(STARTED) {
                    let _ = tx.send(());
                }
                all.push_str(&line);
                all.push('\n');
            }
            all
        });
        Self { child, started, stderr }
    }

    /// Blocks until the plant's clock has started (every unit present).
    pub fn wait_started(&self) {
        self.started
            .recv_timeout(Duration::from_secs(60))
            .expect("the plant did not start its run within 60 s of being spawned");
    }

    /// Waits for the plant to end, up to `limit`: its exit status, stdout and stderr.
    pub fn finish(self, limit: Duration) -> Option<(std::process::ExitStatus, Vec<u8>, String)> {
        let out = wait_for(self.child, limit)?;
        let err = self.stderr.join().unwrap_or_default();
        Some((out.status, out.stdout, err))
    }
}

/// Waits for `child` up to `limit`; `None` if it is still running then (it is killed).
pub fn wait_for(mut child: Child, limit: Duration) -> Option<Output> {
    let until = Instant::now() + limit;
    while Instant::now() < until {
        if child.try_wait().unwrap().is_some() {
            return Some(child.wait_with_output().unwrap());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = child.kill();
    let _ = child.wait();
    None
}

/// `auvtb router ARGS`, to be given its stderr (and environment) and spawned: a router on a kit's own
/// config (`--zenoh FILE`) is `router_command(&["--zenoh", cfg])`.
pub fn router_command(args: &[&str]) -> Command {
    let mut c = Command::new(bin());
    c.arg("router").args(args);
    c
}

/// `auvtb router` listening on `endpoint` (`tcp/127.0.0.1:7447`), its stderr discarded.
pub fn router_at(endpoint: &str) -> Child {
    router_command(&["--listen", endpoint]).stderr(Stdio::null()).spawn().unwrap()
}

/// `auvtb router` listening on tcp/127.0.0.1:`port`.
pub fn router(port: u16) -> Child {
    router_at(&format!("tcp/127.0.0.1:{port}"))
}

/// The rest of a process's stderr, read as it comes by a thread of its own: a child whose stderr pipe nobody
/// reads blocks once the pipe (64 KiB) is full, and a test that waits for it to end would wait for ever.
pub struct StderrLines(std::thread::JoinHandle<Vec<String>>);

impl StderrLines {
    /// Drains `stderr` from now on.
    pub fn drain(lines: std::io::Lines<std::io::BufReader<std::process::ChildStderr>>) -> Self {
        Self(std::thread::spawn(move || lines.map_while(Result::ok).collect()))
    }

    /// Every line after the ones already consumed, once the process has closed its stderr (ended).
    pub fn rest(self) -> Vec<String> {
        self.0.join().unwrap_or_default()
    }
}

/// Starts `auvtb record ARGS` and waits until it reports that its router has its subscription; returns the
/// process and the rest of its stderr.
pub fn recorder(args: &[&str]) -> (Child, StderrLines) {
    use std::io::BufRead;
    let mut child = Command::new(bin()).arg("record").args(args).stderr(Stdio::piped()).spawn().unwrap();
    let mut lines = std::io::BufReader::new(child.stderr.take().unwrap()).lines();
    let ready = lines.by_ref().map_while(Result::ok).any(|l| l.starts_with("recording team "));
    assert!(ready, "auvtb record {args:?} never reported that it records");
    (child, StderrLines::drain(lines))
}

/// Waits until the unit `role` `id` of team t1 has joined the router that `zenoh_config` (a client config)
/// connects to: its liveliness token `auvtb/t1/alive/<role>/<id>` answers. A test that needs a unit up
/// before its next step waits for the unit itself, not for a guessed time (a unit declares its token only
/// once its controller is designed, which a debug build under load may take seconds to do).
pub fn wait_until_alive(zenoh_config: &Path, role: &str, id: u16) {
    let key = format!("auvtb/t1/alive/{role}/{id}");
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().unwrap();
    rt.block_on(async {
        let config = zenoh::Config::from_file(zenoh_config).expect("the test's zenoh client config");
        let session = zenoh::open(config).await.expect("a zenoh session to the test's router");
        let deadline = Instant::now() + Duration::from_secs(300);
        loop {
            let replies = session.liveliness().get(&key).await.expect("a liveliness query");
            if replies.recv_async().await.is_ok() {
                break;
            }
            assert!(Instant::now() < deadline, "{key} never appeared on the router");
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        session.close().await.expect("closing the test's zenoh session");
    });
}

/// The environment variable that lets a test whose prerequisite is missing skip instead of failing.
pub const ALLOW_SKIPS: &str = "AUVTB_ALLOW_SKIPS";

/// A test's prerequisite is missing: a failure naming it (and the fix), unless the run allows skips
/// (`AUVTB_ALLOW_SKIPS=1`, which `tests/run-all.sh` then announces on its own stderr, where CI sees it:
/// the `skipped:` line printed here is test output, which `cargo test` captures for a passing test).
pub fn missing_prerequisite(what: &str, fix: &str) {
    let allowed = std::env::var(ALLOW_SKIPS).is_ok_and(|v| v == "1");
    assert!(allowed, "{what} ({fix}; or set {ALLOW_SKIPS}=1 to let this test skip)");
    eprintln!("skipped: {what} ({fix})");
}
