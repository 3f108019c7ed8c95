//! `auvtb report thesis`: runs the scenarios behind the thesis's Tables 3.6–3.8 and 4.1–4.13 on each plant
//! model, prints our numbers beside the thesis's and evaluates the claims C1–C15 of `docs/thesis-claims.md`.
//!
//! Every run goes through the fast in-process path ([`runner::run`]); identical runs (the same scenario,
//! scheme, plant and FDI error) are run once and shared between tables. A diverged run has no metrics: the
//! tables print "diverged", and the claims count its costs as +∞ (it violates every specification and is
//! the worst in every ordering), saying so in the deciding numbers.

use crate::config::{Resolved, Scenario};
use crate::results::output::{self, OutputError};
use crate::results::thesis::{self, Measure, ThesisTable};
use crate::results::thesis::{LOE5, LOE20, LOE40, LOE40_TD2, LOE40_TD6, MULTI_24, MULTI_245, NOMINAL};
use crate::runner::{self, RunOutput};
use crate::stats::RunStats;
use auv_agents::SchemeKind;
use auv_agents::controller::Controller;
use auv_agents::fdi::{ErrorModel, FaultEstimate};
use auv_agents::game::centralized::{GameCentral, Mode};
use auv_plant::PlantModel;
use auv_plant::metrics::Metrics;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

mod claims;
mod render;
mod runs;
mod sweep;
#[cfg(test)]
mod tests;

pub use claims::*;
pub use render::*;
pub use runs::*;
pub use sweep::*;

/// The thesis scenario files, embedded so that the report runs from any directory.
pub const THESIS_CONFIGS: &[(&str, &str)] = &[
    ("ch3-nominal.toml", include_str!("../../../configs/thesis/ch3-nominal.toml")),
    ("ch3-single-leader.toml", include_str!("../../../configs/thesis/ch3-single-leader.toml")),
    ("ch4-loe5-norecovery.toml", include_str!("../../../configs/thesis/ch4-loe5-norecovery.toml")),
    ("ch4-loe20-fdi20.toml", include_str!("../../../configs/thesis/ch4-loe20-fdi20.toml")),
    ("ch4-loe40-fdi7.toml", include_str!("../../../configs/thesis/ch4-loe40-fdi7.toml")),
    ("ch4-loe40-fdi7-td2.toml", include_str!("../../../configs/thesis/ch4-loe40-fdi7-td2.toml")),
    ("ch4-loe40-fdi7-td6.toml", include_str!("../../../configs/thesis/ch4-loe40-fdi7-td6.toml")),
    ("ch4-multi-2-4.toml", include_str!("../../../configs/thesis/ch4-multi-2-4.toml")),
    ("ch4-multi-2-4-5.toml", include_str!("../../../configs/thesis/ch4-multi-2-4-5.toml")),
];

/// The chapter-3 scenario with a single leader (g = [1, 0, 0, 0, 0]): the partially pinned team of the
/// thesis's semi-decentralized setting, run for every scheme beside the all-pinned one.
pub const SINGLE_LEADER: &str = "ch3-single-leader.toml";

/// The degraded steady-state specification of chapter 4: J_x^s ≤ 0.2.
pub const DEGRADED_SPEC: f64 = 0.2;
/// The nominal steady-state specification of chapter 3: J_x^s ≤ 0.1.
pub const NOMINAL_SPEC: f64 = 0.1;
/// The FDI-error range C12's sweep covers.
pub const SWEEP_RANGE: [f64; 2] = [0.0, 0.95];
/// Grid step of C12's upward scan before bisection.
pub const SWEEP_GRID: f64 = 0.05;
/// Bisection tolerance of C12's sweep.
pub const SWEEP_TOL: f64 = 0.005;

