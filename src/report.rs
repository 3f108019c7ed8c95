//! `auvtb report thesis`: runs the scenarios behind the thesis's Tables 3.6–3.8 and 4.1–4.13 on each plant
//! model, prints our numbers beside the thesis's and evaluates the claims C1–C15 of `docs/THESIS_CLAIMS.md`.
//!
//! Every run goes through the fast in-process path ([`runner::run`]); identical runs (the same scenario,
//! scheme, plant and FDI error) are run once and shared between tables. A diverged run has no metrics: the
//! tables print "diverged", and the claims count its costs as +∞ (it violates every specification and is
//! the worst in every ordering), saying so in the deciding numbers.

use crate::config::{Resolved, Scenario};
use crate::output::{self, OutputError};
use crate::runner::{self, RunOutput, RunStats};
use crate::thesis::{self, Measure, ThesisTable};
use auv_agents::SchemeKind;
use auv_agents::controller::Controller;
use auv_agents::fdi::{FaultEstimate, FdiEmulator};
use auv_agents::game::centralized::{GameCentral, Mode};
use auv_plant::PlantModel;
use auv_plant::metrics::Metrics;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The thesis scenario files, embedded so that the report runs from any directory.
pub const THESIS_CONFIGS: &[(&str, &str)] = &[
    ("ch3-nominal.toml", include_str!("../configs/thesis/ch3-nominal.toml")),
    ("ch3-single-leader.toml", include_str!("../configs/thesis/ch3-single-leader.toml")),
    ("ch4-loe5-norecovery.toml", include_str!("../configs/thesis/ch4-loe5-norecovery.toml")),
    ("ch4-loe20-fdi20.toml", include_str!("../configs/thesis/ch4-loe20-fdi20.toml")),
    ("ch4-loe40-fdi7.toml", include_str!("../configs/thesis/ch4-loe40-fdi7.toml")),
    ("ch4-loe40-fdi7-td2.toml", include_str!("../configs/thesis/ch4-loe40-fdi7-td2.toml")),
    ("ch4-loe40-fdi7-td6.toml", include_str!("../configs/thesis/ch4-loe40-fdi7-td6.toml")),
    ("ch4-multi-2-4.toml", include_str!("../configs/thesis/ch4-multi-2-4.toml")),
    ("ch4-multi-2-4-5.toml", include_str!("../configs/thesis/ch4-multi-2-4-5.toml")),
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
    /// Formulations, in report order: the thesis's, and with offset-free tracking.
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
            formulations: vec![Formulation::Thesis, Formulation::OffsetFree],
            quick: false,
            threads: 2,
        }
    }
}

/// How the schemes track: the thesis's formulation, or with offset-free tracking
/// (`[control.offset_free] enabled`, agents/FORMATION_NOTES.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Formulation {
    /// As the thesis: no disturbance estimate.
    Thesis,
    /// Every unit cancels its input-disturbance estimate.
    OffsetFree,
}

impl Formulation {
    /// "thesis" or "offset-free".
    pub fn name(self) -> &'static str {
        match self {
            Formulation::Thesis => "thesis",
            Formulation::OffsetFree => "offset-free",
        }
    }
}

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

/// How one run ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "status", content = "reason")]
pub enum RunStatus {
    /// Ran to the end.
    Completed,
    /// The plant diverged.
    Diverged(String),
    /// The run could not start (design failure).
    Failed(String),
}

/// One run's result, as the report uses it.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// Scenario file.
    pub config: String,
    /// Scheme.
    pub scheme: String,
    /// Plant model.
    pub plant: PlantModel,
    /// FDI error override, if any.
    pub fdi_error: Option<f64>,
    /// How it ended.
    pub status: RunStatus,
    /// The measures (completed runs).
    pub metrics: Option<Metrics>,
    /// Run statistics.
    pub stats: Option<RunStats>,
    /// First controller error, if any.
    pub control_error: Option<String>,
    /// The cost the design predicted for the post-fault window, if the scheme reports one (C15's hook).
    pub predicted_cost: Option<f64>,
}

impl RunSummary {
    /// Our value of `m`; `None` if the run has none (diverged, unsettled).
    pub fn value(&self, m: Measure) -> Option<f64> {
        let stats = self.stats.as_ref();
        let met = self.metrics.as_ref();
        match m {
            Measure::Jx => met.map(|x| x.j_x),
            Measure::Jxt => met.map(|x| x.j_xt),
            Measure::JxS => met.map(|x| x.j_x_s),
            Measure::JxtS => met.map(|x| x.j_xt_s),
            Measure::Ju => met.map(|x| x.j_u),
            Measure::Jtotal => met.map(|x| x.j_total),
            Measure::Ts => met.and_then(|x| x.t_s),
            Measure::TsFormation => met.and_then(|x| x.t_s_formation),
            Measure::TSolve => stats.map(|s| s.t_solve_mean),
            Measure::TIter => stats.map(|s| s.riccati_iterations as f64),
        }
    }

    /// A cost for orderings and specifications: +∞ when the run diverged or failed.
    pub fn cost(&self, m: Measure) -> f64 {
        self.value(m).unwrap_or(f64::INFINITY)
    }

    /// Whether the run completed.
    pub fn completed(&self) -> bool {
        self.status == RunStatus::Completed
    }
}

/// Which run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunKey {
    /// Scenario file name (one of [`THESIS_CONFIGS`]).
    pub config: &'static str,
    /// Scheme.
    pub scheme: SchemeKind,
    /// Plant model.
    pub plant: PlantModel,
    /// `fdi.error` override.
    pub fdi_error: Option<f64>,
    /// The formulation.
    pub formulation: Formulation,
}

impl RunKey {
    /// The key within one formulation (the formulation is the [`Runs`] map it goes in).
    fn id(&self) -> String {
        let e = self.fdi_error.map(|e| format!("@{e:.6}")).unwrap_or_default();
        format!("{}|{}|{}{e}", self.config, self.scheme.name(), plant_name(self.plant))
    }
}

/// "nonlinear" or "linear".
pub fn plant_name(p: PlantModel) -> &'static str {
    match p {
        PlantModel::Nonlinear => "nonlinear",
        PlantModel::Linear => "linear",
    }
}

fn config_text(config: &str) -> Result<&'static str, ReportError> {
    THESIS_CONFIGS.iter().find(|(n, _)| *n == config).map(|(_, t)| *t).ok_or_else(|| ReportError::Scenario {
        config: config.to_string(),
        message: "not an embedded thesis scenario".into(),
    })
}

fn scheme_of(name: &str) -> Result<SchemeKind, ReportError> {
    name.parse::<SchemeKind>().map_err(|e| ReportError::Scenario { config: String::new(), message: format!("{e}") })
}

/// The resolved scenario of `key`.
pub fn resolve(key: &RunKey) -> Result<Resolved, ReportError> {
    let scen = |message: String| ReportError::Scenario { config: key.config.to_string(), message };
    let mut sc = Scenario::parse(config_text(key.config)?).map_err(|e| scen(e.to_string()))?;
    sc.plant.model = key.plant;
    if let Some(e) = key.fdi_error {
        sc.fdi.error = e;
    }
    sc.control.offset_free.enabled = key.formulation == Formulation::OffsetFree;
    sc.resolve(Some(key.scheme)).map_err(|e| scen(e.to_string()))
}

/// C15: the post-fault cost the scheme's designs predicted at their last redesign, summed over units
/// (performance indices [4.14], [4.24], [4.37], [4.49]; `None` for schemes without an index).
pub fn predicted_post_fault_cost(out: &RunOutput) -> Option<f64> {
    out.stats.predicted_cost
}

/// Runs one scenario.
pub fn run_key(key: &RunKey) -> Result<RunSummary, ReportError> {
    let r = resolve(key)?;
    let mut s = RunSummary {
        config: key.config.to_string(),
        scheme: key.scheme.name().to_string(),
        plant: key.plant,
        fdi_error: key.fdi_error,
        status: RunStatus::Completed,
        metrics: None,
        stats: None,
        control_error: None,
        predicted_cost: None,
    };
    match runner::run(&r) {
        Ok(out) => {
            s.predicted_cost = predicted_post_fault_cost(&out);
            s.status = match &out.failure {
                Some(e) => RunStatus::Diverged(e.to_string()),
                None => RunStatus::Completed,
            };
            s.metrics = out.metrics;
            s.stats = Some(out.stats);
            s.control_error = out.first_control_error;
        }
        Err(e) => s.status = RunStatus::Failed(e.to_string()),
    }
    Ok(s)
}

/// Maps `f` over `items` on `threads` scoped worker threads, keeping the order.
pub fn par_map<T: Sync, R: Send>(items: &[T], threads: usize, f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<R>>> = Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads.clamp(1, items.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(item) = items.get(i) else { break };
                    let r = f(item);
                    if let Ok(mut g) = slots.lock() {
                        g[i] = Some(r);
                    }
                }
            });
        }
    });
    slots.into_inner().unwrap_or_else(|p| p.into_inner()).into_iter().flatten().collect()
}

/// Where a pass/fail property stops holding at the top of a range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Boundary {
    /// No grid point of the range passes.
    NeverPasses {
        /// Start of the range.
        lo: f64,
        /// End of the range.
        hi: f64,
    },
    /// The property holds at the top of the range.
    HoldsAtTop {
        /// End of the range.
        hi: f64,
    },
    /// The property holds at `pass` and fails at `fail` just above it (|fail − pass| ≤ tolerance), and at
    /// every grid point above.
    Between {
        /// Largest value found to pass.
        pass: f64,
        /// Smallest value found to fail above it.
        fail: f64,
    },
}

impl Boundary {
    /// The largest passing value, if any.
    pub fn largest_pass(&self) -> Option<f64> {
        match *self {
            Boundary::NeverPasses { .. } => None,
            Boundary::HoldsAtTop { hi } => Some(hi),
            Boundary::Between { pass, .. } => Some(pass),
        }
    }
}

