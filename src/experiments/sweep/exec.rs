//! Running a sweep: every point of this shard in process on `jobs` threads, each finished row appended to
//! `results.csv` at once (a killed sweep loses at most the runs in progress), then the CSV rewritten in grid
//! order with `sweep.json` and the figures beside it. `--resume` reads the CSV back and runs only the
//! points it does not hold; [`merge`] joins the directories of the shards of one sweep.

use super::{Grid, Point, Row, Shard, SweepError, csv_line, csv_text, point_config, read_csv, row_of};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// What a sweep runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The grid.
    pub grid: Grid,
    /// The base scenario's text.
    pub base: String,
    /// Where the base came from (a path, or "embedded default").
    pub source: String,
    /// This machine's part of the grid.
    pub shard: Shard,
}

/// `sweep.json`: the grid, the shard, and the base config as given and as resolved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepFile {
    /// The launcher's version.
    pub version: String,
    /// The grid.
    pub grid: Grid,
    /// The shard this directory holds (1/1 after a merge).
    pub shard: Shard,
    /// Points of the grid.
    pub points: usize,
    /// Points of this shard.
    pub shard_points: usize,
    /// Rows in results.csv.
    pub rows: usize,
    /// Rows by status.
    pub status: std::collections::BTreeMap<String, usize>,
    /// Where the base config came from.
    pub source: String,
    /// The base config's text.
    pub base_config: String,
    /// The base config resolved with the grid's first scheme (every default filled in).
    pub resolved_base: String,
}

