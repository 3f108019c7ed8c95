//! Detection and isolation on an estimate Γ̂ (issue 32): per axis, a fault is declared when 1 − Γ̂_a has
//! exceeded `threshold` for `hold` seconds, and cleared when it has stayed below `threshold − hysteresis` for
//! `hold` seconds. Each decision is a [`FaultEstimate`] of the same shape the emulator yields: declared
//! axes carry their Γ̂, the others 1.

use super::FaultEstimate;
use auv_plant::VehicleId;
use serde::{Deserialize, Serialize};

/// Settings of [`Detector`] (`[fdi.detector]`).
///
/// ```toml
/// [fdi.detector]
/// threshold = 0.1     # declare when 1 − Γ̂ > 0.1 ...
/// hold = 1.0          # ... for 1 s; clear after 1 s below threshold − hysteresis
/// hysteresis = 0.05
/// rereport = 0.03     # while declared, report again when Γ̂ moved by more than this
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorConfig {
    /// Declaration threshold on the lost fraction 1 − Γ̂, in (0, 1).
    pub threshold: f64,
    /// How long the threshold must be exceeded (and, to clear, undershot) [s], ≥ 0.
    pub hold: f64,
    /// Clearing happens below `threshold − hysteresis`, in [0, threshold).
    pub hysteresis: f64,
    /// A declared axis's estimate is reported again when it moved by more than this (> 0).
    pub rereport: f64,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self { threshold: 0.1, hold: 1.0, hysteresis: 0.05, rereport: 0.03 }
    }
}

impl DetectorConfig {
    /// Checks the ranges; the error names the field (under `fdi.detector`).
    pub fn validate(&self) -> Result<(), crate::FieldError> {
        let f = |name: &str| format!("fdi.detector.{name}");
        if !(self.threshold.is_finite() && self.threshold > 0.0 && self.threshold < 1.0) {
            return Err(crate::FieldError::new(f("threshold"), format!("{}: must lie in (0, 1)", self.threshold)));
        }
        if !(self.hold.is_finite() && self.hold >= 0.0) {
            return Err(crate::FieldError::new(f("hold"), format!("{}: must be finite and ≥ 0 [s]", self.hold)));
        }
        if !(0.0..self.threshold).contains(&self.hysteresis) {
            return Err(crate::FieldError::new(
                f("hysteresis"),
                format!("{}: must lie in [0, threshold)", self.hysteresis),
            ));
        }
        if !(self.rereport.is_finite() && self.rereport > 0.0) {
            return Err(crate::FieldError::new(f("rereport"), format!("{}: must be finite and > 0", self.rereport)));
        }
        Ok(())
    }
}

/// One axis's decision state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct AxisState {
    /// Since when the axis has been beyond the threshold (undeclared) or back under the clearing level
    /// (declared).
    since: Option<f64>,
    declared: bool,
}

/// The detector of one vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct Detector {
    cfg: DetectorConfig,
    vehicle: VehicleId,
    axes: [AxisState; 3],
    reported: Option<[f64; 3]>,
    /// Time the first suspicion of the current declaration began.
    onset: Option<f64>,
}

impl Detector {
    /// A detector for `vehicle`, nothing declared.
    pub fn new(vehicle: VehicleId, cfg: DetectorConfig) -> Self {
        Self { cfg, vehicle, axes: [AxisState::default(); 3], reported: None, onset: None }
    }

    /// Which axes are declared faulty.
    pub fn declared(&self) -> [bool; 3] {
        std::array::from_fn(|a| self.axes[a].declared)
    }