/// The largest value in [lo, hi] at which `passes` holds: a grid scan with step `grid` downward from `hi`
/// finds the highest passing grid point, then bisection narrows [pass, fail] to `tol`. The scan runs from
/// the top because the property need not be monotone: with Γ̂ = Γ(1 + ε) the steady-state error can be
/// worst at ε = 0 and best at a small positive ε, so an upward scan from 0 would stop at once; and with Γ̂
/// clamped at 1 every ε beyond the clamp is the same run, so the caller passes the clamp as `hi`.
pub fn largest_passing(lo: f64, hi: f64, grid: f64, tol: f64, mut passes: impl FnMut(f64) -> bool) -> Boundary {
    if passes(hi) {
        return Boundary::HoldsAtTop { hi };
    }
    let step = if grid > 0.0 && grid.is_finite() { grid } else { (hi - lo).max(tol) };
    let mut fail = hi;
    let mut k = 1.0;
    loop {
        let x = (hi - k * step).max(lo);
        if passes(x) {
            let mut pass = x;
            while fail - pass > tol {
                let mid = 0.5 * (pass + fail);
                if passes(mid) {
                    pass = mid;
                } else {
                    fail = mid;
                }
            }
            return Boundary::Between { pass, fail };
        }
        if x <= lo {
            return Boundary::NeverPasses { lo, hi };
        }
        fail = x;
        k += 1.0;
    }
}

/// One C12 sweep: a scheme on a scenario, the largest FDI error meeting J_x^s ≤ 0.2.
#[derive(Debug, Clone, Serialize)]
pub struct Sweep {
    /// Plant model.
    pub plant: PlantModel,
    /// Formulation.
    pub formulation: Formulation,
    /// Scenario file.
    pub config: String,
    /// LOE of the fault.
    pub loe: f64,
    /// Scheme.
    pub scheme: String,
    /// Where the spec first fails.
    pub boundary: Boundary,
    /// Upper end actually scanned: min(0.95, 1/Γ − 1), beyond which Γ̂ = Γ(1 + ε) is clamped at 1.
    pub scanned_to: f64,
    /// The thesis's value.
    pub thesis: f64,
    /// Runs made.
    pub runs: usize,
    /// Every evaluation: (ε, J_x^s; ∞ if the run diverged), ascending in ε, ε = 0 included.
    pub profile: Vec<(f64, f64)>,
}

impl Sweep {
    /// J_x^s at ε = 0 (accurate FDI).
    pub fn at_zero(&self) -> Option<f64> {
        self.profile.iter().find(|(e, _)| *e == 0.0).map(|(_, j)| *j)
    }

    /// Whether J_x^s did not change over the sweep (the scheme ignores the FDI report).
    pub fn flat(&self) -> bool {
        let (lo, hi) =
            self.profile.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (_, j)| (a.min(*j), b.max(*j)));
        self.profile.len() > 1 && hi.is_finite() && hi - lo <= 1e-9 * hi.abs()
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
    /// The claim, shortly.
    pub statement: &'static str,
    /// Verdict.
    pub verdict: Verdict,
    /// The deciding numbers, in words.
    pub detail: String,
    /// The deciding numbers by name (`null` = not available, e.g. diverged).
    pub numbers: BTreeMap<String, Option<f64>>,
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
            push(RunKey { config: c.config, scheme: scheme_of(c.scheme)?, plant, fdi_error: None, formulation });
        }
        for cfg in t.configs() {
            push(RunKey { config: cfg, scheme: SchemeKind::Lqr, plant, fdi_error: None, formulation });
        }
    }
    for scheme in SchemeKind::ALL {
        for config in [crate::thesis::NOMINAL, SINGLE_LEADER] {
            push(RunKey { config, scheme: *scheme, plant, fdi_error: None, formulation });
        }
    }
    Ok(keys)
}

struct Runs(BTreeMap<String, RunSummary>);

impl Runs {
    fn get(&self, config: &str, scheme: &str, plant: PlantModel) -> Option<&RunSummary> {
        self.0.get(&format!("{config}|{scheme}|{}", plant_name(plant)))
    }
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
    TableResult { id: t.id, caption: t.caption, plant, formulation: Formulation::Thesis, columns }
}

/// Formats a number the way the tables do: three significant digits, scientific outside [1e-3, 1e4).
pub fn fmt_num(v: Option<f64>) -> String {
    match v {
        None => "—".into(),
        Some(x) if !x.is_finite() => "∞".into(),
        Some(0.0) => "0".into(),
        Some(x) if x.abs() >= 1e4 || x.abs() < 1e-3 => format!("{x:.2e}"),
        Some(x) if x.abs() >= 100.0 => format!("{x:.0}"),
        Some(x) if x.abs() >= 10.0 => format!("{x:.1}"),
        Some(x) if x.abs() >= 1.0 => format!("{x:.2}"),
        Some(x) => format!("{x:.3}"),
    }
}

fn fc(x: f64) -> String {
    fmt_num(Some(x))
}

struct Claims<'a> {
    runs: &'a Runs,
    plant: PlantModel,
    out: Vec<ClaimResult>,
}

impl Claims<'_> {
    fn run(&self, config: &str, scheme: &str) -> Option<&RunSummary> {
        self.runs.get(config, scheme, self.plant)
    }

    /// Our cost (∞ if diverged, missing or NaN) and its name for the numbers map.
    fn cost(&self, config: &str, scheme: &str, m: Measure, nums: &mut BTreeMap<String, Option<f64>>) -> f64 {
        let run = self.run(config, scheme);
        let v = run.and_then(|r| r.value(m)).filter(|x| !x.is_nan());
        let short = config.trim_end_matches(".toml");
        nums.insert(format!("{scheme} {} ({short})", m.label()), v);
        v.unwrap_or(f64::INFINITY)
    }

    fn push(&mut self, id: &'static str, statement: &'static str, verdict: Verdict, detail: String, numbers: Nums) {
        self.out.push(ClaimResult {
            id,
            plant: self.plant,
            formulation: Formulation::Thesis,
            statement,
            verdict,
            detail,
            numbers,
        });
    }

    fn diverged_note(&self, config: &str, schemes: &[&str]) -> String {
        let d: Vec<&str> =
            schemes.iter().copied().filter(|s| self.run(config, s).is_none_or(|r| !r.completed())).collect();
        if d.is_empty() { String::new() } else { format!(" (diverged, counted as ∞: {})", d.join(", ")) }
    }
}

type Nums = BTreeMap<String, Option<f64>>;

use crate::thesis::{LOE5, LOE20, LOE40, LOE40_TD2, LOE40_TD6, MULTI_24, MULTI_245, NOMINAL};

const MPC: [&str; 3] = ["mpc-centralized", "mpc-semi", "mpc-decentralized"];
const GAME: [&str; 3] = ["game-centralized", "game-semi", "game-decentralized"];

fn ordering_claim(c: &mut Claims<'_>, id: &'static str, statement: &'static str, family: &str, schemes: [&str; 3]) {
    let mut nums = Nums::new();
    let mut parts = Vec::new();
    let mut ok = true;
    for m in [Measure::Jx, Measure::Jxt] {
        let v: Vec<f64> = schemes.iter().map(|s| c.cost(NOMINAL, s, m, &mut nums)).collect();
        let holds = v[0] < v[1] && v[1] < v[2];
        ok &= holds;
        parts.push(format!(
            "{family} {}: {} < {} < {} {}",
            m.label(),
            fc(v[0]),
            fc(v[1]),
            fc(v[2]),
            if holds { "holds" } else { "does not hold" }
        ));
    }
    let detail = format!("{}{}", parts.join("; "), c.diverged_note(NOMINAL, &schemes));
    c.push(id, statement, Verdict::of(ok), detail, nums);
}

fn spec_line(c: &Claims<'_>, config: &str, schemes: &[&str], nums: &mut Nums) -> Vec<(String, f64)> {
    schemes.iter().map(|s| (s.to_string(), c.cost(config, s, Measure::JxS, nums))).collect()
}

fn fmt_spec(v: &[(String, f64)]) -> String {
    v.iter().map(|(s, x)| format!("{s} {}", fc(*x))).collect::<Vec<_>>().join(", ")
}

/// C8–C10: centralized and semi meet J_x^s ≤ 0.2, decentralized MPC violates it.
fn fault_spec_claim(c: &mut Claims<'_>, id: &'static str, statement: &'static str, config: &str, with_game: bool) {
    let mut nums = Nums::new();
    let mpc = spec_line(c, config, &MPC, &mut nums);
    let meet_mpc = mpc[0].1 <= DEGRADED_SPEC && mpc[1].1 <= DEGRADED_SPEC;
    let dec_violates = mpc[2].1 > DEGRADED_SPEC;
    let game = spec_line(c, config, &GAME, &mut nums);
    let meet_game = game[0].1 <= DEGRADED_SPEC && game[1].1 <= DEGRADED_SPEC;
    let ok = meet_mpc && dec_violates && (!with_game || meet_game);
    let mut detail = format!(
        "J_x^s (spec ≤ {DEGRADED_SPEC}): {}; centralized/semi meet it: {}; decentralized MPC violates it: {}",
        fmt_spec(&mpc),
        yes(meet_mpc),
        yes(dec_violates)
    );
    let _ = write!(
        detail,
        ". Game{}: {}; centralized/semi meet it: {} (the thesis's own game-decentralized J_x^s is 0.13, within the spec)",
        if with_game { " (decides too)" } else { " (for information)" },
        fmt_spec(&game),
        yes(meet_game)
    );
    let mut all: Vec<&str> = MPC.to_vec();
    all.extend(GAME);
    detail.push_str(&c.diverged_note(config, &all));
    c.push(id, statement, Verdict::of(ok), detail, nums);
}

