//! Trajectory digests: every shipped scenario × every scheme (and the single-leader team over a lossy
//! acoustic profile) run in process, and each run's recording hashed bit for bit against
//! `tests/digests/trajectories.txt`, where each digest stands beside the run's J_x and final
//! Σ_i ‖pose error‖, so that a changed digest says by how much the run moved.
//!
//! A refactor must leave every digest unchanged. A digest that changed while J_x and the final error stayed
//! within 1e-9 relative is round-off (reordered floating-point sums) and passes, named in the output; any
//! larger change fails, showing the recorded and the new line and the relative change of J_x. A change that
//! is meant to alter trajectories re-records them: `AUVTB_BLESS_DIGESTS=1 cargo test --workspace --test
//! digests` rewrites the file and then fails listing every line it changed, old → new with ΔJ_x (so the
//! variable cannot be left set by accident: a blessing run that changed something never passes); run again
//! without it. A refused run (its scenario no longer resolves) is never a digest: it fails, blessed or not.

mod common;

use auv_agents::SchemeKind;
use auv_plant::metrics::wrap_angle;
use auv_testbed::config::{DEFAULT_SCENARIO, Scenario};
use auv_testbed::runner;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const RECORDED: &str = "tests/digests/trajectories.txt";

/// Relative change of J_x (and of the final error) up to which a changed digest is round-off.
const ROUND_OFF: f64 = 1e-9;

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

/// What one run gave.
#[derive(Debug, Clone, PartialEq)]
enum Outcome {
    /// The scenario did not resolve or the run did not start: the reason.
    Refused(String),
    /// The run's digest, its number of samples, J_x (None: the run stopped early, no measures) and
    /// Σ_i ‖pose error‖ at the last sample (heading wrapped).
    Ran { digest: u64, samples: usize, j_x: Option<f64>, final_error: f64 },
    /// A line of the older format (digest and samples only): it must match exactly, and the next blessing
    /// adds J_x and the final error.
    Legacy { digest: u64, samples: usize },
}

impl Outcome {
    /// The part of the line after the run's key. Numbers in Rust's shortest round-trip form, so that a
    /// line read back gives the same bits.
    fn text(&self) -> String {
        match self {
            Outcome::Refused(e) => format!("refused: {e}"),
            Outcome::Ran { digest, samples, j_x, final_error } => {
                let j = j_x.map_or("-".to_string(), |j| format!("{j:?}"));
                format!("{digest:016x} {samples} samples J_x {j} final {final_error:?}")
            }
            Outcome::Legacy { digest, samples } => format!("{digest:016x} {samples} samples"),
        }
    }

    fn parse(text: &str) -> Result<Self, String> {
        if let Some(e) = text.strip_prefix("refused: ") {
            return Ok(Outcome::Refused(e.to_string()));
        }
        let t: Vec<&str> = text.split(' ').collect();
        if let [digest, samples, "samples"] = t[..] {
            let bad = |what: &str| format!("bad {what} in {text:?}");
            return Ok(Outcome::Legacy {
                digest: u64::from_str_radix(digest, 16).map_err(|_| bad("digest"))?,
                samples: samples.parse().map_err(|_| bad("sample count"))?,
            });
        }
        let [digest, samples, "samples", "J_x", j, "final", fe] = t[..] else {
            return Err(format!("not `<digest> <n> samples J_x <J_x> final <error>`: {text:?}"));
        };
        let bad = |what: &str| format!("bad {what} in {text:?}");
        Ok(Outcome::Ran {
            digest: u64::from_str_radix(digest, 16).map_err(|_| bad("digest"))?,
            samples: samples.parse().map_err(|_| bad("sample count"))?,
            j_x: if j == "-" { None } else { Some(j.parse().map_err(|_| bad("J_x"))?) },
            final_error: fe.parse().map_err(|_| bad("final error"))?,
        })
    }
}