/// Why the report could not be produced.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// An embedded scenario did not parse or resolve.
    #[error("scenario {config}: {message}")]
    Scenario {
        /// The scenario file.
        config: String,
        /// The cause.
        message: String,
    },
    /// A result file could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The output directory could not be created.
    #[error("cannot create {path}: {source}")]
    Dir {
        /// The directory.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// JSON encoding failed.
    #[error("report.json: {0}")]
    Json(#[from] serde_json::Error),
}

/// What to run.
#[derive(Debug, Clone)]
pub struct ReportOptions {
    /// Plant models, in report order.
    pub plants: Vec<PlantModel>,
    /// Formulations, in report order: the thesis's, and the robust one.
    pub formulations: Vec<Formulation>,
    /// Skip C12's FDI-error sweep (C12 is then "not evaluated").
    pub quick: bool,
    /// Worker threads (1 = sequential).
    pub threads: usize,
}

impl Default for ReportOptions {
    fn default() -> Self {
        Self {
            plants: vec![PlantModel::Nonlinear, PlantModel::Linear],
            formulations: Formulation::ALL.to_vec(),
            quick: false,
            threads: 2,
        }
    }
}

/// How the schemes track: the `[control] formulation` key ([`auv_agents::Formulation`]): the thesis's, or
/// robust (offset-free tracking and the leader observer, which acts only on partially pinned teams: the
/// single-leader comparison), agents/FORMATION_NOTES.md.
pub use auv_agents::Formulation;

/// A claim's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// The numbers bear the claim out.
    Holds,
    /// They do not.
    DoesNotHold,
    /// The project cannot decide it (a figure is missing); the detail says which.
    NotEvaluated,
}

impl Verdict {
    /// Text used in the report.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::DoesNotHold => "does-not-hold",
            Verdict::NotEvaluated => "not-evaluated",
        }
    }

    fn of(ok: bool) -> Self {
        if ok { Verdict::Holds } else { Verdict::DoesNotHold }
    }
}

/// A column of one of our tables.
#[derive(Debug, Clone, Serialize)]
pub struct ColumnResult {
    /// Heading.
    pub label: String,
    /// Scheme.
    pub scheme: String,
    /// Scenario file.
    pub config: String,
    /// How the run ended.
    pub status: RunStatus,
    /// Ours, per measure.
    pub ours: BTreeMap<&'static str, Option<f64>>,
    /// The thesis's, per measure (`None` for the extra `lqr` columns).
    pub thesis: BTreeMap<&'static str, Option<f64>>,
}

/// One table on one plant.
#[derive(Debug, Clone, Serialize)]
pub struct TableResult {
    /// Thesis table id.
    pub id: &'static str,
    /// Caption.
    pub caption: &'static str,
    /// Plant model.
    pub plant: PlantModel,
    /// Formulation.
    pub formulation: Formulation,
    /// Columns: the thesis's, then the `lqr` baseline per scenario.
    pub columns: Vec<ColumnResult>,
    /// Chapter 4: each column run again with the estimated FDI (empty for chapter 3).
    pub estimated: Vec<EstimatedColumn>,
}

/// One claim on one plant.
#[derive(Debug, Clone, Serialize)]
pub struct ClaimResult {
    /// "C1" … "C15".
    pub id: &'static str,
    /// Plant model.
    pub plant: PlantModel,
    /// Formulation.
    pub formulation: Formulation,
    /// Whose claim it is: the thesis's, the thesis's decided by a threshold of the project's, or the
    /// project's hypothesis.
    pub source: ClaimSource,
    /// The claim, shortly.
    pub statement: &'static str,
    /// Verdict.
    pub verdict: Verdict,
    /// The deciding numbers, in words.
    pub detail: String,
    /// The deciding numbers by name (`null` = not available, e.g. diverged).
    pub numbers: BTreeMap<String, Option<f64>>,
}