fn yes(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

fn evaluate_claims(
    runs: &Runs,
    plant: PlantModel,
    sweeps: &[Sweep],
    quick: bool,
    alpha: &AlphaOutcome,
) -> Vec<ClaimResult> {
    let mut c = Claims { runs, plant, out: Vec::new() };
    ordering_claim(&mut c, "C1", "MPC: J_x and J_x̃ order centralized < semi < decentralized (Table 3.6)", "MPC", MPC);

    {
        let mut nums = Nums::new();
        let jc = c.cost(NOMINAL, MPC[0], Measure::Jx, &mut nums);
        let js = c.cost(NOMINAL, MPC[1], Measure::Jx, &mut nums);
        let uc = c.cost(NOMINAL, MPC[0], Measure::Ju, &mut nums);
        let us = c.cost(NOMINAL, MPC[1], Measure::Ju, &mut nums);
        // "Within 5 % of centralized" needs a finite reference: a diverged centralized run (J_x = ∞) is not
        // one that semi is close to, so the claim does not hold then.
        let within = jc.is_finite() && js <= 1.05 * jc;
        let lower_u = us < uc;
        let rel = if jc.is_finite() && js.is_finite() { (js / jc - 1.0) * 100.0 } else { f64::NAN };
        nums.insert("semi/centralized J_x − 1 [%]".into(), rel.is_finite().then_some(rel));
        let detail = format!(
            "semi J_x {} vs centralized {} ({:+.1} %, limit +5 %): {}; J_u semi {} < centralized {}: {}{}",
            fc(js),
            fc(jc),
            rel,
            yes(within),
            fc(us),
            fc(uc),
            yes(lower_u),
            c.diverged_note(NOMINAL, &MPC[..2])
        );
        c.push(
            "C2",
            "MPC: semi J_x within 5 % of centralized, with lower J_u",
            Verdict::of(within && lower_u),
            detail,
            nums,
        );
    }

    {
        let mut nums = Nums::new();
        let v = spec_line(&c, NOMINAL, &MPC, &mut nums);
        let semi_ok = v[1].1 <= NOMINAL_SPEC;
        let dec_worst = v[2].1 >= v[0].1 && v[2].1 >= v[1].1;
        let detail = format!(
            "J_x^s: {}; semi ≤ {NOMINAL_SPEC}: {}; decentralized the worst: {}{}",
            fmt_spec(&v),
            yes(semi_ok),
            yes(dec_worst),
            c.diverged_note(NOMINAL, &MPC)
        );
        c.push(
            "C3",
            "MPC: semi J_x^s ≤ 0.1; decentralized J_x^s the worst",
            Verdict::of(semi_ok && dec_worst),
            detail,
            nums,
        );
    }

    ordering_claim(
        &mut c,
        "C4",
        "Game: J_x and J_x̃ order centralized < semi < decentralized (Table 3.7)",
        "game",
        GAME,
    );

    {
        let mut nums = Nums::new();
        let v: Vec<f64> = GAME.iter().map(|s| c.cost(NOMINAL, s, Measure::Ju, &mut nums)).collect();
        let ok = v[2] < v[1] && v[1] < v[0];
        let detail = format!(
            "game J_u: decentralized {} < semi {} < centralized {}: {}{}",
            fc(v[2]),
            fc(v[1]),
            fc(v[0]),
            yes(ok),
            c.diverged_note(NOMINAL, &GAME)
        );
        c.push("C5", "Game: J_u orders decentralized < semi < centralized", Verdict::of(ok), detail, nums);
    }

    {
        let mut nums = Nums::new();
        let (nc, co) = ("game-centralized", "game-cooperative");
        let xt = (c.cost(NOMINAL, nc, Measure::Jxt, &mut nums), c.cost(NOMINAL, co, Measure::Jxt, &mut nums));
        let tot = (c.cost(NOMINAL, nc, Measure::Jtotal, &mut nums), c.cost(NOMINAL, co, Measure::Jtotal, &mut nums));
        let x = (c.cost(NOMINAL, nc, Measure::Jx, &mut nums), c.cost(NOMINAL, co, Measure::Jx, &mut nums));
        let (a, b, d) = (xt.1 < xt.0, tot.1 < tot.0, x.1 > x.0);
        let detail = format!(
            "cooperative vs non-cooperative: J_x̃ {} < {}: {}; J_total {} < {}: {}; J_x {} > {}: {}{}",
            fc(xt.1),
            fc(xt.0),
            yes(a),
            fc(tot.1),
            fc(tot.0),
            yes(b),
            fc(x.1),
            fc(x.0),
            yes(d),
            c.diverged_note(NOMINAL, &[nc, co])
        );
        c.push(
            "C6",
            "Cooperative centralized game: lower J_x̃ and J_total, higher J_x than non-cooperative (Table 3.8)",
            Verdict::of(a && b && d),
            detail,
            nums,
        );
    }

    {
        let mut nums = Nums::new();
        // The median is robust to the preemption a shared machine adds to single steps; the mean is printed too.
        let median = |scheme: &str| c.run(NOMINAL, scheme).and_then(|r| r.stats.as_ref()).map(|s| s.t_solve_median);
        let mean = |scheme: &str| c.run(NOMINAL, scheme).and_then(|r| r.value(Measure::TSolve));
        let (tc, ts) = (median(MPC[0]), median(MPC[1]));
        let (mc, ms) = (mean(MPC[0]), mean(MPC[1]));
        nums.insert("mpc-centralized t_solve median [s]".into(), tc);
        nums.insert("mpc-semi t_solve median [s] (one agent)".into(), ts);
        nums.insert("mpc-centralized t_solve mean [s]".into(), mc);
        nums.insert("mpc-semi t_solve mean [s] (one agent)".into(), ms);
        match (tc, ts) {
            (Some(tc), Some(ts)) if ts > 0.0 => {
                let ratio = tc / ts;
                nums.insert("ratio (medians)".into(), Some(ratio));
                let detail = format!(
                    "median solve per unit step: centralized {:.3} ms vs semi {:.3} ms (one agent's QP; means {:.3} vs \
                     {:.3} ms): {:.1}× (thesis 0.53 s vs 0.06 s ≈ 9×; \"much faster\" taken as ≥ 2×; wall-clock, so \
                     it varies with machine load)",
                    tc * 1e3,
                    ts * 1e3,
                    mc.unwrap_or(f64::NAN) * 1e3,
                    ms.unwrap_or(f64::NAN) * 1e3,
                    ratio
                );
                c.push(
                    "C7",
                    "Semi MPC solves per step much faster than centralized",
                    Verdict::of(ratio >= 2.0),
                    detail,
                    nums,
                );
            }
            _ => c.push(
                "C7",
                "Semi MPC solves per step much faster than centralized",
                Verdict::NotEvaluated,
                "not evaluated: no solve times (a run failed to start)".into(),
                nums,
            ),
        }
    }

    fault_spec_claim(
        &mut c,
        "C8",
        "5 % LOE, no recovery: centralized and semi meet J_x^s ≤ 0.2, decentralized MPC violates it (Table 4.1)",
        LOE5,
        false,
    );
    fault_spec_claim(
        &mut c,
        "C9",
        "20 % LOE, 20 % FDI error: centralized and semi accommodation meet the spec, decentralized MPC violates it (Table 4.2)",
        LOE20,
        false,
    );
    fault_spec_claim(&mut c, "C10", "40 % LOE, 7 % FDI error: as C9 (Tables 4.3, 4.9)", LOE40, true);

    {
        let mut nums = Nums::new();
        let mut parts = Vec::new();
        let mut ok = true;
        for scheme in ["mpc-semi", "game-semi"] {
            let cfgs = [LOE40_TD2, LOE40, LOE40_TD6];
            let tot: Vec<f64> = cfgs.iter().map(|f| c.cost(f, scheme, Measure::Jtotal, &mut nums)).collect();
            let xs: Vec<f64> = cfgs.iter().map(|f| c.cost(f, scheme, Measure::JxS, &mut nums)).collect();
            let grows = tot[0] < tot[1] && tot[1] < tot[2];
            let (lo, hi) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
            let same = hi.is_finite() && hi - lo <= 0.1 * hi;
            ok &= grows && same;
            let (tlo, thi) = tot.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
            let identical = thi.is_finite() && thi - tlo <= 1e-9 * thi.abs();
            let note = if identical {
                " (the three runs are identical after t_f: the scheme does not act on the FDI report, so t_d has no effect)"
            } else {
                ""
            };
            parts.push(format!(
                "{scheme}: J_total t_d = 2/4/6 s: {} < {} < {}: {}; J_x^s {} / {} / {} the same (spread ≤ 10 %): {}{}{}",
                fc(tot[0]),
                fc(tot[1]),
                fc(tot[2]),
                yes(grows),
                fc(xs[0]),
                fc(xs[1]),
                fc(xs[2]),
                yes(same),
                note,
                c.diverged_note(LOE40_TD2, &[scheme])
            ));
        }
        c.push(
            "C11",
            "FDI delay 2/4/6 s: J_total grows with t_d, J_x^s stays the same (Tables 4.4, 4.10)",
            Verdict::of(ok),
            parts.join("; "),
            nums,
        );
    }

    {
        let statement = "Largest FDI error meeting J_x^s ≤ 0.2 is smaller for semi than for centralized (sweep)";
        let mine: Vec<&Sweep> = sweeps.iter().filter(|s| s.plant == plant).collect();
        if quick || mine.is_empty() {
            c.push(
                "C12",
                statement,
                Verdict::NotEvaluated,
                "not evaluated: the FDI-error sweep was skipped (--quick)".into(),
                Nums::new(),
            );
        } else {
            let mut nums = Nums::new();
            let mut parts = Vec::new();
            let mut missing = Vec::new();
            let mut ok = true;
            for (loe, cfg) in [(0.2, LOE20), (0.4, LOE40)] {
                for (family, cen, semi) in
                    [("MPC", "mpc-centralized", "mpc-semi"), ("game", "game-centralized", "game-semi")]
                {
                    let find = |s: &str| mine.iter().find(|w| w.config == cfg && w.scheme == s);
                    let (Some(a), Some(b)) = (find(cen), find(semi)) else {
                        // A pair without both sweeps decides nothing; the claim must not hold by omission.
                        missing.push(format!("{}% LOE {family}", loe * 100.0));
                        continue;
                    };
                    let ea = a.boundary.largest_pass();
                    let eb = b.boundary.largest_pass();
                    nums.insert(format!("{cen} ε_max ({}% LOE)", loe * 100.0), ea);
                    nums.insert(format!("{semi} ε_max ({}% LOE)", loe * 100.0), eb);
                    let smaller = matches!((ea, eb), (Some(x), Some(y)) if y < x) || (ea.is_some() && eb.is_none());
                    ok &= smaller;
                    parts.push(format!(
                        "{}% LOE {family}: semi {} vs centralized {} (thesis {:.0} % vs {:.0} %): {}",
                        loe * 100.0,
                        describe(b),
                        describe(a),
                        b.thesis * 100.0,
                        a.thesis * 100.0,
                        yes(smaller)
                    ));
                }
            }
            if missing.is_empty() {
                c.push("C12", statement, Verdict::of(ok), parts.join("; "), nums);
            } else {
                let mut detail = format!("not evaluated: no sweep pair for {}", missing.join(", "));
                if !parts.is_empty() {
                    let _ = write!(detail, "; {}", parts.join("; "));
                }
                c.push("C12", statement, Verdict::NotEvaluated, detail, nums);
            }
        }
    }

    {
        let mut nums = Nums::new();
        let schemes = ["mpc-centralized", "mpc-semi", "game-centralized", "game-semi"];
        let a = spec_line(&c, MULTI_24, &schemes, &mut nums);
        let b = spec_line(&c, MULTI_245, &schemes, &mut nums);
        let ok = a.iter().chain(&b).all(|(_, x)| *x <= DEGRADED_SPEC);
        let detail = format!(
            "J_x^s (spec ≤ {DEGRADED_SPEC}): faults on 2, 4: {}; faults on 2, 4, 5: {}{}{}",
            fmt_spec(&a),
            fmt_spec(&b),
            c.diverged_note(MULTI_24, &schemes),
            c.diverged_note(MULTI_245, &schemes)
        );
        c.push(
            "C13",
            "Multiple faulty agents: centralized and semi meet the spec (Tables 4.5, 4.6, 4.11, 4.12)",
            Verdict::of(ok),
            detail,
            nums,
        );
    }

    {
        let statement =
            "Cooperative accommodation with bargaining gives the faulty agents (2, 4, 5) lower α (Table 4.13)";
        // The run's own α (stats.alpha, re-bargained online after the FDI reports) when it ran; the replayed
        // design otherwise, and as a cross-check.
        let from_run =
            c.run(MULTI_245, "game-cooperative").and_then(|r| r.stats.as_ref()).and_then(|s| s.alpha.clone());
        let replayed = match alpha {
            AlphaOutcome::Computed(a) => Some(a.clone()),
            AlphaOutcome::Unavailable(_) => None,
        };
        let source = match (&from_run, &replayed) {
            (Some(a), Some(b)) => format!(
                "as the game-cooperative run reported it (stats.alpha); the replayed design agrees: {}",
                yes(a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9))
            ),
            (Some(_), None) => "as the game-cooperative run reported it (stats.alpha)".to_string(),
            _ => "replayed: the scenario's FDI reports fed into the cooperative design".to_string(),
        };
        let chosen = match from_run.or(replayed) {
            Some(a) => AlphaOutcome::Computed(a),
            None => alpha.clone(),
        };
        match &chosen {
            AlphaOutcome::Computed(a) => {
                let mut nums = Nums::new();
                for (i, (x, t)) in a.iter().zip(thesis::ALPHA_4_13).enumerate() {
                    nums.insert(format!("α_{} ours", i + 1), Some(*x));
                    nums.insert(format!("α_{} thesis", i + 1), Some(t));
                }
                let healthy_min = [0usize, 2].iter().filter_map(|i| a.get(*i)).copied().fold(f64::INFINITY, f64::min);
                let faulty_max =
                    [1usize, 3, 4].iter().filter_map(|i| a.get(*i)).copied().fold(f64::NEG_INFINITY, f64::max);
                let ok = a.len() == 5 && a.iter().all(|x| x.is_finite()) && faulty_max < healthy_min;
                let detail = format!(
                    "α = [{}] (thesis [{}]); largest faulty-agent weight {} < smallest healthy weight {}: {} \
                     (α is a property of the design; {source})",
                    a.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", "),
                    thesis::ALPHA_4_13.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", "),
                    fc(faulty_max),
                    fc(healthy_min),
                    yes(ok)
                );
                c.push("C14", statement, Verdict::of(ok), detail, nums);
            }
            AlphaOutcome::Unavailable(why) => c.push(
                "C14",
                statement,
                Verdict::NotEvaluated,
                format!("not evaluated: α not reported ({why})"),
                Nums::new(),
            ),
        }
    }

    {
        let statement = "The performance index predicts the post-fault cost's growth with FDI error and delay";
        let mut nums = Nums::new();
        let cfgs = [LOE40_TD2, LOE40, LOE40_TD6];
        let scheme = "game-semi";
        let pred: Vec<Option<f64>> = cfgs.iter().map(|f| c.run(f, scheme).and_then(|r| r.predicted_cost)).collect();
        if pred.iter().all(Option::is_some) {
            let p: Vec<f64> = pred.iter().flatten().copied().collect();
            let sim: Vec<f64> = cfgs.iter().map(|f| c.cost(f, scheme, Measure::Jtotal, &mut nums)).collect();
            for (f, v) in cfgs.iter().zip(&p) {
                nums.insert(format!("{scheme} predicted ({})", f.trim_end_matches(".toml")), Some(*v));
            }
            let others: Vec<String> = ["game-centralized", "game-cooperative", "game-decentralized"]
                .iter()
                .filter_map(|s| {
                    let r = c.run(LOE40, s)?;
                    let v = r.predicted_cost?;
                    nums.insert(format!("{s} predicted ({})", LOE40.trim_end_matches(".toml")), Some(v));
                    Some(format!("{s} {} (J_total {})", fc(v), fc(r.cost(Measure::Jtotal))))
                })
                .collect();
            // A non-finite prediction predicts nothing, and a diverged run (J_total = ∞) is a cost the finite
            // index did not predict: neither may let the claim hold through the comparisons below.
            let finite = p.iter().chain(&sim).all(|x| x.is_finite());
            let ok = finite && (p[0] < p[1]) == (sim[0] < sim[1]) && (p[1] < p[2]) == (sim[1] < sim[2]);
            let mut detail = format!(
                "{scheme} [4.37], summed over agents, t_d = 2/4/6 s: predicted {} / {} / {} vs simulated J_total {} / {} / {}: \
                 growth agrees: {}. At 40 % LOE, t_d = 4 s: {}. The run-time index takes Γ := Γ̂ (an agent cannot know \
                 its estimation error), so its growth with ε is not observable in a run; that part is checked \
                 analytically in auv-agents (game::tests, C15)",
                fc(p[0]),
                fc(p[1]),
                fc(p[2]),
                fc(sim[0]),
                fc(sim[1]),
                fc(sim[2]),
                yes(ok),
                if others.is_empty() { "no other game scheme ran".to_string() } else { others.join(", ") }
            );
            for f in cfgs {
                let note = c.diverged_note(f, &[scheme]);
                if !note.is_empty() {
                    let _ = write!(detail, "; {}{note}", f.trim_end_matches(".toml"));
                }
            }
            if !finite {
                detail.push_str("; a non-finite prediction or a diverged run does not bear the claim out");
            }
            c.push("C15", statement, Verdict::of(ok), detail, nums);
        } else {
            c.push(
                "C15",
                statement,
                Verdict::NotEvaluated,
                format!("not evaluated: {scheme} reported no predicted cost for one of the t_d = 2/4/6 s runs"),
                nums,
            );
        }
    }
    c.out
}