/// A sweep could not start, write its results or merge.
#[derive(Debug, thiserror::Error)]
pub enum ExecError {
    /// A bad grid, point or results file.
    #[error(transparent)]
    Sweep(#[from] SweepError),
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The figures could not be drawn.
    #[error("figures: {0}")]
    Figures(#[from] super::figures::FigureError),
    /// sweep.json could not be written.
    #[error("sweep.json: {0}")]
    Json(String),
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> ExecError + '_ {
    move |e| ExecError::Io { path: path.to_path_buf(), message: e.to_string() }
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), ExecError> {
    crate::results::atomic::write_atomic(path, bytes).map_err(io(path))
}

/// The text of a link profile: a built-in one by name, else the file.
fn profile_text(name: &str) -> Result<String, crate::links::LinkError> {
    match crate::links::BUILT_IN.iter().find(|(n, _)| *n == name) {
        Some((_, t)) => Ok(t.to_string()),
        None => std::fs::read_to_string(name).map_err(|_| crate::links::LinkError::UnknownProfile {
            name: name.to_string(),
            known: crate::links::BUILT_IN.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", "),
        }),
    }
}

/// FNV-1a, for naming a profile file by its content.
fn fnv(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// A point ready to run: its scenario text (a profile of its own already written under `out/profiles/`).
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The point.
    pub point: Point,
    /// Its scenario, as TOML.
    pub scenario: String,
}

/// Builds and validates the config of every point of this shard (the whole sweep is refused before any run
/// if one point does not resolve), writing overridden link profiles under `out/profiles/`.
pub fn prepare(plan: &Plan, out: &Path) -> Result<Vec<Prepared>, ExecError> {
    let base: toml::Table = toml::from_str(&plan.base).map_err(|e| SweepError::Base(e.message().to_string()))?;
    let profiles = out.join("profiles");
    let mut prepared = Vec::new();
    for point in plan.grid.points().into_iter().filter(|p| plan.shard.owns(p.index)) {
        let cfg = point_config(&base, &plan.grid, &point, &profile_text)?;
        let path = match &cfg.profile {
            Some(text) => {
                std::fs::create_dir_all(&profiles).map_err(io(&profiles))?;
                let p =
                    std::path::absolute(profiles.join(format!("{:016x}.toml", fnv(text)))).map_err(io(&profiles))?;
                if !p.exists() {
                    write(&p, text.as_bytes())?;
                }
                Some(p.display().to_string())
            }
            None => None,
        };
        let scenario = cfg.with_profile_path(path.as_deref());
        crate::config::Scenario::parse(&scenario)
            .and_then(|s| s.resolve(Some(point.scheme)))
            .map_err(|e| SweepError::Point { point: point.label(&plan.grid), message: e.to_string() })?;
        prepared.push(Prepared { point, scenario });
    }
    Ok(prepared)
}

/// Runs one prepared point in process.
pub fn run_point(p: &Prepared) -> Row {
    let resolved = crate::config::Scenario::parse(&p.scenario)
        .and_then(|s| s.resolve(Some(p.point.scheme)))
        .map_err(|e| e.to_string());
    let formulation = resolved.as_ref().map(|r| r.design.control.formulation_report().label).unwrap_or_default();
    let out = resolved.as_ref().map_err(Clone::clone).and_then(|r| crate::runner::run(r).map_err(|e| e.to_string()));
    let fdi = match (&resolved, &out) {
        (Ok(r), Ok(o)) => crate::experiments::teams::fdi_outcome(r, o),
        _ => crate::experiments::teams::FdiOutcome::default(),
    };
    row_of(&p.point, &formulation, out.as_ref().map_err(Clone::clone), fdi)
}

/// The files of a sweep directory.
pub fn results_path(out: &Path) -> PathBuf {
    out.join("results.csv")
}

fn sweep_json_path(out: &Path) -> PathBuf {
    out.join("sweep.json")
}

/// Reads a sweep directory's `sweep.json`.
pub fn read_sweep_file(dir: &Path) -> Result<SweepFile, ExecError> {
    let p = sweep_json_path(dir);
    let text = std::fs::read_to_string(&p).map_err(io(&p))?;
    serde_json::from_str(&text).map_err(|e| ExecError::Io { path: p, message: format!("not a sweep.json: {e}") })
}

/// What a finished sweep wrote.
#[derive(Debug, Clone)]
pub struct Summary {
    /// Rows in results.csv (resumed ones included).
    pub rows: Vec<Row>,
    /// Points run now.
    pub ran: usize,
    /// Points found done and skipped.
    pub skipped: usize,
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// Runs this shard's points of `plan` on `jobs` threads into `out`. Without `resume`, an existing
/// results.csv is an error; with it, the rows it holds are kept and their points not run again. `start`
/// is told how many points will run, `done` is called after each.
pub fn run(
    plan: &Plan,
    out: &Path,
    jobs: usize,
    resume: bool,
    start: &dyn Fn(usize),
    done: &(dyn Fn(&Row) + Sync),
) -> Result<Summary, ExecError> {
    std::fs::create_dir_all(out).map_err(io(out))?;
    let csv = results_path(out);
    let mut kept = Vec::new();
    if csv.exists() {
        if !resume {
            return Err(SweepError::Results(format!(
                "{} exists: pass --resume to continue that sweep, or choose another --out",
                csv.display()
            ))
            .into());
        }
        if let Ok(f) = read_sweep_file(out)
            && (f.grid != plan.grid || f.base_config != plan.base)
        {
            return Err(SweepError::Results(format!(
                "{} is from another sweep (other --set, --schemes, --seeds or base config): choose another --out",
                out.display()
            ))
            .into());
        }
        let text = std::fs::read_to_string(&csv).map_err(io(&csv))?;
        let (rows, cut) = read_csv(&plan.grid, &text, &csv.display().to_string())?;
        if cut > 0 {
            eprintln!("sweep: the last line of {} was cut short; its point runs again", csv.display());
        }
        kept = rows;
    }
    let prepared = prepare(plan, out)?;
    let have: std::collections::BTreeSet<_> = kept.iter().map(Row::key).collect();
    let todo: Vec<&Prepared> = prepared.iter().filter(|p| !have.contains(&p.point.key())).collect();
    let skipped = prepared.len() - todo.len();
    // Rewrite what is kept (a cut last line dropped), then append each new row as it finishes.
    write(&csv, csv_text(&plan.grid, &kept).as_bytes())?;
    let file = std::fs::OpenOptions::new().append(true).open(&csv).map_err(io(&csv))?;
    let sink = Mutex::new((file, Vec::new(), None::<std::io::Error>));
    let next = std::sync::atomic::AtomicUsize::new(0);
    start(todo.len());
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, todo.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(p) = todo.get(i) else { break };
                    let row = run_point(p);
                    if let Ok(mut s) = sink.lock() {
                        if let Err(e) = s.0.write_all(csv_line(&row.fields()).as_bytes()).and_then(|()| s.0.flush()) {
                            s.2.get_or_insert(e);
                        }
                        s.1.push(row.clone());
                    }
                    done(&row);
                }
            });
        }
    });
    let (_, new, err) = sink.into_inner().unwrap_or_else(|e| e.into_inner());
    if let Some(e) = err {
        return Err(io(&csv)(e));
    }
    let ran = new.len();
    let mut rows = kept;
    rows.extend(new);
    let files = finish(plan, out, rows.clone())?;
    Ok(Summary { rows: in_grid_order(&plan.grid, rows), ran, skipped, files })
}