/// Whose claim a report line states (docs/thesis-claims.md, column "whose").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClaimSource {
    /// The thesis's claim, worded as the thesis words it, decided by the thesis's own numbers (its specs
    /// J_x^s ≤ 0.1 nominal and ≤ 0.2 degraded included).
    Thesis,
    /// The thesis's claim, decided by a threshold the project chose where the thesis has only a word
    /// ("close", "lower computation loads").
    ProjectThreshold,
    /// The project's hypothesis: the thesis does not claim it.
    ProjectHypothesis,
}

impl ClaimSource {
    /// The source of claim `id` ("C1" … "C15").
    pub fn of(id: &str) -> Self {
        match id {
            "C2" | "C7" => ClaimSource::ProjectThreshold,
            "C15" => ClaimSource::ProjectHypothesis,
            _ => ClaimSource::Thesis,
        }
    }

    /// How the report prints it.
    pub fn as_str(self) -> &'static str {
        match self {
            ClaimSource::Thesis => "thesis's claim",
            ClaimSource::ProjectThreshold => "thesis's claim, project's threshold",
            ClaimSource::ProjectHypothesis => "project's hypothesis",
        }
    }
}

/// The whole report.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Plant models covered.
    pub plants: Vec<PlantModel>,
    /// Formulations covered.
    pub formulations: Vec<Formulation>,
    /// Whether C12's sweep was skipped.
    pub quick: bool,
    /// Tables.
    pub tables: Vec<TableResult>,
    /// Claims per plant.
    pub claims: Vec<ClaimResult>,
    /// C12's sweeps.
    pub sweeps: Vec<Sweep>,
    /// Every scheme on the all-pinned and the single-leader chapter-3 team, per plant and formulation.
    pub single_leader: Vec<SingleLeaderTable>,
    /// The cooperative bargaining weights α after the Table 4.13 faults (C14), when computed.
    pub alpha: Option<Vec<f64>>,
    /// Runs made (distinct).
    pub runs: usize,
    /// Runs that diverged or failed.
    pub diverged: usize,
}

/// The runs behind every table (and the single-leader comparison) for one plant, without repeats.
fn table_keys(plant: PlantModel, formulation: Formulation) -> Result<Vec<RunKey>, ReportError> {
    let mut keys: Vec<RunKey> = Vec::new();
    let mut push = |k: RunKey| {
        if !keys.contains(&k) {
            keys.push(k);
        }
    };
    for t in thesis::TABLES {
        for c in t.columns {
            let scheme = scheme_of(c.scheme)?;
            push(RunKey { config: c.config, scheme, plant, fdi_error: None, formulation, estimated: false });
            if estimated_fdi_applies(c.config)? {
                push(RunKey { config: c.config, scheme, plant, fdi_error: None, formulation, estimated: true });
            }
        }
        for cfg in t.configs() {
            push(RunKey {
                config: cfg,
                scheme: SchemeKind::Lqr,
                plant,
                fdi_error: None,
                formulation,
                estimated: false,
            });
        }
    }
    for scheme in SchemeKind::ALL {
        for config in [crate::results::thesis::NOMINAL, SINGLE_LEADER] {
            push(RunKey { config, scheme: *scheme, plant, fdi_error: None, formulation, estimated: false });
        }
    }
    Ok(keys)
}

/// Whether a table's scenario gets the estimated-FDI run beside its emulated one: a chapter-4 scenario with
/// faults that are accommodated (the no-recovery scenario has no FDI to replace).
fn estimated_fdi_applies(config: &str) -> Result<bool, ReportError> {
    let sc = Scenario::parse(config_text(config)?)
        .map_err(|e| ReportError::Scenario { config: config.to_string(), message: e.to_string() })?;
    Ok(!sc.faults.is_empty() && sc.fdi.accommodate)
}