fn describe(w: &Sweep) -> String {
    let mut d = match w.boundary {
        Boundary::NeverPasses { .. } => "no ε in range meets the spec".to_string(),
        Boundary::HoldsAtTop { .. } => {
            format!("≥ {:.1} % (meets the spec up to the clamp Γ̂ = 1 at ε = {:.3})", w.scanned_to * 100.0, w.scanned_to)
        }
        Boundary::Between { pass, fail } => format!("{:.1} % (fails at {:.1} %)", pass * 100.0, fail * 100.0),
    };
    if w.flat() {
        d.push_str(", J_x^s independent of ε: the scheme does not act on the FDI report");
    } else if let Some(j0) = w.at_zero().filter(|j| *j > DEGRADED_SPEC) {
        let _ = write!(d, ", and fails at ε = 0 too (J_x^s {}): accurate FDI is not the best case", fc(j0));
    }
    d
}

/// C14's figure: the cooperative design's α, or why it is not available.
#[derive(Debug, Clone)]
pub enum AlphaOutcome {
    /// α.
    Computed(Vec<f64>),
    /// Why not.
    Unavailable(String),
}

/// Hook for C14: the cooperative centralized design's bargaining weights α after the FDI reports of the Table
/// 4.13 scenario (40 / 20 / 40 % LOE on 2, 4, 5, 7 % error), by replaying the scenario's FDI reports into a
/// stand-alone cooperative design (C14 prefers the run's own `stats.alpha` and cross-checks the two).
pub fn cooperative_alpha() -> AlphaOutcome {
    let key = RunKey {
        config: MULTI_245,
        scheme: SchemeKind::GameCooperative,
        plant: PlantModel::Nonlinear,
        fdi_error: None,
        formulation: Formulation::Thesis,
    };
    let r = match resolve(&key) {
        Ok(r) => r,
        Err(e) => return AlphaOutcome::Unavailable(e.to_string()),
    };
    let mut design = match GameCentral::new(&r.design, Mode::Cooperative) {
        Ok(d) => d,
        Err(e) => return AlphaOutcome::Unavailable(format!("cooperative design: {e}")),
    };
    let fdi = FdiEmulator::new(&r.faults, r.scenario.fdi.delay, r.scenario.fdi.error);
    for rep in fdi.reports() {
        let Some(vehicle) = r.ids.get(rep.vehicle).copied() else { continue };
        if let Err(e) = design.on_fault_estimate(&FaultEstimate {
            vehicle,
            gamma_hat: rep.gamma_hat,
            delay: Some(r.scenario.fdi.delay),
        }) {
            return AlphaOutcome::Unavailable(format!("cooperative redesign: {e}"));
        }
    }
    match design.alpha() {
        Some(a) => AlphaOutcome::Computed(a.to_vec()),
        None => AlphaOutcome::Unavailable("the cooperative design has no bargaining weights".into()),
    }
}

