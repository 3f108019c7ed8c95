//! The command-line forms of a sweep's seeds and shard: `--seeds` (`A..B`, `A-B`, lists), the resolved
//! list as the header and the page print it, and `--shard auto` from a Slurm array's environment.

use super::{Shard, SweepError};

/// The most seeds one sweep takes (a typo such as `1-1000000000` is refused, not allocated).
pub const MAX_SEEDS: u64 = 1_000_000;

const FORMS: &str = "give A-B (inclusive), A..B (B exclusive), one seed, or a list such as 1-3,7";

/// `--seeds`: items separated by commas, each `A-B` (inclusive, as a Slurm `--array`), `A..B` (B
/// exclusive, A < B) or one seed `A`; e.g. `1..6`, `1-5`, `1,3,7`, `1-3,7`. The seeds in the order given;
/// a seed named twice is refused.
pub fn parse_seeds(arg: &str) -> Result<Vec<u64>, SweepError> {
    let bad = |why: String| SweepError::Seeds { arg: arg.to_string(), why };
    let num = |s: &str| {
        s.trim().parse::<u64>().map_err(|_| bad(format!("{:?} is not a seed (a whole number ≥ 0); {FORMS}", s.trim())))
    };
    let mut seeds = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    for item in arg.split(',') {
        let item = item.trim();
        let range = if let Some((a, b)) = item.split_once("..") {
            let (a, b) = (num(a)?, num(b)?);
            if a >= b {
                let fix =
                    if a > b { format!("{b}..{}", a + 1) } else { format!("{a}..{} or {a}", a.saturating_add(1)) };
                return Err(bad(format!("{item} holds no seed (A..B excludes B, so A < B): give {fix}")));
            }
            a..=b - 1
        } else if let Some((a, b)) = item.split_once('-') {
            let (a, b) = (num(a)?, num(b)?);
            if a > b {
                return Err(bad(format!("{item} runs backwards: give {b}-{a} (A-B includes both, A ≤ B)")));
            }
            a..=b
        } else if item.is_empty() {
            return Err(bad(format!("an empty item; {FORMS}")));
        } else {
            let a = num(item)?;
            a..=a
        };
        if seeds.len() as u64 + (range.end() - range.start()) >= MAX_SEEDS {
            return Err(bad(format!("more than {MAX_SEEDS} seeds; give fewer")));
        }
        for s in range {
            if !seen.insert(s) {
                return Err(bad(format!("seed {s} is named twice; give each seed once")));
            }
            seeds.push(s);
        }
    }
    Ok(seeds)
}

/// The seeds as the header and the page print them: every seed up to twelve (`1, 2, 3, 7`), else runs of
/// consecutive seeds as inclusive ranges (`1–500, 700`); with the count.
pub fn format_seeds(seeds: &[u64]) -> String {
    let n = seeds.len();
    let noun = if n == 1 { "seed" } else { "seeds" };
    if n <= 12 {
        let all: Vec<String> = seeds.iter().map(u64::to_string).collect();
        return format!("{n} {noun}: {}", all.join(", "));
    }
    let mut runs: Vec<(u64, u64)> = Vec::new();
    for &s in seeds {
        match runs.last_mut() {
            Some((_, hi)) if hi.checked_add(1) == Some(s) => *hi = s,
            _ => runs.push((s, s)),
        }
    }
    let parts: Vec<String> =
        runs.iter().map(|&(a, b)| if a == b { a.to_string() } else { format!("{a}–{b}") }).collect();
    format!("{n} {noun}: {}", parts.join(", "))
}

impl Shard {
    /// `--shard auto`: this task's shard of a Slurm job array, from `SLURM_ARRAY_TASK_ID`,
    /// `SLURM_ARRAY_TASK_MIN`, `SLURM_ARRAY_TASK_COUNT` (and `SLURM_ARRAY_TASK_STEP` when set), read
    /// through `env`: K = (ID − MIN) / STEP + 1 of N = COUNT. Refused outside an array or in one that is not
    /// an evenly stepped range.
    pub fn from_slurm(env: &dyn Fn(&str) -> Option<String>) -> Result<Shard, SweepError> {
        let bad = |why: String| SweepError::ShardAuto(why);
        let var = |name: &str| -> Result<u64, SweepError> {
            let text = env(name).ok_or_else(|| {
                bad(format!(
                    "{name} is not set (not a task of a Slurm job array): submit with sbatch --array=1-N, or give --shard K/N"
                ))
            })?;
            text.trim()
                .parse::<u64>()
                .map_err(|_| bad(format!("{name}={text:?} is not a whole number; give --shard K/N")))
        };
        let (id, min, count) =
            (var("SLURM_ARRAY_TASK_ID")?, var("SLURM_ARRAY_TASK_MIN")?, var("SLURM_ARRAY_TASK_COUNT")?);
        let step = match env("SLURM_ARRAY_TASK_STEP") {
            Some(_) => var("SLURM_ARRAY_TASK_STEP")?.max(1),
            None => 1,
        };
        let offset = id.checked_sub(min).filter(|o| o % step == 0).map(|o| o / step);
        match offset {
            Some(o) if count >= 1 && o < count => Ok(Shard { k: o + 1, n: count }),
            _ => Err(bad(format!(
                "task {id} is not one of {count} evenly stepped tasks from {min} (SLURM_ARRAY_TASK_STEP {step}): \
                 submit with --array=A-B or A-B:S, not a list, or give --shard K/N"
            ))),
        }
    }

    /// `--shard`: `K/N`, or `auto` ([`Shard::from_slurm`], reading the process's environment).
    pub fn parse_arg(arg: &str) -> Result<Shard, SweepError> {
        match arg.trim() {
            "auto" => Shard::from_slurm(&|name| std::env::var(name).ok()),
            _ => Shard::parse(arg),
        }
    }
}
