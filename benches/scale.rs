//! Scale: the 40 s ring scenario at N = 5, 20, 50, 100, 200 vehicles, in process (`--in-process-direct`)
//! and over the embedded Zenoh (`--record off`), per scheme, each run a child `auvtb` whose peak RSS is taken
//! from `wait4`. Prints one table: median wall times, (Zenoh)/(in process), the per-step cost of each, the
//! growth exponent of the Zenoh per-step cost between consecutive N, peak RSS, and whether the trajectories
//! are byte-identical; then 20 vehicles as separate processes (router, plant, 20 agents).
//!
//! `cargo bench --bench scale` (release build). `SCALE_N=5,20,100`, `SCALE_SCHEMES=mpc-semi,lqr-distributed`
//! and `SCALE_REPS=3` choose what runs. The scenarios use the default `[control.mpc] coupling = "graph"`,
//! whose design-time coupling search (spectral radii of the 9N-state team loop, by Arnoldi on its non-zeros)
//! is part of each run's wall time.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

const BIN: &str = env!("CARGO_BIN_EXE_auvtb");

/// The ring scenario of `n` vehicles, 2 m apart across track, every vehicle pinned.
fn ring(n: usize, coupling: &str) -> String {
    let base = include_str!("../configs/thesis/ch3-nominal.toml");
    let head = base.split("[[team.vehicles]]").next().unwrap_or_default();
    let tail = &base[base.find("[leader]").unwrap_or(base.len())..];
    let mut s = head
        .replace("leader_gains = [1.0, 1.0, 1.0, 1.0, 1.0]", &format!("leader_gains = [{}]", vec!["1.0"; n].join(", ")))
        .replace("name = \"ch3-nominal\"", &format!("name = \"ring{n}\""));
    for i in 1..=n {
        s.push_str(&format!("[[team.vehicles]]\nid = {i}\ninitial = [0.2, 0.3, 0.1, 0.0, 0.0, 0.0]\n"));
    }
    s.push_str("[formation]\nanchor = { vehicle = 1, offset = [0.0, 0.0, 0.0] }\npairs = [\n");
    for i in 1..n {
        s.push_str(&format!("  {{ from = {i}, to = {}, offset = [0.0, -2.0, 0.0] }},\n", i + 1));
    }
    s.push_str(&format!("  {{ from = {n}, to = 1, offset = [0.0, {}.0, 0.0] }},\n]\n", 2 * (n - 1)));
    s.push_str(&format!("[control.mpc]\ncoupling = \"{coupling}\"\n\n"));
    s.push_str(tail);
    s
}