/// The sweeps C12 needs on `plant`: (scenario, LOE, scheme, the thesis's value).
type SweepJob = (PlantModel, Formulation, &'static str, f64, SchemeKind, f64);

fn sweep_jobs(plant: PlantModel, formulation: Formulation) -> Vec<SweepJob> {
    let mut v = Vec::new();
    for (loe, cen, semi) in thesis::MAX_FDI_ERROR {
        let cfg = if loe < 0.3 { LOE20 } else { LOE40 };
        for (s, th) in [
            (SchemeKind::MpcCentralized, cen),
            (SchemeKind::MpcSemi, semi),
            (SchemeKind::GameCentralized, cen),
            (SchemeKind::GameSemi, semi),
        ] {
            v.push((plant, formulation, cfg, loe, s, th));
        }
    }
    v
}

fn run_sweep(job: &SweepJob) -> Sweep {
    let (plant, formulation, config, loe, scheme, thesis) = *job;
    let mut sweep = sweep_with(plant, config, loe, scheme, thesis, |e| {
        let key = RunKey { config, scheme, plant, fdi_error: Some(e), formulation };
        run_key(&key).map(|r| r.cost(Measure::JxS)).unwrap_or(f64::INFINITY)
    });
    sweep.formulation = formulation;
    sweep
}

/// C12's sweep of one scheme with `j_x_s(ε)` giving J_x^s at FDI error ε (+∞ for a diverged run; NaN counts
/// as failing): the largest ε in [0, min(0.95, 1/Γ − 1)] meeting J_x^s ≤ 0.2, by [`largest_passing`].
pub fn sweep_with(
    plant: PlantModel,
    config: &str,
    loe: f64,
    scheme: SchemeKind,
    thesis: f64,
    mut j_x_s: impl FnMut(f64) -> f64,
) -> Sweep {
    // Γ̂ = Γ(1 + ε) is clamped at 1: every ε ≥ 1/Γ − 1 is the same run (no accommodation of the X axis).
    let clamp = 1.0 / (1.0 - loe) - 1.0;
    let hi = SWEEP_RANGE[1].min(clamp);
    let mut eval = |profile: &mut Vec<(f64, f64)>, e: f64| {
        let j = j_x_s(e);
        profile.push((e, j));
        j
    };
    let mut profile: Vec<(f64, f64)> = Vec::new();
    let boundary =
        largest_passing(SWEEP_RANGE[0], hi, SWEEP_GRID, SWEEP_TOL, |e| eval(&mut profile, e) <= DEGRADED_SPEC);
    if !profile.iter().any(|(e, _)| *e == SWEEP_RANGE[0]) {
        eval(&mut profile, SWEEP_RANGE[0]);
    }
    profile.sort_by(|a, b| a.0.total_cmp(&b.0));
    Sweep {
        plant,
        formulation: Formulation::Thesis,
        config: config.to_string(),
        loe,
        scheme: scheme.name().to_string(),
        boundary,
        scanned_to: hi,
        thesis,
        runs: profile.len(),
        profile,
    }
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
            let all_pinned = pair(crate::thesis::NOMINAL, *s);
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

fn status_cell(s: &RunStatus) -> &'static str {
    match s {
        RunStatus::Completed => "",
        RunStatus::Diverged(_) => " **diverged**",
        RunStatus::Failed(_) => " **failed**",
    }
}

/// The report as markdown.
pub fn markdown(r: &Report) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Thesis reproduction report\n");
    let _ = writeln!(
        s,
        "Generated by `auvtb report thesis`. Each table prints our value beside the thesis's (`ours / thesis`; \
         — where either has none). The `lqr` columns are the project's baseline, not in the thesis. Chapter-4 \
         metrics are taken after t_f = 40 s. {} distinct runs, {} diverged or failed.\n",
        r.runs, r.diverged
    );
    for (f, p) in r.formulations.iter().flat_map(|f| r.plants.iter().map(move |p| (*f, *p))) {
        let p = &p;
        let _ = writeln!(s, "## {} plant, {} formulation\n", plant_name(*p), f.name());
        for t in r.tables.iter().filter(|t| t.plant == *p && t.formulation == f) {
            let _ = writeln!(s, "### Table {}: {}\n", t.id, t.caption);
            let _ = write!(s, "| measure |");
            for c in &t.columns {
                let _ = write!(s, " {} ({}){} |", c.label, c.scheme, status_cell(&c.status));
            }
            let _ = write!(s, "\n|---|");
            for _ in &t.columns {
                let _ = write!(s, "---|");
            }
            s.push('\n');
            for m in Measure::ALL {
                let _ = write!(s, "| {} |", m.label());
                for c in &t.columns {
                    let ours = c.ours.get(m.label()).copied().flatten();
                    let th = c.thesis.get(m.label()).copied().flatten();
                    let cell = if c.scheme == "lqr" {
                        fmt_num(ours)
                    } else if !matches!(c.status, RunStatus::Completed) && m.index() < 8 {
                        format!("diverged / {}", fmt_num(th))
                    } else {
                        format!("{} / {}", fmt_num(ours), fmt_num(th))
                    };
                    let _ = write!(s, " {cell} |");
                }
                s.push('\n');
            }
            for c in &t.columns {
                if let RunStatus::Diverged(e) | RunStatus::Failed(e) = &c.status {
                    let _ = writeln!(s, "\n{} ({}): {e}", c.label, c.scheme);
                }
            }
            s.push('\n');
        }
        if let Some(sl) = r.single_leader.iter().find(|t| t.plant == *p && t.formulation == f) {
            let _ = writeln!(
                s,
                "### Single leader (ch3-single-leader: only AUV 1 pinned) against every vehicle pinned (ch3-nominal)\n"
            );
            let _ = writeln!(
                s,
                "| scheme | J_x all pinned | J_x^s all pinned | J_x single leader | J_x^s single leader | ratio |\n|---|---|---|---|---|---|"
            );
            for row in &sl.rows {
                let _ = writeln!(s, "| {} | {} |", row.scheme, row.cells().join(" | "));
            }
            s.push('\n');
        }
        let _ = writeln!(s, "### Claims ({} plant, {} formulation)\n", plant_name(*p), f.name());
        let _ = writeln!(s, "| claim | verdict | deciding numbers |\n|---|---|---|");
        for c in r.claims.iter().filter(|c| c.plant == *p && c.formulation == f) {
            let _ = writeln!(
                s,
                "| {} {} | **{}** | {} |",
                c.id,
                c.statement,
                c.verdict.as_str(),
                c.detail.replace('|', "\\|")
            );
        }
        s.push('\n');
    }
    if !r.sweeps.is_empty() {
        let _ = writeln!(s, "## C12 sweeps (largest FDI error with J_x^s ≤ {DEGRADED_SPEC})\n");
        let _ =
            writeln!(s, "| plant | formulation | LOE | scheme | ours | thesis | runs |\n|---|---|---|---|---|---|---|");
        for w in &r.sweeps {
            let _ = writeln!(
                s,
                "| {} | {} | {:.0} % | {} | {} | {:.0} % | {} |",
                plant_name(w.plant),
                w.formulation.name(),
                w.loe * 100.0,
                w.scheme,
                describe(w),
                w.thesis * 100.0,
                w.runs
            );
        }
        s.push('\n');
    }
    s
}

/// A compact text version for the terminal.
pub fn compact(r: &Report) -> String {
    let mut s = String::new();
    let short = [Measure::Jx, Measure::Jxt, Measure::JxS, Measure::Ju, Measure::Jtotal];
    for (f, p) in r.formulations.iter().flat_map(|f| r.plants.iter().map(move |p| (*f, *p))) {
        let p = &p;
        let _ = writeln!(s, "== {} plant, {} formulation ==", plant_name(*p), f.name());
        for t in r.tables.iter().filter(|t| t.plant == *p && t.formulation == f) {
            let _ = writeln!(s, "Table {} — {}  (ours/thesis)", t.id, t.caption);
            for c in &t.columns {
                let cells: Vec<String> = short
                    .iter()
                    .map(|m| {
                        let ours = c.ours.get(m.label()).copied().flatten();
                        let th = c.thesis.get(m.label()).copied().flatten();
                        if c.scheme == "lqr" {
                            format!("{} {}", m.label(), fmt_num(ours))
                        } else {
                            format!("{} {}/{}", m.label(), fmt_num(ours), fmt_num(th))
                        }
                    })
                    .collect();
                let mark = if matches!(c.status, RunStatus::Completed) { "" } else { " [DIVERGED]" };
                let _ = writeln!(s, "  {:<34} {}{mark}", format!("{} ({})", c.label, c.scheme), cells.join("  "));
            }
        }
        if let Some(sl) = r.single_leader.iter().find(|t| t.plant == *p && t.formulation == f) {
            let _ = writeln!(s, "-- single leader vs all pinned: J_x (J_x^s) --");
            for row in &sl.rows {
                let [a, a_s, b, b_s, ratio] = row.cells();
                let _ = writeln!(
                    s,
                    "  {:<20} all pinned {a} ({a_s})  single leader {b} ({b_s})  ratio {ratio}",
                    row.scheme
                );
            }
        }
        let _ = writeln!(s, "-- claims ({} plant, {} formulation) --", plant_name(*p), f.name());
        for c in r.claims.iter().filter(|c| c.plant == *p && c.formulation == f) {
            let _ = writeln!(s, "  {:<4} {:<14} {}", c.id, c.verdict.as_str(), c.detail);
        }
    }
    let _ = writeln!(s, "{} distinct runs, {} diverged or failed", r.runs, r.diverged);
    s
}

