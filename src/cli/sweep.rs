//! `auvtb sweep`: a grid of in-process runs (see `auv_testbed::experiments::sweep`).

use anyhow::anyhow;
use auv_agents::SchemeKind;
use auv_testbed::experiments::sweep::exec::{self, Plan};
use auv_testbed::experiments::sweep::{Axis, Grid, Row, Shard, format_seeds, parse_seeds};
use std::path::PathBuf;

/// `auvtb sweep` arguments.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    merge: Option<SweepCommand>,
    /// Base scenario (default: the embedded thesis scenario).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Comma-separated schemes, or `all` (default: the config's scheme).
    #[arg(long)]
    schemes: Option<String>,
    /// A swept key and its values: KEY=V1,V2,… (repeatable; the grid is the product). KEY is a scenario
    /// path (links.share_period, fdi.error, team.leader_gains, …) or profile.<path> for the link profile
    /// (profile.loss.bernoulli, profile.max_payload, …). Values are TOML literals or bare words.
    #[arg(long = "set", value_name = "KEY=V1,V2,…")]
    set: Vec<String>,
    /// Seeds: A-B (inclusive, as a Slurm --array), A..B (B exclusive), one seed, or a list of these such as
    /// 1-3,7 (default: the config's seed).
    #[arg(long)]
    seeds: Option<String>,
    /// Runs in parallel (default: every core).
    #[arg(long)]
    jobs: Option<usize>,
    /// This machine's part of the grid: K/N (1 ≤ K ≤ N), or `auto` in a Slurm job array (K and N from
    /// SLURM_ARRAY_TASK_ID, _MIN and _COUNT); join the parts with `sweep merge`.
    #[arg(long)]
    shard: Option<String>,
    /// Output directory (default: results/sweep-<scenario>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue a sweep in --out: run only the points its results.csv does not hold.
    #[arg(long)]
    resume: bool,
}

#[derive(Debug, clap::Subcommand)]
enum SweepCommand {
    /// Join the directories of a sweep's shards into one (the CSV one unsharded run writes).
    Merge {
        /// The shards' output directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output directory of the merged sweep.
        #[arg(long)]
        out: PathBuf,
    },
}

fn schemes(arg: Option<&str>, config_scheme: &str) -> anyhow::Result<Vec<SchemeKind>> {
    let list = match arg {
        None => config_scheme.to_string(),
        Some("all") => return Ok(SchemeKind::ALL.to_vec()),
        Some(s) => s.to_string(),
    };
    let mut v = Vec::new();
    for s in list.split(',').map(str::trim) {
        let k = s.parse::<SchemeKind>().map_err(|e| anyhow!("--schemes: {e}"))?;
        if v.contains(&k) {
            anyhow::bail!("--schemes: {s} appears twice");
        }
        v.push(k);
    }
    Ok(v)
}

fn summary(rows: &[Row]) -> String {
    let mut by: std::collections::BTreeMap<&str, usize> = std::collections::BTreeMap::new();
    for r in rows {
        *by.entry(r.status()).or_insert(0) += 1;
    }
    by.iter().map(|(s, n)| format!("{n} {s}")).collect::<Vec<_>>().join(", ")
}

/// `auvtb sweep`.
pub fn cmd_sweep(a: SweepArgs) -> anyhow::Result<bool> {
    if let Some(SweepCommand::Merge { dirs, out }) = a.merge {
        let s = exec::merge(&dirs, &out)?;
        outln!("merged {} shard(s): {} rows ({}) into {}", dirs.len(), s.rows.len(), summary(&s.rows), out.display());
        return Ok(true);
    }
    let (base, source) = match &a.config {
        Some(p) => (
            auv_testbed::config::Scenario::load_text(p).map_err(|e| anyhow!("--config {}: {e}", p.display()))?,
            p.display().to_string(),
        ),
        None => (auv_testbed::config::DEFAULT_SCENARIO.to_string(), "embedded default".to_string()),
    };
    let sc = auv_testbed::config::Scenario::parse(&base).map_err(|e| anyhow!("config {source}: {e}"))?;
    let schemes = schemes(a.schemes.as_deref(), &sc.scenario.scheme)?;
    // The base's warnings once for the sweep, not once per point (the oracle lqr has none).
    if let Some(r) = schemes.iter().find(|s| **s != SchemeKind::Lqr).and_then(|s| sc.clone().resolve(Some(*s)).ok()) {
        for w in r.warnings() {
            eprintln!("warning: {w}");
        }
    }
    let seeds = match &a.seeds {
        Some(s) => parse_seeds(s)?,
        None => vec![sc.scenario.seed],
    };
    let mut axes: Vec<Axis> = Vec::new();
    for s in &a.set {
        let ax = Axis::parse(s)?;
        if axes.iter().any(|x| x.key == ax.key) {
            anyhow::bail!("--set {}: the key is swept twice; give all its values in one --set", ax.key);
        }
        axes.push(ax);
    }
    let shard = a.shard.as_deref().map(Shard::parse_arg).transpose()?.unwrap_or(Shard::ALL);
    let grid = Grid { axes, schemes, seeds };
    let out = a.out.unwrap_or_else(|| PathBuf::from("results").join(format!("sweep-{}", sc.scenario.name)));
    let jobs = a.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if jobs == 0 {
        anyhow::bail!("--jobs must be at least 1");
    }
    let plan = Plan { grid, base, source, shard };
    let bar = indicatif::ProgressBar::hidden();
    let start = |n: usize| {
        eprintln!(
            "sweep: {} points in the grid ({}), {} to run here{} on {jobs} thread(s) into {}",
            plan.grid.len(),
            format_seeds(&plan.grid.seeds),
            n,
            if plan.shard == Shard::ALL {
                String::new()
            } else {
                format!(" (shard {}/{})", plan.shard.k, plan.shard.n)
            },
            out.display()
        );
        bar.set_length(n as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} elapsed, ETA {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    };
    let done = |_: &Row| bar.inc(1);
    let s = exec::run(&plan, &out, jobs, a.resume, &start, &done)?;
    bar.finish_and_clear();
    outln!(
        "sweep: {} rows ({}); ran {}, skipped {} already done; results in {} (index.html shows the plots)",
        s.rows.len(),
        summary(&s.rows),
        s.ran,
        s.skipped,
        out.display()
    );
    Ok(true)
}