/// A chapter-4 column run with the estimated FDI, beside its emulated run.
#[derive(Debug, Clone, Serialize)]
pub struct EstimatedColumn {
    /// Heading of the thesis's column.
    pub label: String,
    /// Scheme.
    pub scheme: String,
    /// How the estimated run ended.
    pub status: RunStatus,
    /// J_x and J_x^s with the emulated FDI.
    pub emulated: [Option<f64>; 2],
    /// J_x and J_x^s with the estimated FDI.
    pub estimated: [Option<f64>; 2],
    /// The emulated FDI's delay t_d [s] (the scenario's `fdi.delay`).
    pub emulated_delay: f64,
    /// Each fault: measured t_d and estimate.
    pub faults: Vec<crate::experiments::teams::FaultDetection>,
}

fn estimated_columns(t: &ThesisTable, plant: PlantModel, runs: &Runs) -> Vec<EstimatedColumn> {
    let pair = |r: Option<&RunSummary>| -> [Option<f64>; 2] {
        match r.filter(|r| r.completed()) {
            Some(r) => [r.value(Measure::Jx), r.value(Measure::JxS)],
            None => [None, None],
        }
    };
    t.columns
        .iter()
        .filter_map(|c| {
            let est = runs.get_estimated(c.config, c.scheme, plant)?;
            let delay = config_text(c.config).ok().and_then(|t| Scenario::parse(t).ok()).map_or(0.0, |s| s.fdi.delay);
            Some(EstimatedColumn {
                label: c.label.to_string(),
                scheme: c.scheme.to_string(),
                status: est.status.clone(),
                emulated: pair(runs.get(c.config, c.scheme, plant)),
                estimated: pair(Some(est)),
                emulated_delay: delay,
                faults: est.faults.clone(),
            })
        })
        .collect()
}

fn measure_map(f: impl Fn(Measure) -> Option<f64>) -> BTreeMap<&'static str, Option<f64>> {
    Measure::ALL.iter().map(|m| (m.label(), f(*m))).collect()
}

fn table_result(t: &ThesisTable, plant: PlantModel, runs: &Runs) -> TableResult {
    let mut columns = Vec::new();
    let missing = RunStatus::Failed("not run".into());
    for c in t.columns {
        let run = runs.get(c.config, c.scheme, plant);
        columns.push(ColumnResult {
            label: c.label.to_string(),
            scheme: c.scheme.to_string(),
            config: c.config.to_string(),
            status: run.map(|r| r.status.clone()).unwrap_or_else(|| missing.clone()),
            ours: measure_map(|m| run.and_then(|r| r.value(m))),
            thesis: measure_map(|m| c.values[m.index()]),
        });
    }
    let configs = t.configs();
    for cfg in &configs {
        let run = runs.get(cfg, "lqr", plant);
        let label = if configs.len() > 1 { format!("lqr ({})", cfg.trim_end_matches(".toml")) } else { "lqr".into() };
        columns.push(ColumnResult {
            label,
            scheme: "lqr".into(),
            config: cfg.to_string(),
            status: run.map(|r| r.status.clone()).unwrap_or_else(|| missing.clone()),
            ours: measure_map(|m| run.and_then(|r| r.value(m))),
            thesis: measure_map(|_| None),
        });
    }
    let estimated = estimated_columns(t, plant, runs);
    TableResult { id: t.id, caption: t.caption, plant, formulation: Formulation::Thesis, columns, estimated }
}

/// One scheme on the all-pinned and the single-leader chapter-3 team.
#[derive(Debug, Clone, Serialize)]
pub struct SingleLeaderRow {
    /// Scheme.
    pub scheme: String,
    /// J_x and J_x^s with every vehicle pinned (ch3-nominal); None if the run did not complete.
    pub all_pinned: [Option<f64>; 2],
    /// J_x and J_x^s with only AUV 1 pinned (ch3-single-leader).
    pub single_leader: [Option<f64>; 2],
    /// J_x single leader / J_x all pinned.
    pub ratio: Option<f64>,
}