/// Writes `report.md` and `report.json` into `dir` (atomically); returns the paths.
pub fn write(dir: &Path, r: &Report) -> Result<Vec<PathBuf>, ReportError> {
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Dir { path: dir.to_path_buf(), source })?;
    let md = dir.join("report.md");
    let json = dir.join("report.json");
    output::write_atomic(&md, markdown(r).as_bytes())?;
    output::write_atomic(&json, to_json(r)?.as_bytes())?;
    Ok(vec![md, json])
}

/// report.json's text.
pub fn to_json(r: &Report) -> Result<String, ReportError> {
    Ok(serde_json::to_string_pretty(r)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bisection_finds_a_known_threshold() {
        let threshold = 0.3137;
        let mut calls = 0;
        let b = largest_passing(0.0, 0.95, SWEEP_GRID, 1e-3, |x| {
            calls += 1;
            x <= threshold
        });
        let Boundary::Between { pass, fail } = b else { panic!("{b:?}") };
        assert!(pass <= threshold && fail > threshold && fail - pass <= 1e-3, "{pass} {fail}");
        assert!(calls < 30, "{calls} evaluations");
    }

    #[test]
    fn bisection_edges() {
        assert_eq!(largest_passing(0.0, 0.95, 0.05, 1e-3, |_| true), Boundary::HoldsAtTop { hi: 0.95 });
        assert_eq!(largest_passing(0.0, 0.95, 0.05, 1e-3, |_| false), Boundary::NeverPasses { lo: 0.0, hi: 0.95 });
        // Not monotone: fails at ε = 0, passes on [0.03, 0.12], fails above; the upper boundary is reported.
        let b = largest_passing(0.0, 0.25, 0.05, 1e-3, |x| (0.03..=0.12).contains(&x));
        let Boundary::Between { pass, fail } = b else { panic!("{b:?}") };
        assert!(pass <= 0.12 && fail > 0.12 && fail - pass <= 1e-3, "{pass} {fail}");
    }

    #[test]
    fn chapter_4_tables_are_all_present() {
        for i in 1..=13 {
            let id = format!("4.{i}");
            let t = thesis::table(&id).unwrap_or_else(|| panic!("table {id} missing"));
            assert!(t.columns.len() >= 2, "table {id}");
            for c in t.columns {
                assert!(THESIS_CONFIGS.iter().any(|(n, _)| *n == c.config), "{id}: {}", c.config);
                assert!(c.scheme.parse::<SchemeKind>().is_ok(), "{id}: {}", c.scheme);
                assert!(c.values[..8].iter().filter(|v| v.is_some()).count() >= 7, "{id}: {:?}", c.values);
            }
        }
        for id in ["3.6", "3.7", "3.8"] {
            assert!(thesis::table(id).is_some());
        }
        assert_eq!(thesis::table("4.1").map(|t| t.columns[2].values[Measure::JxS.index()]), Some(Some(1.74)));
        assert_eq!(thesis::table("4.13").map(|t| t.columns[1].values[Measure::JxS.index()]), Some(Some(0.19)));
    }

    #[test]
    fn every_embedded_config_resolves_for_every_table_scheme() {
        for t in thesis::TABLES {
            for c in t.columns {
                let key = RunKey {
                    config: c.config,
                    scheme: c.scheme.parse().unwrap_or(SchemeKind::Lqr),
                    plant: PlantModel::Linear,
                    fdi_error: None,
                    formulation: Formulation::OffsetFree,
                };
                assert!(resolve(&key).is_ok_and(|r| r.design.control.offset_free.enabled), "{} {}", c.config, c.scheme);
            }
        }
    }

    // ---- C12's sweep (`sweep_with`) on synthetic J_x^s(ε) ----

    /// A J_x^s(ε) that meets the spec exactly on ε ≤ `threshold`.
    fn step_at(threshold: f64) -> impl FnMut(f64) -> f64 {
        move |e| if e <= threshold { 0.1 } else { 0.3 }
    }

    #[test]
    fn sweep_finds_a_known_threshold_and_records_every_run() {
        // Monotone, threshold inside the range (40 % LOE: scanned up to the clamp 1/0.6 − 1 = 0.667).
        let mut calls = 0;
        let w = sweep_with(PlantModel::Linear, LOE40, 0.4, SchemeKind::MpcSemi, 0.07, |e| {
            calls += 1;
            step_at(0.2137)(e)
        });
        assert!((w.scanned_to - (1.0 / 0.6 - 1.0)).abs() < 1e-12, "{}", w.scanned_to);
        let Boundary::Between { pass, fail } = w.boundary else { panic!("{:?}", w.boundary) };
        assert!(pass <= 0.2137 && fail > 0.2137 && fail - pass <= SWEEP_TOL, "{pass} {fail}");
        assert_eq!(w.boundary.largest_pass(), Some(pass));
        // ε = 0 is added to the profile when the scan did not reach it; the profile is sorted and complete.
        assert_eq!(w.runs, calls);
        assert_eq!(w.profile.len(), calls);
        assert_eq!(w.profile[0].0, 0.0);
        assert_eq!(w.at_zero(), Some(0.1));
        assert!(w.profile.windows(2).all(|p| p[0].0 <= p[1].0));
        assert!(w.profile.iter().all(|(e, j)| (*e <= 0.2137) == (*j <= DEGRADED_SPEC)));
        assert!(!w.flat());
        // A 20 % LOE is scanned only to its clamp 0.25 (every ε beyond is the same run).
        let w = sweep_with(PlantModel::Linear, LOE20, 0.2, SchemeKind::MpcCentralized, 0.4, step_at(0.3));
        assert_eq!(w.boundary, Boundary::HoldsAtTop { hi: 0.25 });
        assert!(describe(&w).starts_with("≥ 25.0 %"), "{}", describe(&w));
    }

    #[test]
    fn sweep_handles_non_monotone_diverged_and_flat_profiles() {
        // Worst at ε = 0, passes on [0.04, 0.11], fails above: the upper end is found, and the report says
        // that accurate FDI fails too.
        let w = sweep_with(PlantModel::Linear, LOE40, 0.4, SchemeKind::GameSemi, 0.07, |e| {
            if (0.04..=0.11).contains(&e) { 0.15 } else { 0.25 }
        });
        let Boundary::Between { pass, fail } = w.boundary else { panic!("{:?}", w.boundary) };
        assert!(pass <= 0.11 && fail > 0.11 && fail - pass <= SWEEP_TOL, "{pass} {fail}");
        assert_eq!(w.at_zero(), Some(0.25));
        assert!(describe(&w).contains("fails at ε = 0 too"), "{}", describe(&w));
        // Diverged runs (∞) and NaN fail the spec: passes only below 0.1, diverges above 0.3.
        let w = sweep_with(PlantModel::Linear, LOE40, 0.4, SchemeKind::GameCentralized, 0.13, |e| {
            if e < 0.1 {
                0.1
            } else if e > 0.3 {
                f64::INFINITY
            } else {
                f64::NAN
            }
        });
        let Boundary::Between { pass, fail } = w.boundary else { panic!("{:?}", w.boundary) };
        assert!(pass < 0.1 && fail >= 0.1 - 1e-12 && fail - pass <= SWEEP_TOL, "{pass} {fail}");
        // Never within spec, and a scheme that ignores the FDI report (flat profile).
        let w = sweep_with(PlantModel::Linear, LOE40, 0.4, SchemeKind::MpcSemi, 0.07, |_| f64::INFINITY);
        assert_eq!(w.boundary.largest_pass(), None);
        let w = sweep_with(PlantModel::Linear, LOE40, 0.4, SchemeKind::MpcSemi, 0.07, |_| 0.5);
        assert!(matches!(w.boundary, Boundary::NeverPasses { .. }) && w.flat(), "{w:?}");
        assert!(describe(&w).contains("does not act on the FDI report"), "{}", describe(&w));
    }

    // ---- evaluate_claims on synthetic rows with known verdicts ----

    const PLANT: PlantModel = PlantModel::Linear;

    /// J_x, J_x̃, J_x^s, J_u, J_total of a synthetic completed run.
    #[derive(Debug, Clone, Copy)]
    struct M(f64, f64, f64, f64, f64);

    /// A synthetic completed run (t_solve median 1 ms unless set).
    fn row(config: &str, scheme: &str, m: M) -> RunSummary {
        RunSummary {
            config: config.to_string(),
            scheme: scheme.to_string(),
            plant: PLANT,
            fdi_error: None,
            status: RunStatus::Completed,
            metrics: Some(Metrics {
                window: [0.0, 40.0],
                j_x: m.0,
                j_xt: m.1,
                j_x_s: m.2,
                j_xt_s: m.2,
                j_u: m.3,
                j_total: m.4,
                t_s: Some(10.0),
                t_s_formation: Some(10.0),
            }),
            stats: Some(RunStats { steps: 200, t_solve_mean: 1e-3, t_solve_median: 1e-3, ..RunStats::default() }),
            control_error: None,
            predicted_cost: None,
        }
    }

    struct Fixture {
        runs: BTreeMap<String, RunSummary>,
        sweeps: Vec<Sweep>,
        alpha: AlphaOutcome,
        quick: bool,
    }

    fn id(config: &str, scheme: &str) -> String {
        format!("{config}|{scheme}|{}", plant_name(PLANT))
    }

    impl Fixture {
        /// Rows on which every claim C1–C15 holds.
        fn holding() -> Self {
            let mut f = Fixture {
                runs: BTreeMap::new(),
                sweeps: Vec::new(),
                alpha: AlphaOutcome::Computed(vec![]),
                quick: false,
            };
            // Chapter 3 (C1–C7).
            f.put(NOMINAL, "mpc-centralized", M(2.0, 20.0, 0.08, 1.6e4, 100.0));
            f.put(NOMINAL, "mpc-semi", M(2.05, 21.0, 0.09, 1.5e4, 100.0));
            f.put(NOMINAL, "mpc-decentralized", M(2.8, 26.0, 0.2, 1.4e4, 100.0));
            f.put(NOMINAL, "game-centralized", M(1.5, 15.0, 0.05, 3e4, 100.0));
            f.put(NOMINAL, "game-semi", M(1.7, 17.0, 0.06, 2e4, 100.0));
            f.put(NOMINAL, "game-decentralized", M(1.9, 19.0, 0.07, 1e4, 100.0));
            f.put(NOMINAL, "game-cooperative", M(1.6, 14.0, 0.05, 2.5e4, 90.0));
            f.median(NOMINAL, "mpc-semi", 1e-4);
            // Chapter 4: centralized and semi within J_x^s ≤ 0.2, decentralized MPC outside (C8–C10, C13).
            for cfg in [LOE5, LOE20, LOE40, LOE40_TD2, LOE40_TD6, MULTI_24, MULTI_245] {
                for (s, jxs) in [
                    ("mpc-centralized", 0.15),
                    ("mpc-semi", 0.18),
                    ("mpc-decentralized", 0.5),
                    ("game-centralized", 0.12),
                    ("game-semi", 0.15),
                    ("game-decentralized", 0.13),
                    ("game-cooperative", 0.14),
                ] {
                    f.put(cfg, s, M(0.3, 3.0, jxs, 1e4, 11.0));
                }
            }
            // C11: J_total grows with t_d = 2/4/6 s, J_x^s about the same; C15: the index grows with it.
            for s in ["mpc-semi", "game-semi"] {
                for (cfg, jt, jxs) in [(LOE40_TD2, 10.0, 0.15), (LOE40, 11.0, 0.15), (LOE40_TD6, 12.0, 0.155)] {
                    f.m(cfg, s).j_total = jt;
                    f.m(cfg, s).j_x_s = jxs;
                }
            }
            for (cfg, p) in [(LOE40_TD2, 5.0), (LOE40, 6.0), (LOE40_TD6, 7.0)] {
                f.runs.get_mut(&id(cfg, "game-semi")).unwrap().predicted_cost = Some(p);
            }
            // C14: the thesis's α, from the run and replayed.
            f.set_run_alpha(Some(thesis::ALPHA_4_13.to_vec()));
            f.alpha = AlphaOutcome::Computed(thesis::ALPHA_4_13.to_vec());
            // C12: semi tolerates less FDI error than centralized (thresholds of Table 4.x's sweep).
            for (cfg, loe, cen, semi) in [(LOE20, 0.2, 0.4, 0.2), (LOE40, 0.4, 0.13, 0.07)] {
                f.sweep(cfg, loe, SchemeKind::MpcCentralized, step_at(cen));
                f.sweep(cfg, loe, SchemeKind::MpcSemi, step_at(semi));
                f.sweep(cfg, loe, SchemeKind::GameCentralized, step_at(cen));
                f.sweep(cfg, loe, SchemeKind::GameSemi, step_at(semi));
            }
            f
        }

        fn put(&mut self, config: &str, scheme: &str, m: M) {
            self.runs.insert(id(config, scheme), row(config, scheme, m));
        }

        fn m(&mut self, config: &str, scheme: &str) -> &mut Metrics {
            self.runs.get_mut(&id(config, scheme)).and_then(|r| r.metrics.as_mut()).expect("a completed row")
        }

        fn median(&mut self, config: &str, scheme: &str, t: f64) {
            self.runs.get_mut(&id(config, scheme)).and_then(|r| r.stats.as_mut()).unwrap().t_solve_median = t;
        }

        fn set_run_alpha(&mut self, a: Option<Vec<f64>>) {
            self.runs.get_mut(&id(MULTI_245, "game-cooperative")).and_then(|r| r.stats.as_mut()).unwrap().alpha = a;
        }

        /// The run diverged: no metrics, as `run_key` records it (stats and predicted cost kept).
        fn diverge(&mut self, config: &str, scheme: &str) {
            let r = self.runs.get_mut(&id(config, scheme)).unwrap();
            r.status = RunStatus::Diverged("synthetic divergence".into());
            r.metrics = None;
        }

        fn remove(&mut self, config: &str, scheme: &str) {
            self.runs.remove(&id(config, scheme));
        }

        fn sweep(&mut self, config: &str, loe: f64, scheme: SchemeKind, j: impl FnMut(f64) -> f64) {
            self.sweeps.retain(|w| !(w.config == config && w.scheme == scheme.name()));
            self.sweeps.push(sweep_with(PLANT, config, loe, scheme, 0.0, j));
        }

        fn claims(&self) -> Vec<ClaimResult> {
            let runs = Runs(self.runs.clone());
            evaluate_claims(&runs, PLANT, &self.sweeps, self.quick, &self.alpha)
        }

        fn claim(&self, id: &str) -> ClaimResult {
            self.claims().into_iter().find(|c| c.id == id).unwrap_or_else(|| panic!("{id} missing"))
        }
    }

    /// Starts from [`Fixture::holding`], applies `edit` and checks claim `id`'s verdict.
    #[track_caller]
    fn expect(id: &str, verdict: Verdict, why: &str, edit: impl FnOnce(&mut Fixture)) {
        let mut f = Fixture::holding();
        edit(&mut f);
        let c = f.claim(id);
        assert_eq!(c.verdict, verdict, "{id} ({why}): {}", c.detail);
    }

    use Verdict::{DoesNotHold as No, Holds as Yes, NotEvaluated as Unknown};

    #[test]
    fn every_claim_holds_on_the_holding_rows() {
        let claims = Fixture::holding().claims();
        let ids: Vec<&str> = claims.iter().map(|c| c.id).collect();
        assert_eq!(ids, (1..=15).map(|i| format!("C{i}")).collect::<Vec<_>>());
        for c in &claims {
            assert_eq!(c.verdict, Verdict::Holds, "{}: {}", c.id, c.detail);
            assert_eq!(c.plant, PLANT);
        }
        // --quick skips the sweep: C12 is not evaluated, nothing else changes.
        let mut f = Fixture::holding();
        f.quick = true;
        let quick = f.claims();
        assert_eq!(quick[11].verdict, Unknown);
        assert!(quick.iter().filter(|c| c.id != "C12").all(|c| c.verdict == Yes));
    }

    #[test]
    fn c1_c4_orderings() {
        for (id, family) in [("C1", MPC), ("C4", GAME)] {
            let [cen, semi, dec] = family;
            expect(id, No, "semi J_x below centralized", |f| f.m(NOMINAL, semi).j_x = 1.9);
            expect(id, No, "decentralized J_x̃ below semi", |f| {
                let below = f.m(NOMINAL, semi).j_xt - 0.1;
                f.m(NOMINAL, dec).j_xt = below;
            });
            expect(id, No, "a tie is not an ordering", |f| {
                let tie = f.m(NOMINAL, cen).j_x;
                f.m(NOMINAL, semi).j_x = tie;
            });
            expect(id, No, "centralized diverged (∞, not the best)", |f| f.diverge(NOMINAL, cen));
            expect(id, No, "semi diverged", |f| f.diverge(NOMINAL, semi));
            expect(id, No, "semi missing", |f| f.remove(NOMINAL, semi));
            expect(id, No, "semi J_x NaN", |f| f.m(NOMINAL, semi).j_x = f64::NAN);
            // The documented convention: a diverged run is the worst in every ordering.
            expect(id, Yes, "decentralized diverged is the worst", |f| f.diverge(NOMINAL, dec));
        }
        let mut f = Fixture::holding();
        f.diverge(NOMINAL, "mpc-semi");
        let c = f.claim("C1");
        assert_eq!(c.numbers.get("mpc-semi J_x (ch3-nominal)"), Some(&None), "{:?}", c.numbers);
        assert!(c.detail.contains("counted as ∞: mpc-semi"), "{}", c.detail);
    }

    #[test]
    fn c2_semi_within_five_percent_with_lower_control() {
        expect("C2", Yes, "semi J_x +4.5 %", |f| f.m(NOMINAL, "mpc-semi").j_x = 2.09);
        expect("C2", No, "semi J_x +5.5 %", |f| f.m(NOMINAL, "mpc-semi").j_x = 2.11);
        expect("C2", No, "semi J_u above centralized", |f| f.m(NOMINAL, "mpc-semi").j_u = 1.7e4);
        expect("C2", No, "semi diverged", |f| f.diverge(NOMINAL, "mpc-semi"));
        expect("C2", No, "centralized diverged: no finite reference", |f| f.diverge(NOMINAL, "mpc-centralized"));
        expect("C2", No, "centralized missing", |f| f.remove(NOMINAL, "mpc-centralized"));
        expect("C2", No, "centralized J_x NaN", |f| f.m(NOMINAL, "mpc-centralized").j_x = f64::NAN);
    }

    #[test]
    fn c3_semi_steady_state_and_decentralized_worst() {
        expect("C3", Yes, "semi J_x^s at the spec", |f| f.m(NOMINAL, "mpc-semi").j_x_s = NOMINAL_SPEC);
        expect("C3", No, "semi J_x^s above 0.1", |f| f.m(NOMINAL, "mpc-semi").j_x_s = 0.11);
        expect("C3", No, "centralized worse than decentralized", |f| f.m(NOMINAL, "mpc-centralized").j_x_s = 0.21);
        expect("C3", No, "semi diverged", |f| f.diverge(NOMINAL, "mpc-semi"));
        expect("C3", No, "centralized diverged", |f| f.diverge(NOMINAL, "mpc-centralized"));
        expect("C3", No, "semi J_x^s NaN", |f| f.m(NOMINAL, "mpc-semi").j_x_s = f64::NAN);
        expect("C3", Yes, "decentralized diverged is the worst", |f| f.diverge(NOMINAL, "mpc-decentralized"));
    }

    #[test]
    fn c5_game_control_cost_ordering() {
        expect("C5", No, "semi J_u above centralized", |f| f.m(NOMINAL, "game-semi").j_u = 3.1e4);
        expect("C5", No, "decentralized J_u above semi", |f| f.m(NOMINAL, "game-decentralized").j_u = 2.1e4);
        expect("C5", No, "decentralized diverged", |f| f.diverge(NOMINAL, "game-decentralized"));
        expect("C5", No, "semi diverged", |f| f.diverge(NOMINAL, "game-semi"));
        expect("C5", No, "semi J_u NaN", |f| f.m(NOMINAL, "game-semi").j_u = f64::NAN);
    }

    #[test]
    fn c6_cooperative_against_non_cooperative() {
        let co = "game-cooperative";
        expect("C6", No, "cooperative J_x̃ not lower", |f| f.m(NOMINAL, co).j_xt = 15.0);
        expect("C6", No, "cooperative J_total not lower", |f| f.m(NOMINAL, co).j_total = 101.0);
        expect("C6", No, "cooperative J_x not higher", |f| f.m(NOMINAL, co).j_x = 1.4);
        expect("C6", No, "cooperative diverged", |f| f.diverge(NOMINAL, co));
        expect("C6", No, "non-cooperative diverged", |f| f.diverge(NOMINAL, "game-centralized"));
        expect("C6", No, "cooperative missing", |f| f.remove(NOMINAL, co));
    }

    #[test]
    fn c7_solve_time_ratio() {
        expect("C7", Yes, "just over 2×", |f| f.median(NOMINAL, "mpc-semi", 4.9e-4));
        expect("C7", No, "1.7×", |f| f.median(NOMINAL, "mpc-semi", 6e-4));
        expect("C7", No, "semi slower", |f| f.median(NOMINAL, "mpc-semi", 2e-3));
        expect("C7", Unknown, "no solve times", |f| f.runs.get_mut(&id(NOMINAL, "mpc-semi")).unwrap().stats = None);
        expect("C7", Unknown, "semi not run", |f| f.remove(NOMINAL, "mpc-semi"));
        expect("C7", Unknown, "zero semi time", |f| f.median(NOMINAL, "mpc-semi", 0.0));
    }

    #[test]
    fn c8_c10_degraded_specification() {
        for (id, cfg, with_game) in [("C8", LOE5, false), ("C9", LOE20, false), ("C10", LOE40, true)] {
            expect(id, Yes, "centralized at the spec", |f| f.m(cfg, "mpc-centralized").j_x_s = DEGRADED_SPEC);
            expect(id, No, "semi MPC above the spec", |f| f.m(cfg, "mpc-semi").j_x_s = 0.21);
            expect(id, No, "centralized MPC above the spec", |f| f.m(cfg, "mpc-centralized").j_x_s = 0.3);
            expect(id, No, "decentralized MPC within the spec", |f| f.m(cfg, "mpc-decentralized").j_x_s = 0.19);
            expect(id, No, "semi MPC diverged", |f| f.diverge(cfg, "mpc-semi"));
            expect(id, No, "centralized MPC missing", |f| f.remove(cfg, "mpc-centralized"));
            expect(id, No, "semi MPC NaN", |f| f.m(cfg, "mpc-semi").j_x_s = f64::NAN);
            expect(id, Yes, "decentralized MPC diverged violates the spec", |f| f.diverge(cfg, "mpc-decentralized"));
            let game = if with_game { No } else { Yes };
            expect(id, game, "game semi above the spec", |f| f.m(cfg, "game-semi").j_x_s = 0.25);
            expect(id, game, "game centralized diverged", |f| f.diverge(cfg, "game-centralized"));
        }
    }

    #[test]
    fn c11_delay_grows_the_total_cost_not_the_steady_state() {
        for s in ["mpc-semi", "game-semi"] {
            expect("C11", No, "J_total not growing", |f| f.m(LOE40_TD6, s).j_total = 10.5);
            expect("C11", No, "J_total equal", |f| f.m(LOE40, s).j_total = 10.0);
            expect("C11", No, "J_x^s spread > 10 %", |f| f.m(LOE40_TD6, s).j_x_s = 0.2);
            expect("C11", Yes, "J_x^s spread just under 10 %", |f| f.m(LOE40_TD6, s).j_x_s = 0.166);
            expect("C11", No, "t_d = 6 s diverged (J_total ∞ grows, J_x^s not the same)", |f| {
                f.diverge(LOE40_TD6, s)
            });
            expect("C11", No, "t_d = 2 s diverged", |f| f.diverge(LOE40_TD2, s));
            expect("C11", No, "t_d = 4 s missing", |f| f.remove(LOE40, s));
            expect("C11", No, "J_x^s NaN", |f| f.m(LOE40, s).j_x_s = f64::NAN);
        }
    }

    #[test]
    fn c12_semi_tolerates_less_fdi_error() {
        expect("C12", No, "MPC semi tolerates more than centralized", |f| {
            f.sweep(LOE40, 0.4, SchemeKind::MpcSemi, step_at(0.2))
        });
        expect("C12", No, "game semi as tolerant as centralized", |f| {
            f.sweep(LOE20, 0.2, SchemeKind::GameSemi, step_at(0.4))
        });
        expect("C12", Yes, "semi never meets the spec (it tolerates no error at all)", |f| {
            f.sweep(LOE40, 0.4, SchemeKind::GameSemi, |_| f64::INFINITY)
        });
        expect("C12", No, "centralized diverges at every ε", |f| {
            f.sweep(LOE40, 0.4, SchemeKind::MpcCentralized, |_| f64::INFINITY)
        });
        expect("C12", No, "both never meet the spec", |f| {
            f.sweep(LOE40, 0.4, SchemeKind::MpcCentralized, |_| f64::NAN);
            f.sweep(LOE40, 0.4, SchemeKind::MpcSemi, |_| f64::NAN);
        });
        expect("C12", Unknown, "a sweep missing", |f| {
            f.sweeps.retain(|w| !(w.config == LOE20 && w.scheme == "game-semi"))
        });
        expect("C12", Unknown, "no sweeps for this plant", |f| f.sweeps.clear());
    }

    #[test]
    fn c13_multiple_faults() {
        for cfg in [MULTI_24, MULTI_245] {
            for s in ["mpc-centralized", "mpc-semi", "game-centralized", "game-semi"] {
                expect("C13", No, "above the spec", |f| f.m(cfg, s).j_x_s = 0.21);
                expect("C13", No, "diverged", |f| f.diverge(cfg, s));
                expect("C13", No, "NaN", |f| f.m(cfg, s).j_x_s = f64::NAN);
            }
        }
        expect("C13", Yes, "decentralized schemes do not decide", |f| f.m(MULTI_24, "mpc-decentralized").j_x_s = 1.0);
    }

    #[test]
    fn c14_faulty_agents_weigh_less() {
        let a = thesis::ALPHA_4_13;
        expect("C14", No, "a faulty agent outweighs a healthy one", |f| {
            f.set_run_alpha(Some(vec![a[0], 0.23, a[2], a[3], a[4]]))
        });
        expect("C14", No, "equal weights", |f| f.set_run_alpha(Some(vec![0.2; 5])));
        expect("C14", No, "a NaN weight", |f| f.set_run_alpha(Some(vec![a[0], f64::NAN, a[2], a[3], a[4]])));
        expect("C14", No, "four weights", |f| f.set_run_alpha(Some(a[..4].to_vec())));
        // The run's α decides over the replayed one; without it the replayed design is used.
        expect("C14", No, "the run's α decides", |f| {
            f.set_run_alpha(Some(vec![0.2; 5]));
            f.alpha = AlphaOutcome::Computed(a.to_vec());
        });
        expect("C14", Yes, "replayed α when the run has none", |f| f.set_run_alpha(None));
        expect("C14", No, "replayed α wrong", |f| {
            f.set_run_alpha(None);
            f.alpha = AlphaOutcome::Computed(vec![0.1, 0.3, 0.1, 0.2, 0.3]);
        });
        expect("C14", Unknown, "no α at all", |f| {
            f.set_run_alpha(None);
            f.alpha = AlphaOutcome::Unavailable("synthetic".into());
        });
    }

    #[test]
    fn c15_index_predicts_the_growth() {
        let set = |f: &mut Fixture, cfg: &str, p: Option<f64>| {
            f.runs.get_mut(&id(cfg, "game-semi")).unwrap().predicted_cost = p;
        };
        expect("C15", No, "prediction falls while the cost grows", |f| set(f, LOE40_TD6, Some(5.5)));
        expect("C15", No, "prediction grows while the cost falls", |f| f.m(LOE40_TD6, "game-semi").j_total = 10.5);
        expect("C15", No, "t_d = 6 s diverged (∞ is not predicted)", |f| f.diverge(LOE40_TD6, "game-semi"));
        expect("C15", No, "every run diverged", |f| {
            for cfg in [LOE40_TD2, LOE40, LOE40_TD6] {
                f.diverge(cfg, "game-semi");
            }
            for cfg in [LOE40_TD2, LOE40, LOE40_TD6] {
                set(f, cfg, Some(5.0));
            }
        });
        expect("C15", No, "NaN prediction", |f| set(f, LOE40, Some(f64::NAN)));
        expect("C15", No, "J_total NaN", |f| f.m(LOE40, "game-semi").j_total = f64::NAN);
        expect("C15", Unknown, "no prediction", |f| set(f, LOE40_TD2, None));
        expect("C15", Unknown, "run missing", |f| f.remove(LOE40_TD2, "game-semi"));
    }

    #[test]
    fn par_map_keeps_order() {
        let v: Vec<u32> = (0..17).collect();
        assert_eq!(par_map(&v, 3, |x| x * 2), v.iter().map(|x| x * 2).collect::<Vec<_>>());
    }
}