/// Runs `auvtb` with `args` and returns (wall time [s], peak RSS [MB]).
#[expect(clippy::zombie_processes, reason = "the child is reaped by wait4, which also gives its rusage")]
fn timed(args: &[&str]) -> (f64, f64) {
    let t = Instant::now();
    let child = Command::new(BIN).args(args).stdout(std::process::Stdio::null()).spawn().expect("auvtb");
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: rusage is plain data, zero-initialised; wait4 fills it for our own child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: pid is our child's, status and usage point to live locals.
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(r, pid, "wait4");
    assert!(libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0, "auvtb {args:?} failed");
    (t.elapsed().as_secs_f64(), usage.ru_maxrss as f64 / 1024.0)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn list<T: std::str::FromStr>(var: &str, default: &str) -> Vec<T> {
    std::env::var(var)
        .unwrap_or_else(|_| default.to_string())
        .split(',')
        .filter_map(|x| x.trim().parse().ok())
        .collect()
}

fn same_trajectories(a: &Path, b: &Path) -> bool {
    std::fs::read(a.join("trajectories.csv")).ok() == std::fs::read(b.join("trajectories.csv")).ok()
}

fn main() {
    // `cargo bench` passes --bench; nothing else is taken.
    let ns: Vec<usize> = list("SCALE_N", "5,20,50,100,200");
    let schemes: Vec<String> = list("SCALE_SCHEMES", "mpc-semi,lqr-distributed");
    let reps: usize = list("SCALE_REPS", "3").first().copied().unwrap_or(3).max(1);
    let dir = std::env::temp_dir().join(format!("auvtb-scale-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    let steps = 200.0;
    println!(
        "| scheme | N | in process [s] | over Zenoh [s] | ratio | per step in process / over Zenoh [ms] | Zenoh growth | peak RSS in process / Zenoh [MB] | identical |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for scheme in &schemes {
        let mut last: Option<(usize, f64)> = None;
        for &n in &ns {
            let cfg = dir.join(format!("ring{n}.toml"));
            std::fs::write(&cfg, ring(n, "graph")).expect("scenario");
            let cfg_s = cfg.to_str().unwrap_or_default();
            let (outd, outz) = (dir.join(format!("{scheme}-{n}-d")), dir.join(format!("{scheme}-{n}-z")));
            let (mut td, mut tz, mut rd, mut rz) = (Vec::new(), Vec::new(), 0.0f64, 0.0f64);
            let run = |mode: &[&str], out: &Path| {
                let base = ["run", "--config", cfg_s, "--scheme", scheme, "--out", out.to_str().unwrap_or_default()];
                timed(&[&base[..], mode].concat())
            };
            for _ in 0..reps {
                let (t, r) = run(&["--in-process-direct"], &outd);
                td.push(t);
                rd = rd.max(r);
                let (t, r) = run(&["--record", "off"], &outz);
                tz.push(t);
                rz = rz.max(r);
            }
            let (d, z) = (median(td), median(tz));
            let growth = match last {
                Some((n0, z0)) => format!("N^{:.2}", ((z / steps) / (z0 / steps)).ln() / (n as f64 / n0 as f64).ln()),
                None => "—".to_string(),
            };
            last = Some((n, z));
            println!(
                "| {scheme} | {n} | {d:.2} | {z:.2} | {:.2} | {:.1} / {:.1} | {growth} | {rd:.0} / {rz:.0} | {} |",
                z / d,
                1e3 * d / steps,
                1e3 * z / steps,
                if same_trajectories(&outd, &outz) { "yes" } else { "NO" }
            );
        }
    }
    separate_processes(&dir, 20);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `n` agents as separate processes: a router, the plant (channel as its task) and one process per agent.
fn separate_processes(dir: &Path, n: usize) {
    let cfg = dir.join(format!("ring{n}-p.toml"));
    std::fs::write(&cfg, ring(n, "thesis")).expect("scenario");
    let port = std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).expect("port");
    let zcfg = dir.join("client.json5");
    std::fs::write(
        &zcfg,
        format!(
            "{{ mode: \"client\", connect: {{ endpoints: [\"tcp/127.0.0.1:{port}\"], timeout_ms: 30000, retry: {{ period_init_ms: 100, period_max_ms: 1000 }} }}, scouting: {{ multicast: {{ enabled: false }}, delay: 0 }} }}"
        ),
    )
    .expect("zenoh config");
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut children = vec![
        Command::new(BIN)
            .args(["router", "--listen", &endpoint])
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("router"),
    ];
    let (cfg_s, z) = (cfg.to_str().unwrap_or_default(), zcfg.to_str().unwrap_or_default());
    let t = Instant::now();
    for id in 1..=n {
        let id = id.to_string();
        children.push(
            Command::new(BIN)
                .args([
                    "agent",
                    "--id",
                    &id,
                    "--config",
                    cfg_s,
                    "--scheme",
                    "mpc-semi",
                    "--zenoh",
                    z,
                    "--barrier-timeout",
                    "60",
                ])
                .spawn()
                .expect("agent"),
        );
    }
    let out = dir.join("procs");
    let (wall, rss) = timed(&[
        "plant",
        "--config",
        cfg_s,
        "--scheme",
        "mpc-semi",
        "--zenoh",
        z,
        "--record",
        "off",
        "--barrier-timeout",
        "60",
        "--out",
        out.to_str().unwrap_or_default(),
    ]);
    let total = t.elapsed().as_secs_f64();
    for mut c in children {
        let _ = c.kill();
        let _ = c.wait();
    }
    println!(
        "\nmpc-semi, {n} vehicles as {} separate processes: plant {wall:.2} s (from the agents' start {total:.2} s, design in every process), plant peak RSS {rss:.0} MB",
        n + 2
    );
}