/// A digest file: run key (`scenario scheme links`) → outcome, in file order.
fn parse_file(text: &str) -> Result<Vec<(String, Outcome)>, String> {
    text.lines()
        .enumerate()
        .map(|(n, l)| {
            let mut it = l.splitn(4, ' ');
            let key: Vec<&str> = it.by_ref().take(3).collect();
            let rest = it.next().ok_or_else(|| format!("line {}: too short: {l:?}", n + 1))?;
            Ok((key.join(" "), Outcome::parse(rest).map_err(|e| format!("line {}: {e}", n + 1))?))
        })
        .collect()
}

fn render(runs: &[(String, Outcome)]) -> String {
    runs.iter().map(|(k, o)| format!("{k} {}\n", o.text())).collect()
}

/// |a − b| ≤ ROUND_OFF · max(|a|, |b|) (equal values, zeros included, pass).
fn within_round_off(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= ROUND_OFF * a.abs().max(b.abs())
}

/// The relative change b/a − 1 as text.
fn relative(a: f64, b: f64) -> String {
    if a == 0.0 { format!("{b:e} absolute") } else { format!("{:+.3e} relative", b / a - 1.0) }
}

/// How the runs of `actual` compare with `recorded`.
#[derive(Debug, Default, PartialEq)]
struct Verdict {
    /// Digest changed, J_x and the final error within round-off: passes.
    round_off: Vec<String>,
    /// Everything that fails: moved runs, refused runs, runs missing from either side.
    failures: Vec<String>,
}

fn compare(recorded: &[(String, Outcome)], actual: &[(String, Outcome)]) -> Verdict {
    let mut v = Verdict::default();
    let old: BTreeMap<&str, &Outcome> = recorded.iter().map(|(k, o)| (k.as_str(), o)).collect();
    let new: BTreeMap<&str, &Outcome> = actual.iter().map(|(k, o)| (k.as_str(), o)).collect();
    for (key, now) in actual {
        if let Outcome::Refused(e) = now {
            v.failures.push(format!("  {key}: refused ({e}); a refusal is not a digest"));
            continue;
        }
        let Some(was) = old.get(key.as_str()) else {
            v.failures.push(format!("  {key}: not recorded (now {})", now.text()));
            continue;
        };
        if *was == now {
            continue;
        }
        if let (Outcome::Legacy { digest: d0, samples: s0 }, Outcome::Ran { digest: d1, samples: s1, .. }) = (was, now)
            && d0 == d1
            && s0 == s1
        {
            continue;
        }
        let shown = format!("  recorded {key} {}\n  now      {key} {}", was.text(), now.text());
        match (was, now) {
            (
                Outcome::Ran { samples: s0, j_x: Some(j0), final_error: f0, .. },
                Outcome::Ran { samples: s1, j_x: Some(j1), final_error: f1, .. },
            ) => {
                let change = format!("ΔJ_x {}, Δfinal {}", relative(*j0, *j1), relative(*f0, *f1));
                if s0 == s1 && within_round_off(*j0, *j1) && within_round_off(*f0, *f1) {
                    v.round_off.push(format!("{shown}\n  ({change}: round-off)"));
                } else {
                    v.failures.push(format!("{shown}\n  ({change})"));
                }
            }
            _ => v.failures.push(shown),
        }
    }
    for key in old.keys().filter(|k| !new.contains_key(*k)) {
        v.failures.push(format!("  {key}: recorded but no longer run"));
    }
    v
}