    /// Takes the estimate `gamma` at time `t` [s]. Returns a report when an axis is declared or cleared, or
    /// when a declared axis's Γ̂ moved by more than `rereport` since the last report. `lag` is added to the
    /// report's delay (the estimator's own time constant: the estimate trails the fault by about that much).
    pub fn observe(&mut self, t: f64, gamma: [f64; 3], lag: f64) -> Option<FaultEstimate> {
        if !t.is_finite() || gamma.iter().any(|g| !g.is_finite()) {
            return None;
        }
        let c = self.cfg;
        let mut changed = false;
        for (a, s) in self.axes.iter_mut().enumerate() {
            let loss = 1.0 - gamma[a];
            let beyond = if s.declared { loss < c.threshold - c.hysteresis } else { loss > c.threshold };
            if !beyond {
                s.since = None;
                continue;
            }
            let since = *s.since.get_or_insert(t);
            if !s.declared && self.onset.is_none() {
                self.onset = Some(since);
            }
            if t - since >= c.hold - 1e-9 {
                s.declared = !s.declared;
                s.since = None;
                changed = true;
            }
        }
        if self.axes.iter().all(|s| !s.declared && s.since.is_none()) && !changed {
            self.onset = None;
        }
        let now: [f64; 3] = std::array::from_fn(|a| if self.axes[a].declared { gamma[a] } else { 1.0 });
        // A declared axis on its way to clearing is not re-reported (the clearing will be).
        let moved = self.reported.is_some_and(|r| {
            (0..3).any(|a| self.axes[a].declared && self.axes[a].since.is_none() && (r[a] - now[a]).abs() > c.rereport)
        });
        if !(changed || moved) {
            return None;
        }
        self.reported = Some(now);
        let delay = self.onset.map(|o| t - o + lag);
        if self.axes.iter().all(|s| !s.declared) {
            self.onset = None;
        }
        Some(FaultEstimate { vehicle: self.vehicle, gamma_hat: now, delay })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use auv_plant::disturbance::{GaussianStream, Stream};

    fn det() -> Detector {
        Detector::new(VehicleId::new(3).unwrap(), DetectorConfig::default())
    }

    /// A loss beyond the threshold is declared after `hold` (not before), on its axis only; a later move is
    /// re-reported; the clearing needs `threshold − hysteresis` for `hold`, so a loss between the two levels
    /// keeps the declaration.
    #[test]
    fn declares_after_the_hold_and_clears_with_hysteresis() {
        let mut d = det();
        let ts = 0.2;
        let mut got = Vec::new();
        for k in 0..250 {
            let t = k as f64 * ts;
            let g = match t {
                t if t < 10.0 => 1.0,
                t if t < 20.0 => 0.8,
                t if t < 30.0 => 0.7,
                t if t < 40.0 => 0.93, // between 1 − threshold and 1 − threshold + hysteresis: still declared
                _ => 0.99,
            };
            if let Some(e) = d.observe(t, [g, 1.0, 0.98], 2.0) {
                got.push((t, e));
            }
        }
        assert_eq!(got.len(), 4, "{got:?}");
        let (t, e) = got[0];
        assert!((t - 11.0).abs() < 1e-9, "declared at {t}");
        assert_eq!(e.gamma_hat, [0.8, 1.0, 1.0]);
        assert!((e.delay.unwrap() - 3.0).abs() < 1e-9, "hold + lag: {:?}", e.delay);
        assert!((got[1].0 - 20.0).abs() < 1e-9 && got[1].1.gamma_hat[0] == 0.7, "re-report {got:?}");
        assert!((got[2].0 - 30.0).abs() < 1e-9 && got[2].1.gamma_hat[0] == 0.93, "re-report {got:?}");
        assert!((got[3].0 - 41.0).abs() < 1e-9 && got[3].1.gamma_hat == [1.0; 3], "cleared {got:?}");
        assert_eq!(d.declared(), [false; 3]);
    }

    /// A suspicion shorter than the hold is no declaration.
    #[test]
    fn a_short_excursion_is_not_declared() {
        let mut d = det();
        for k in 0..100 {
            let t = k as f64 * 0.2;
            let g = if (10.0..10.8).contains(&t) { 0.5 } else { 1.0 };
            assert!(d.observe(t, [1.0, g, 1.0], 0.0).is_none(), "at {t}");
        }
    }

    /// Healthy noise: Γ̂ = 1 − |n| with n of the std the estimator gives at the thesis's cruise (E.3) times
    /// ten, 10⁵ steps (about 5.6 hours): never declared.
    #[test]
    fn no_detection_on_healthy_noise() {
        let mut d = det();
        let mut noise = GaussianStream::new(11, 0, Stream::Measurement);
        let std = 0.01;
        let mut smooth = [0.0f64; 3];
        for k in 0..100_000u64 {
            // A low-passed noise, as an RLS estimate is (μ = 0.9), with the stated std.
            let g: [f64; 3] = std::array::from_fn(|a| {
                smooth[a] = 0.9 * smooth[a] + (1.0f64 - 0.81).sqrt() * std * noise.sample();
                (1.0 - smooth[a].abs()).min(1.0)
            });
            assert!(d.observe(k as f64 * 0.2, g, 2.0).is_none(), "false alarm at step {k}: {g:?}");
        }
    }

    #[test]
    fn bad_settings_are_refused_with_the_field() {
        for (cfg, field) in [
            (DetectorConfig { threshold: 0.0, ..Default::default() }, "fdi.detector.threshold"),
            (DetectorConfig { threshold: 1.0, ..Default::default() }, "fdi.detector.threshold"),
            (DetectorConfig { hysteresis: 0.2, ..Default::default() }, "fdi.detector.hysteresis"),
            (DetectorConfig { hold: -1.0, ..Default::default() }, "fdi.detector.hold"),
        ] {
            assert_eq!(cfg.validate().unwrap_err().field, field);
        }
        assert!(DetectorConfig::default().validate().is_ok());
    }
}
