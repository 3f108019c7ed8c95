//! Sweeps over an FDI parameter and the bisection that finds where a specification stops holding.

use super::*;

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
/// the top because the property need not be monotone: the steady-state error can be worst at ε = 0 and best
/// at a small positive ε, so an upward scan from 0 would stop at once; and with Γ̂ clamped at 1 every ε
/// beyond the clamp is the same run, so the caller passes the clamp as `hi`.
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
    /// How the FDI error is read (the scenario's `fdi.error_model`).
    pub error_model: ErrorModel,
    /// Upper end actually scanned: 0.95, or less where the reading clamps Γ̂ at 1 before (gamma-relative:
    /// 1/Γ − 1, absolute: 1 − Γ).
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

pub(super) fn describe(w: &Sweep) -> String {
    let mut d = match w.boundary {
        Boundary::NeverPasses { .. } => "no ε in range meets the spec".to_string(),
        Boundary::HoldsAtTop { .. } if w.scanned_to < SWEEP_RANGE[1] => {
            format!("≥ {:.1} % (meets the spec up to the clamp Γ̂ = 1 at ε = {:.3})", w.scanned_to * 100.0, w.scanned_to)
        }
        Boundary::HoldsAtTop { .. } => {
            format!("≥ {:.1} % (meets the spec over the whole range scanned)", w.scanned_to * 100.0)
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

/// The sweeps C12 needs on `plant`: (scenario, LOE, scheme, the thesis's value).
pub(super) type SweepJob = (PlantModel, Formulation, &'static str, f64, SchemeKind, f64);

pub(super) fn sweep_jobs(plant: PlantModel, formulation: Formulation) -> Vec<SweepJob> {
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

pub(super) fn run_sweep(job: &SweepJob) -> Sweep {
    let (plant, formulation, config, loe, scheme, thesis) = *job;
    let key = RunKey { config, scheme, plant, fdi_error: Some(0.0), formulation, estimated: false };
    let model = resolve(&key).map(|r| r.scenario.fdi.error_model).unwrap_or_default();
    let mut sweep = sweep_with(plant, config, loe, model, scheme, thesis, |e| {
        let key = RunKey { config, scheme, plant, fdi_error: Some(e), formulation, estimated: false };
        run_key(&key).map(|r| r.cost(Measure::JxS)).unwrap_or(f64::INFINITY)
    });
    sweep.formulation = formulation;
    sweep
}

/// C12's sweep of one scheme with `j_x_s(ε)` giving J_x^s at FDI error ε (+∞ for a diverged run; NaN counts
/// as failing): the largest ε in [0, 0.95] meeting J_x^s ≤ 0.2, by [`largest_passing`], the range cut where
/// `model` clamps Γ̂ = 1 − `loe` at 1.
#[allow(clippy::too_many_arguments)] // the sweep's identity (plant, config, LOE, reading, scheme, thesis)
pub fn sweep_with(
    plant: PlantModel,
    config: &str,
    loe: f64,
    model: ErrorModel,
    scheme: SchemeKind,
    thesis: f64,
    mut j_x_s: impl FnMut(f64) -> f64,
) -> Sweep {
    // Γ̂ is clamped at 1: every larger ε is the same run (no accommodation of the X axis).
    let clamp = model.no_fault_error(1.0 - loe);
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
        error_model: model,
        scanned_to: hi,
        thesis,
        runs: profile.len(),
        profile,
    }
}
