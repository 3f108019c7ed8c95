//! The claims C1–C15 (docs/thesis-claims.md), judged on the runs, and the cooperative game's bargaining weights.
//!
//! One function per claim: chapter 3's (C1–C7, §3.5, Tables 3.6–3.8) in [`chapter3`], chapter 4's (C8–C15,
//! §4.5, Tables 4.1–4.13, and the index [4.37] of §4.3.2) in [`chapter4`]; this module holds what they share.

use super::*;

mod chapter3;
mod chapter4;

pub(super) struct Claims<'a> {
    runs: &'a Runs,
    plant: PlantModel,
    out: Vec<ClaimResult>,
}

impl Claims<'_> {
    pub(super) fn run(&self, config: &str, scheme: &str) -> Option<&RunSummary> {
        self.runs.get(config, scheme, self.plant)
    }

    /// The run's statistics (solve times, the units' reports), if it ran and recorded them.
    pub(super) fn stats(&self, config: &str, scheme: &str) -> Option<&RunStats> {
        self.run(config, scheme).and_then(|r| r.stats.as_ref())
    }

    /// Our cost (∞ if diverged, missing or NaN) and its name for the numbers map.
    pub(super) fn cost(&self, config: &str, scheme: &str, m: Measure, nums: &mut BTreeMap<String, Option<f64>>) -> f64 {
        let run = self.run(config, scheme);
        let v = run.and_then(|r| r.value(m)).filter(|x| !x.is_nan());
        nums.insert(format!("{scheme} {} ({})", m.label(), short(config)), v);
        v.unwrap_or(f64::INFINITY)
    }

    pub(super) fn push(
        &mut self,
        id: &'static str,
        statement: &'static str,
        verdict: Verdict,
        detail: String,
        numbers: Nums,
    ) {
        self.out.push(ClaimResult {
            id,
            source: ClaimSource::of(id),
            plant: self.plant,
            formulation: Formulation::Thesis,
            statement,
            verdict,
            detail,
            numbers,
        });
    }

    pub(super) fn diverged_note(&self, config: &str, schemes: &[&str]) -> String {
        let d: Vec<&str> =
            schemes.iter().copied().filter(|s| self.run(config, s).is_none_or(|r| !r.completed())).collect();
        if d.is_empty() { String::new() } else { format!(" (diverged, counted as ∞: {})", d.join(", ")) }
    }
}

pub(super) type Nums = BTreeMap<String, Option<f64>>;

pub(super) const MPC: [&str; 3] = ["mpc-centralized", "mpc-semi", "mpc-decentralized"];
pub(super) const GAME: [&str; 3] = ["game-centralized", "game-semi", "game-decentralized"];

/// A config's name without `.toml`, as the numbers map and the details name it.
pub(super) fn short(config: &str) -> &str {
    config.trim_end_matches(".toml")
}

/// The smallest and the largest value (∞ and −∞ for none).
pub(super) fn range(v: &[f64]) -> (f64, f64) {
    v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)))
}

/// Each scheme's J_x^s on `config` (∞ if diverged, missing or NaN), named in `nums`.
pub(super) fn spec_line(c: &Claims<'_>, config: &str, schemes: &[&str], nums: &mut Nums) -> Vec<(String, f64)> {
    schemes.iter().map(|s| (s.to_string(), c.cost(config, s, Measure::JxS, nums))).collect()
}

pub(super) fn fmt_spec(v: &[(String, f64)]) -> String {
    v.iter().map(|(s, x)| format!("{s} {}", fc(*x))).collect::<Vec<_>>().join(", ")
}

pub(super) fn yes(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

/// Every claim C1–C15 on one plant, in order.
pub(super) fn evaluate_claims(
    runs: &Runs,
    plant: PlantModel,
    sweeps: &[Sweep],
    quick: bool,
    alpha: &AlphaOutcome,
) -> Vec<ClaimResult> {
    let mut c = Claims { runs, plant, out: Vec::new() };
    chapter3::c1_mpc_ordering(&mut c);
    chapter3::c2_semi_close_to_centralized(&mut c);
    chapter3::c3_semi_steady_state(&mut c);
    chapter3::c4_game_ordering(&mut c);
    chapter3::c5_game_control_ordering(&mut c);
    chapter3::c6_cooperative_game(&mut c);
    chapter3::c7_solve_time(&mut c);
    chapter4::c8_loe5(&mut c);
    chapter4::c9_loe20(&mut c);
    chapter4::c10_loe40(&mut c);
    chapter4::c11_fdi_delay(&mut c);
    chapter4::c12_fdi_error_tolerance(&mut c, sweeps, quick);
    chapter4::c13_multiple_faults(&mut c);
    chapter4::c14_bargaining_weights(&mut c, alpha);
    chapter4::c15_performance_index(&mut c);
    c.out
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
/// stand-alone cooperative design (C14 prefers the run's own `stats.units.alpha` and cross-checks the two).
pub fn cooperative_alpha() -> AlphaOutcome {
    let key = RunKey {
        config: MULTI_245,
        scheme: SchemeKind::GameCooperative,
        plant: PlantModel::Nonlinear,
        fdi_error: None,
        estimated: false,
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
    let fdi = r.fdi_emulator();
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
