//! The runs behind the tables: one key per run, the run cache, the thread pool that fills it.

use super::*;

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
    /// Whether the FDI was the estimated one (`[fdi] mode = "estimated"`).
    pub estimated: bool,
    /// Each fault with the FDI's measured detection delay and estimate.
    pub faults: Vec<crate::experiments::teams::FaultDetection>,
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
            Measure::TIter => stats.map(|s| s.units.riccati_iterations as f64),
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
    /// The estimated FDI instead of the scenario's emulated one (`[fdi] mode = "estimated"`).
    pub estimated: bool,
}

impl RunKey {
    /// The key within one formulation (the formulation is the [`Runs`] map it goes in).
    pub(super) fn id(&self) -> String {
        let e = self.fdi_error.map(|e| format!("@{e:.6}")).unwrap_or_default();
        let m = if self.estimated { "|estimated" } else { "" };
        format!("{}|{}|{}{e}{m}", self.config, self.scheme.name(), plant_name(self.plant))
    }
}

/// "nonlinear" or "linear".
pub fn plant_name(p: PlantModel) -> &'static str {
    match p {
        PlantModel::Nonlinear => "nonlinear",
        PlantModel::Linear => "linear",
    }
}

pub(super) fn config_text(config: &str) -> Result<&'static str, ReportError> {
    THESIS_CONFIGS.iter().find(|(n, _)| *n == config).map(|(_, t)| *t).ok_or_else(|| ReportError::Scenario {
        config: config.to_string(),
        message: "not an embedded thesis scenario".into(),
    })
}

pub(super) fn scheme_of(name: &str) -> Result<SchemeKind, ReportError> {
    name.parse::<SchemeKind>().map_err(|e| ReportError::Scenario { config: String::new(), message: format!("{e}") })
}

/// The resolved scenario of `key`.
pub fn resolve(key: &RunKey) -> Result<Resolved, ReportError> {
    let scen = |message: String| ReportError::Scenario { config: key.config.to_string(), message };
    let mut sc = Scenario::parse(config_text(key.config)?).map_err(|e| scen(e.to_string()))?;
    sc.plant.model = key.plant;
    if let Some(e) = key.fdi_error {
        // The swept error applies to every fault: per-fault errors would hide it.
        sc.fdi.error = e;
        for f in &mut sc.faults {
            f.fdi_error = None;
        }
    }
    // The leader observer changes nothing on an all-pinned team; on the single-leader one it is half of what
    // keeps the formation.
    sc.control.set_formulation(key.formulation);
    if key.estimated {
        sc.fdi.mode = auv_agents::fdi::FdiMode::Estimated;
    }
    sc.resolve(Some(key.scheme)).map_err(|e| scen(e.to_string()))
}

/// C15: the post-fault cost the scheme's designs predicted at their last redesign, summed over units
/// (performance indices [4.14], [4.24], [4.37], [4.49]; `None` for schemes without an index).
pub fn predicted_post_fault_cost(out: &RunOutput) -> Option<f64> {
    out.stats.units.predicted_cost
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
        estimated: key.estimated,
        faults: Vec::new(),
    };
    match runner::run(&r) {
        Ok(out) => {
            s.faults = crate::experiments::teams::fault_detections(&r, &out);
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

pub(super) struct Runs(pub(super) BTreeMap<String, RunSummary>);

impl Runs {
    pub(super) fn get(&self, config: &str, scheme: &str, plant: PlantModel) -> Option<&RunSummary> {
        self.0.get(&format!("{config}|{scheme}|{}", plant_name(plant)))
    }

    pub(super) fn get_estimated(&self, config: &str, scheme: &str, plant: PlantModel) -> Option<&RunSummary> {
        self.0.get(&format!("{config}|{scheme}|{}|estimated", plant_name(plant)))
    }
}