/// The rows sorted by their point's place in the grid; rows of points not in the grid are dropped, and of
/// two rows for one point the first is kept.
fn in_grid_order(grid: &Grid, rows: Vec<Row>) -> Vec<Row> {
    let index: std::collections::BTreeMap<_, usize> = grid.points().iter().map(|p| (p.key(), p.index)).collect();
    let mut keyed: std::collections::BTreeMap<usize, Row> = std::collections::BTreeMap::new();
    for r in rows {
        if let Some(&i) = index.get(&r.key()) {
            keyed.entry(i).or_insert(r);
        }
    }
    keyed.into_values().collect()
}

/// Writes results.csv in grid order, sweep.json and the figures.
fn finish(plan: &Plan, out: &Path, rows: Vec<Row>) -> Result<Vec<PathBuf>, ExecError> {
    let rows = in_grid_order(&plan.grid, rows);
    let csv = results_path(out);
    write(&csv, csv_text(&plan.grid, &rows).as_bytes())?;
    let mut status = std::collections::BTreeMap::new();
    for r in &rows {
        *status.entry(r.status().to_string()).or_insert(0) += 1;
    }
    let resolved_base = plan
        .grid
        .schemes
        .first()
        .and_then(|s| crate::config::Scenario::parse(&plan.base).and_then(|sc| sc.resolve(Some(*s))).ok())
        .map(|r| r.scenario_toml())
        .unwrap_or_default();
    let file = SweepFile {
        version: env!("CARGO_PKG_VERSION").to_string(),
        grid: plan.grid.clone(),
        shard: plan.shard,
        points: plan.grid.len(),
        shard_points: plan.grid.points().iter().filter(|p| plan.shard.owns(p.index)).count(),
        rows: rows.len(),
        status,
        source: plan.source.clone(),
        base_config: plan.base.clone(),
        resolved_base,
    };
    let json = serde_json::to_string_pretty(&file).map_err(|e| ExecError::Json(e.to_string()))?;
    let sj = sweep_json_path(out);
    write(&sj, json.as_bytes())?;
    let mut files = vec![csv, sj];
    files.extend(super::figures::write_all(out, &plan.grid, &rows)?);
    Ok(files)
}

/// Joins the directories of the shards of one sweep into `out`: they must hold the same grid and base
/// config, and together every point of the grid.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Summary, ExecError> {
    let Some(first) = dirs.first() else {
        return Err(SweepError::Results("sweep merge: give the shard directories to merge".into()).into());
    };
    let head = read_sweep_file(first)?;
    let mut rows = Vec::new();
    for d in dirs {
        let f = read_sweep_file(d)?;
        if f.grid != head.grid || f.base_config != head.base_config {
            return Err(SweepError::Results(format!(
                "{} is not a shard of the sweep in {} (another grid or base config)",
                d.display(),
                first.display()
            ))
            .into());
        }
        let csv = results_path(d);
        let text = std::fs::read_to_string(&csv).map_err(io(&csv))?;
        let (r, cut) = read_csv(&head.grid, &text, &csv.display().to_string())?;
        if cut > 0 {
            return Err(SweepError::Results(format!(
                "{}: the last line is cut short; finish that shard with --resume first",
                csv.display()
            ))
            .into());
        }
        rows.extend(r);
    }
    let rows = in_grid_order(&head.grid, rows);
    if rows.len() != head.grid.len() {
        let have: std::collections::BTreeSet<_> = rows.iter().map(Row::key).collect();
        let missing: Vec<Point> = head.grid.points().into_iter().filter(|p| !have.contains(&p.key())).collect();
        return Err(SweepError::Results(format!(
            "the shards hold {} of the grid's {} points; missing e.g. {} (run or --resume the missing shards)",
            rows.len(),
            head.grid.len(),
            missing.first().map(|p| p.label(&head.grid)).unwrap_or_default()
        ))
        .into());
    }
    std::fs::create_dir_all(out).map_err(io(out))?;
    let plan = Plan { grid: head.grid, base: head.base_config, source: head.source, shard: Shard::ALL };
    let files = finish(&plan, out, rows.clone())?;
    Ok(Summary { rows, ran: 0, skipped: 0, files })
}