/// The single-leader comparison on one plant, in one formulation.
#[derive(Debug, Clone, Serialize)]
pub struct SingleLeaderTable {
    /// Plant model.
    pub plant: PlantModel,
    /// Formulation.
    pub formulation: Formulation,
    /// One row per scheme.
    pub rows: Vec<SingleLeaderRow>,
}

impl SingleLeaderRow {
    /// J_x, J_x^s all pinned, J_x, J_x^s single leader, ratio, formatted as the tables format numbers.
    pub fn cells(&self) -> [String; 5] {
        [
            fmt_num(self.all_pinned[0]),
            fmt_num(self.all_pinned[1]),
            fmt_num(self.single_leader[0]),
            fmt_num(self.single_leader[1]),
            fmt_num(self.ratio),
        ]
    }
}

fn single_leader_table(plant: PlantModel, formulation: Formulation, runs: &Runs) -> SingleLeaderTable {
    let pair = |config: &str, s: SchemeKind| -> [Option<f64>; 2] {
        match runs.get(config, s.name(), plant).filter(|r| r.completed()) {
            Some(r) => [r.value(Measure::Jx), r.value(Measure::JxS)],
            None => [None, None],
        }
    };
    let rows = SchemeKind::ALL
        .iter()
        .map(|s| {
            let all_pinned = pair(crate::results::thesis::NOMINAL, *s);
            let single_leader = pair(SINGLE_LEADER, *s);
            let ratio = match (all_pinned[0], single_leader[0]) {
                (Some(a), Some(b)) if a > 0.0 => Some(b / a),
                _ => None,
            };
            SingleLeaderRow { scheme: s.name().to_string(), all_pinned, single_leader, ratio }
        })
        .collect();
    SingleLeaderTable { plant, formulation, rows }
}

/// Runs everything and evaluates the claims, per plant and formulation.
pub fn build(opts: &ReportOptions) -> Result<Report, ReportError> {
    let mut keys = Vec::new();
    for f in &opts.formulations {
        for p in &opts.plants {
            keys.extend(table_keys(*p, *f)?);
        }
    }
    let results = par_map(&keys, opts.threads, run_key);
    let mut maps: BTreeMap<Formulation, BTreeMap<String, RunSummary>> = BTreeMap::new();
    for (k, r) in keys.iter().zip(results) {
        maps.entry(k.formulation).or_default().insert(k.id(), r?);
    }
    let sweeps = if opts.quick {
        Vec::new()
    } else {
        let jobs: Vec<SweepJob> =
            opts.formulations.iter().flat_map(|f| opts.plants.iter().flat_map(|p| sweep_jobs(*p, *f))).collect();
        par_map(&jobs, opts.threads, run_sweep)
    };
    let alpha = cooperative_alpha();
    let mut tables = Vec::new();
    let mut claims = Vec::new();
    let mut single_leader = Vec::new();
    let (mut total, mut diverged) = (0, 0);
    for f in &opts.formulations {
        let runs = Runs(maps.remove(f).unwrap_or_default());
        total += runs.0.len();
        diverged += runs.0.values().filter(|r| !r.completed()).count();
        let f_sweeps: Vec<Sweep> = sweeps.iter().filter(|w| w.formulation == *f).cloned().collect();
        for p in &opts.plants {
            for t in thesis::TABLES {
                let mut table = table_result(t, *p, &runs);
                table.formulation = *f;
                tables.push(table);
            }
            for mut c in evaluate_claims(&runs, *p, &f_sweeps, opts.quick, &alpha) {
                c.formulation = *f;
                claims.push(c);
            }
            single_leader.push(single_leader_table(*p, *f, &runs));
        }
    }
    Ok(Report {
        plants: opts.plants.clone(),
        formulations: opts.formulations.clone(),
        quick: opts.quick,
        tables,
        claims,
        sweeps,
        single_leader,
        alpha: match alpha {
            AlphaOutcome::Computed(a) => Some(a),
            AlphaOutcome::Unavailable(_) => None,
        },
        runs: total,
        diverged,
    })
}
