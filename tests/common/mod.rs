//! Helpers shared by the end-to-end tests that start real `auvtb` processes.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Child;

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

pub fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_auvtb")
}

pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("auvtb-dist-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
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
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/thesis/ch3-nominal.toml"))
        .unwrap()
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
