//! Trajectory digests: every shipped scenario × every scheme (and the single-leader team over a lossy
//! acoustic profile) run in process, and each run's recording hashed bit for bit against
//! `tests/digests/trajectories.txt`.
//!
//! A refactor must leave every digest unchanged. A change that is meant to alter trajectories re-records
//! them: `AUVTB_BLESS_DIGESTS=1 cargo test --workspace --test digests`, and the diff of the file shows which runs moved.

use auv_agents::SchemeKind;
use auv_testbed::config::{DEFAULT_SCENARIO, Scenario};
use auv_testbed::runner;
use std::path::{Path, PathBuf};

const RECORDED: &str = "tests/digests/trajectories.txt";

/// FNV-1a, 64 bit: a fixed, dependency-free hash of the recording's f64 bit patterns.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for x in b {
            self.0 ^= u64::from(*x);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn f64s<'a>(&mut self, xs: impl IntoIterator<Item = &'a f64>) {
        for x in xs {
            self.bytes(&x.to_bits().to_le_bytes());
        }
    }
}

/// One line of the digest file: `scenario scheme links digest`, or the refusal's text instead of a digest.
fn digest_line(label: &str, text: &str, scheme: SchemeKind, links: Option<&str>) -> String {
    let mut sc = Scenario::parse(text).expect("a shipped scenario parses");
    if let Some(p) = links {
        sc.links.profile = p.to_string();
    }
    let result =
        sc.resolve(Some(scheme)).map_err(|e| e.to_string()).and_then(|r| runner::run(&r).map_err(|e| e.to_string()));
    let tail = match result {
        Ok(out) => {
            let mut h = Fnv::new();
            for s in &out.recording.samples {
                h.f64s([&s.t]);
                for x in &s.truth {
                    h.f64s(x.iter());
                }
                for x in &s.reference {
                    h.f64s(x.iter());
                }
                for u in &s.command {
                    h.f64s(u.iter());
                }
            }
            h.bytes(format!("{:?}", out.failure).as_bytes());
            format!("{:016x} {} samples", h.0, out.recording.samples.len())
        }
        Err(e) => format!("refused: {e}"),
    };
    format!("{label} {} {} {tail}", scheme.name(), links.unwrap_or("-"))
}

fn scenarios() -> Vec<(String, String)> {
    let mut files: Vec<PathBuf> = ["configs/thesis", "configs/hil", "configs/experiments"]
        .iter()
        .flat_map(|d| std::fs::read_dir(d).expect("configs directory").map(|e| e.expect("dir entry").path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    let mut out = vec![("embedded-default".to_string(), DEFAULT_SCENARIO.to_string())];
    for f in files {
        let label = f.file_stem().and_then(|s| s.to_str()).expect("file name").to_string();
        out.push((label, std::fs::read_to_string(&f).expect("read scenario")));
    }
    out
}

#[test]
fn trajectories_match_the_recorded_digests() {
    let mut jobs: Vec<(String, String, SchemeKind, Option<&str>)> = Vec::new();
    for (label, text) in scenarios() {
        for k in SchemeKind::ALL {
            jobs.push((label.clone(), text.clone(), *k, None));
        }
    }
    let single = std::fs::read_to_string("configs/thesis/ch3-single-leader.toml").expect("single-leader scenario");
    for k in SchemeKind::ALL {
        jobs.push(("ch3-single-leader".into(), single.clone(), *k, Some("evologics-s2c-im")));
    }
    let workers = std::thread::available_parallelism().map_or(2, |n| n.get()).min(4);
    let mut lines = vec![String::new(); jobs.len()];
    std::thread::scope(|s| {
        let chunks: Vec<_> =
            lines.chunks_mut(jobs.len().div_ceil(workers)).zip(jobs.chunks(jobs.len().div_ceil(workers))).collect();
        for (out, js) in chunks {
            s.spawn(move || {
                for (o, (label, text, k, links)) in out.iter_mut().zip(js) {
                    *o = digest_line(label, text, *k, *links);
                }
            });
        }
    });
    let actual = lines.join("\n") + "\n";
    if std::env::var_os("AUVTB_BLESS_DIGESTS").is_some() {
        std::fs::create_dir_all(Path::new(RECORDED).parent().expect("parent")).expect("mkdir");
        std::fs::write(RECORDED, &actual).expect("write digests");
        return;
    }
    let recorded = std::fs::read_to_string(RECORDED)
        .expect("tests/digests/trajectories.txt is missing: record it with AUVTB_BLESS_DIGESTS=1");
    let differ: Vec<String> = recorded
        .lines()
        .zip(actual.lines())
        .filter(|(a, b)| a != b)
        .map(|(a, b)| format!("  recorded {a}\n  now      {b}"))
        .collect();
    assert!(
        differ.is_empty() && recorded.lines().count() == actual.lines().count(),
        "{} of {} runs changed trajectory (re-record with AUVTB_BLESS_DIGESTS=1 only if the change is meant):\n{}",
        differ.len(),
        jobs.len(),
        differ.join("\n")
    );
}