/// One run: its key `scenario scheme links` and outcome.
fn run_one(label: &str, text: &str, scheme: SchemeKind, links: Option<&str>) -> (String, Outcome) {
    let mut sc = Scenario::parse(text).expect("a shipped scenario parses");
    if let Some(p) = links {
        sc.links.profile = p.to_string();
    }
    let result =
        sc.resolve(Some(scheme)).map_err(|e| e.to_string()).and_then(|r| runner::run(&r).map_err(|e| e.to_string()));
    let outcome = match result {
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
            let final_error = out.recording.samples.last().map_or(0.0, |last| {
                last.truth
                    .iter()
                    .zip(&last.reference)
                    .map(|(x, r)| {
                        let mut e = (x - r).fixed_rows::<3>(0).into_owned();
                        e[2] = wrap_angle(e[2]);
                        e.norm()
                    })
                    .sum()
            });
            Outcome::Ran {
                digest: h.0,
                samples: out.recording.samples.len(),
                j_x: out.metrics.as_ref().map(|m| m.j_x),
                final_error,
            }
        }
        Err(e) => Outcome::Refused(e),
    };
    (format!("{label} {} {}", scheme.name(), links.unwrap_or("-")), outcome)
}

fn scenarios() -> Vec<(String, String)> {
    let mut files: Vec<PathBuf> = ["configs/thesis", "configs/hil", "configs/experiments"]
        .iter()
        .flat_map(|d| {
            std::fs::read_dir(common::repo().join(d)).expect("configs directory").map(|e| e.expect("dir entry").path())
        })
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    let mut out = vec![("embedded-default".to_string(), DEFAULT_SCENARIO.to_string())];
    for f in files {
        let label = f.file_stem().and_then(|s| s.to_str()).expect("file name").to_string();
        out.push((label, common::read(&f)));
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
    let single = common::read_repo("configs/thesis/ch3-single-leader.toml");
    for k in SchemeKind::ALL {
        jobs.push(("ch3-single-leader".into(), single.clone(), *k, Some("evologics-s2c-im")));
    }
    let workers = std::thread::available_parallelism().map_or(2, |n| n.get()).min(4);
    let mut runs = vec![(String::new(), Outcome::Refused(String::new())); jobs.len()];
    std::thread::scope(|s| {
        let chunks: Vec<_> =
            runs.chunks_mut(jobs.len().div_ceil(workers)).zip(jobs.chunks(jobs.len().div_ceil(workers))).collect();
        for (out, js) in chunks {
            s.spawn(move || {
                for (o, (label, text, k, links)) in out.iter_mut().zip(js) {
                    *o = run_one(label, text, *k, *links);
                }
            });
        }
    });
    let recorded_text = std::fs::read_to_string(RECORDED).unwrap_or_default();
    let bless = std::env::var_os("AUVTB_BLESS_DIGESTS").is_some();
    let recorded = match parse_file(&recorded_text) {
        Ok(r) => r,
        // A file in another format can only be re-blessed; every line then shows as changed.
        Err(e) if bless => {
            eprintln!("{RECORDED}: {e}; re-blessing from scratch");
            Vec::new()
        }
        Err(e) => panic!("{RECORDED}: {e}"),
    };
    let verdict = compare(&recorded, &runs);
    let refused: Vec<&String> = verdict.failures.iter().filter(|f| f.contains("a refusal is not a digest")).collect();
    if bless {
        assert!(refused.is_empty(), "not blessed: a refused run cannot be recorded as a digest:\n{refused:?}");
        let actual = render(&runs);
        if actual == recorded_text {
            return;
        }
        std::fs::create_dir_all(Path::new(RECORDED).parent().expect("parent")).expect("mkdir");
        std::fs::write(RECORDED, &actual).expect("write digests");
        let changed: Vec<&String> = verdict.failures.iter().chain(&verdict.round_off).collect();
        panic!(
            "blessed {RECORDED}: {} of {} lines changed (run again without AUVTB_BLESS_DIGESTS to check):\n{}",
            changed.len(),
            runs.len(),
            changed.iter().map(|s| s.as_str()).collect::<Vec<_>>().join("\n")
        );
    }
    if !verdict.round_off.is_empty() {
        println!(
            "{} runs changed digest by round-off only (J_x and final error within {ROUND_OFF:e} relative):\n{}",
            verdict.round_off.len(),
            verdict.round_off.join("\n")
        );
    }
    assert!(
        verdict.failures.is_empty(),
        "{} of {} runs moved beyond round-off (|ΔJ_x| or |Δfinal| > {ROUND_OFF:e} relative), were refused or are \
         missing; re-record with AUVTB_BLESS_DIGESTS=1 only if the change is meant:\n{}",
        verdict.failures.len(),
        runs.len(),
        verdict.failures.join("\n")
    );
}

/// The checker itself, on made-up lines: every way a line may differ, and which of them pass.
#[test]
fn the_digest_checker_passes_round_off_only() {
    let ran =
        |digest: u64, j_x: f64, final_error: f64| Outcome::Ran { digest, samples: 201, j_x: Some(j_x), final_error };
    let rec = vec![("s lqr -".to_string(), ran(1, 2.5, 0.3)), ("s mpc-semi -".to_string(), ran(2, 1.0, 0.1))];
    // Identical: nothing to say.
    assert_eq!(compare(&rec, &rec), Verdict::default());
    // The round trip through the text keeps every bit.
    let text = render(&rec);
    assert_eq!(parse_file(&text).unwrap(), rec);
    let third = 0.1 + 0.2;
    let back = parse_file(&render(&[("a b c".into(), ran(u64::MAX, third, f64::MIN_POSITIVE))])).unwrap();
    assert_eq!(back[0].1, ran(u64::MAX, third, f64::MIN_POSITIVE));
    // Another digest, J_x and final error within 1e-9 relative: round-off, passes.
    let mut now = rec.clone();
    now[0].1 = ran(9, 2.5 * (1.0 + 5e-10), 0.3 * (1.0 - 5e-10));
    let v = compare(&rec, &now);
    assert!(v.failures.is_empty() && v.round_off.len() == 1, "{v:?}");
    // J_x moved by 2e-9 relative: fails, and says by how much.
    now[0].1 = ran(9, 2.5 * (1.0 + 2e-9), 0.3);
    let v = compare(&rec, &now);
    assert_eq!(v.failures.len(), 1, "{v:?}");
    assert!(v.failures[0].contains("ΔJ_x +2.000e-9 relative"), "{v:?}");
    // The final error alone moved: fails.
    now[0].1 = ran(9, 2.5, 0.3 * (1.0 + 1e-6));
    assert_eq!(compare(&rec, &now).failures.len(), 1);
    // The same J_x with another number of samples: fails.
    now[0].1 = Outcome::Ran { digest: 9, samples: 200, j_x: Some(2.5), final_error: 0.3 };
    assert_eq!(compare(&rec, &now).failures.len(), 1);
    // A run that stopped early (no J_x) with another digest: fails.
    now[0].1 = Outcome::Ran { digest: 9, samples: 201, j_x: None, final_error: 0.3 };
    assert_eq!(compare(&rec, &now).failures.len(), 1);
    // A refusal fails even when the file recorded the same refusal.
    let refused = vec![("s lqr -".to_string(), Outcome::Refused("bad".into()))];
    assert_eq!(compare(&refused, &refused).failures.len(), 1);
    assert_eq!(parse_file(&render(&refused)).unwrap(), refused);
    // A run missing from either side fails.
    assert_eq!(compare(&rec, &rec[..1]).failures.len(), 1);
    assert_eq!(compare(&rec[..1], &rec).failures.len(), 1);
    // A line of the older format matches on its digest alone, and fails on another.
    let legacy = parse_file("s lqr - 0000000000000001 201 samples\n").unwrap();
    assert_eq!(compare(&legacy, &rec[..1]), Verdict::default());
    assert_eq!(compare(&legacy, &now[..1]).failures.len(), 1);
    // Lines of another format are refused by name.
    assert!(parse_file("s lqr - 0e76c368ae96bcd4 samples\n").unwrap_err().contains("line 1"));
}
