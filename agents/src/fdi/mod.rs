//! Fault detection and isolation (chapter 4): emulated, from actuator feedback, and estimated from the
//! vehicle's motion.
//!
//! | module | what |
//! |---|---|
//! | `emulated` | [`FdiEmulator`]: the thesis's oracle, the true Γ at t_f + t_d with a configured error |
//! | `feedback` | [`FeedbackFdi`]: achieved against commanded τ from thruster telemetry (HIL) |
//! | `estimator` | [`LoeEstimator`]: RLS on the nonlinear model's one-step regression (docs/fdi-estimator.md) |
//! | `detector` | [`Detector`]: declaration after a hold, clearing with hysteresis |
//! | `estimated` | [`EstimatedFdi`]: estimator and detector of one vehicle; [`FdiMode`] |
//!
//! [`FdiEmulator`] is the thesis's FDI: the FDI module of each vehicle reports its estimated actuator
//! effectiveness Γ̂_i at t_f + t_d, with a configured estimation error per fault, read by an
//! [`ErrorModel`]. The default reading, [`ErrorModel::LossRelative`], takes "an x % FDI error" to mean that
//! the FDI misjudges the *lost fraction* by x % of itself: Γ̂ = 1 − (1 − Γ)(1 − x), so a 20 % error on a
//! 20 % LOE (Γ = 0.8) reports 0.84 and a 40 % error 0.88. The thesis's estimation error of the performance
//! indices is ε_i = Γ_i − Γ̂_i [4.13], [4.23], [4.36], [4.48]; it is never parameterised in the thesis, and
//! only this reading lets every error the thesis reports (up to 40 % at 20 % LOE, text before Tables
//! 4.2 and 4.8) keep some accommodation (docs/architecture.md, "FDI error").

use auv_plant::VehicleId;
use serde::Serialize;

mod detector;
mod emulated;
mod estimated;
mod estimator;
mod feedback;

pub use detector::{Detector, DetectorConfig};
pub use emulated::{FdiEmulator, FdiReport};
pub use estimated::{EstimatedFdi, FdiMode};
pub use estimator::{EstimatorConfig, LoeEstimator};
pub use feedback::{FeedbackFdi, FeedbackFdiConfig};

/// Smallest effectiveness an estimate reports (a zero would make the redesign singular).
pub const GAMMA_MIN: f64 = 0.05;

/// How an FDI estimation error e is read (`[fdi] error_model`). In every reading e > 0 means the FDI
/// under-estimates the fault (Γ̂ > Γ: too little accommodation) and e < 0 that it over-estimates it (Γ̂ < Γ:
/// too much); e = 0 is a perfect estimate. Γ̂ is clamped to [`GAMMA_MIN`], 1. The thesis's ε_i = Γ_i − Γ̂_i
/// [4.13] is therefore −(Γ̂ − Γ), whatever the reading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ErrorModel {
    /// Γ̂ = 1 − (1 − Γ)(1 − e): the lost fraction is misjudged by e of itself (the default). Reaches no
    /// accommodation at all only at e = 1, whatever the fault's severity.
    #[default]
    LossRelative,
    /// Γ̂ = Γ (1 + e): the effectiveness is misjudged by e of itself. At 20 % LOE e = 0.25 already reports
    /// Γ̂ = 1, no fault.
    GammaRelative,
    /// Γ̂ = Γ + e: the effectiveness is off by e.
    Absolute,
}

impl ErrorModel {
    /// Every reading, with its config name.
    pub const ALL: [(ErrorModel, &'static str); 3] = [
        (ErrorModel::LossRelative, "loss-relative"),
        (ErrorModel::GammaRelative, "gamma-relative"),
        (ErrorModel::Absolute, "absolute"),
    ];

    /// The estimate Γ̂ an FDI with error `error` reports for the true effectiveness `gamma`.
    pub fn estimate(self, gamma: f64, error: f64) -> f64 {
        let raw = match self {
            ErrorModel::LossRelative => 1.0 - (1.0 - gamma) * (1.0 - error),
            ErrorModel::GammaRelative => gamma * (1.0 + error),
            ErrorModel::Absolute => gamma + error,
        };
        raw.clamp(GAMMA_MIN, 1.0)
    }

    /// The smallest error e ≥ 0 from which the estimate of `gamma` is clamped at Γ̂ = 1 (the FDI reports no
    /// fault): every larger error is the same run.
    pub fn no_fault_error(self, gamma: f64) -> f64 {
        match self {
            ErrorModel::LossRelative => 1.0,
            ErrorModel::GammaRelative => 1.0 / gamma.max(GAMMA_MIN) - 1.0,
            ErrorModel::Absolute => 1.0 - gamma,
        }
    }

    /// The reading's config name.
    pub fn name(self) -> &'static str {
        Self::ALL.iter().find(|(m, _)| *m == self).map_or("loss-relative", |(_, n)| n)
    }
}

/// A vehicle's report as it reaches a controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FaultEstimate {
    /// Vehicle the estimate is of.
    pub vehicle: VehicleId,
    /// Γ̂ of its three axes.
    pub gamma_hat: [f64; 3],
    /// The detection delay t_d behind this estimate (seconds from the fault), when the FDI knows it; the
    /// game schemes use it for the predicted cost [4.14]/[4.24]/[4.37]/[4.49].
    pub delay: Option<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each reading against its formula, written out by hand, with the clamps and the sign convention.
    #[test]
    fn error_models_read_the_error_as_documented() {
        let cases = [
            // (model, Γ, e, Γ̂)
            (ErrorModel::LossRelative, 0.8, 0.2, 0.84),
            (ErrorModel::LossRelative, 0.8, 0.4, 0.88),
            (ErrorModel::LossRelative, 0.8, -0.4, 0.72),
            (ErrorModel::LossRelative, 0.6, 0.07, 0.628),
            (ErrorModel::LossRelative, 0.6, 1.0, 1.0),
            (ErrorModel::GammaRelative, 0.8, 0.2, 0.96),
            (ErrorModel::GammaRelative, 0.8, 0.3, 1.0),
            (ErrorModel::GammaRelative, 0.6, -0.5, 0.3),
            (ErrorModel::Absolute, 0.8, 0.1, 0.9),
            (ErrorModel::Absolute, 0.6, -0.1, 0.5),
            (ErrorModel::Absolute, 0.1, -0.5, GAMMA_MIN),
        ];
        for (m, g, e, want) in cases {
            let got = m.estimate(g, e);
            assert!((got - want).abs() < 1e-12, "{m:?} Γ = {g} e = {e}: {got} ≠ {want}");
            // e > 0 under-estimates the fault, e < 0 over-estimates it.
            if want < 1.0 && want > GAMMA_MIN {
                assert_eq!((got - g).signum(), e.signum(), "{m:?} Γ = {g} e = {e}");
            }
        }
        for (m, name) in ErrorModel::ALL {
            assert_eq!(m.name(), name);
            for g in [0.6, 0.8, 0.95] {
                let e0 = m.no_fault_error(g);
                assert!((m.estimate(g, e0) - 1.0).abs() < 1e-12, "{name} Γ = {g}");
                assert!(m.estimate(g, e0 - 1e-3) < 1.0, "{name} Γ = {g}: the clamp starts at {e0}");
            }
        }
        assert_eq!(ErrorModel::default(), ErrorModel::LossRelative);
    }
}
