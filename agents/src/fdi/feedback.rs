//! FDI from actuator feedback (hardware-in-the-loop): achieved against commanded τ.

use super::{FaultEstimate, GAMMA_MIN};
use auv_plant::VehicleId;
use serde::Serialize;

/// Settings of [`FeedbackFdi`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FeedbackFdiConfig {
    /// Length of the least-squares window [s].
    pub window: f64,
    /// A fault is suspected when some axis's Γ̂ falls below 1 − `threshold`.
    pub threshold: f64,
    /// The suspicion must last this long before the fault is declared [s].
    pub persistence: f64,
    /// RMS commanded force/moment an axis needs over the window to be estimated at all [N or N·m];
    /// an unexcited axis keeps Γ̂ = 1.
    pub min_excitation: f64,
    /// After the declaration a new estimate is reported when some axis moved by more than this.
    pub rereport: f64,
    /// Time constant of the actuators' nominal first-order thrust lag [s]: the commanded τ is passed
    /// through it before the comparison, so that a transient is not mistaken for a loss (0: no lag).
    pub lag: f64,
}

impl Default for FeedbackFdiConfig {
    fn default() -> Self {
        Self { window: 2.0, threshold: 0.15, persistence: 1.5, min_excitation: 20.0, rereport: 0.1, lag: 0.1 }
    }
}

impl FeedbackFdiConfig {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), crate::FieldError> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(crate::FieldError::new(format!("fdi.feedback.{name}"), format!("= {v}: must be finite and > 0")))
            }
        };
        pos("window", self.window)?;
        pos("persistence", self.persistence)?;
        pos("min_excitation", self.min_excitation)?;
        pos("rereport", self.rereport)?;
        if !(self.lag.is_finite() && self.lag >= 0.0) {
            return Err(crate::FieldError::new("fdi.feedback.lag", format!("= {}: must be finite and ≥ 0", self.lag)));
        }
        if !(self.threshold.is_finite() && self.threshold > 0.0 && self.threshold < 1.0) {
            return Err(crate::FieldError::new(
                "fdi.feedback.threshold",
                format!("= {}: must lie in (0, 1)", self.threshold),
            ));
        }
        Ok(())
    }
}

/// FDI of one vehicle from its actuators' feedback (hardware-in-the-loop): compares the τ the thrusters
/// were commanded (after allocation and saturation) with the τ their measured thrust achieves, per axis,
/// by least squares over a sliding window, Γ̂_a = Σ τ_a^ach τ̄_a^cmd / Σ (τ̄_a^cmd)², clamped to
/// [[`GAMMA_MIN`], 1]. A fault is declared once some axis has stayed below 1 − threshold for the persistence
/// time; the delay reported is the time since the suspicion began plus half the window (the estimate's lag).
/// τ̄^cmd is the commanded τ passed through the actuators' nominal first-order lag (`lag`), so that the
/// thrust lagging a fast-moving command (the first seconds of a mission) is not taken for a loss.
#[derive(Debug, Clone, PartialEq)]
pub struct FeedbackFdi {
    cfg: FeedbackFdiConfig,
    vehicle: VehicleId,
    samples: std::collections::VecDeque<(f64, [f64; 3], [f64; 3])>,
    lagged: Option<(f64, [f64; 3])>,
    suspect_since: Option<f64>,
    reported: Option<[f64; 3]>,
}

impl FeedbackFdi {
    /// An estimator for `vehicle`.
    pub fn new(vehicle: VehicleId, cfg: FeedbackFdiConfig) -> Self {
        Self {
            cfg,
            vehicle,
            samples: std::collections::VecDeque::new(),
            lagged: None,
            suspect_since: None,
            reported: None,
        }
    }

    /// The window's estimate Γ̂ (1 on unexcited axes, and before the window has filled).
    pub fn estimate(&self) -> [f64; 3] {
        let (Some(first), Some(last)) = (self.samples.front(), self.samples.back()) else { return [1.0; 3] };
        if last.0 - first.0 < 0.5 * self.cfg.window {
            return [1.0; 3];
        }
        let n = self.samples.len() as f64;
        std::array::from_fn(|a| {
            let (cy, cc) =
                self.samples.iter().fold((0.0, 0.0), |(cy, cc), (_, c, y)| (cy + c[a] * y[a], cc + c[a] * c[a]));
            if (cc / n).sqrt() < self.cfg.min_excitation { 1.0 } else { (cy / cc).clamp(GAMMA_MIN, 1.0) }
        })
    }

    /// The estimate last reported, if a fault has been declared.
    pub fn reported(&self) -> Option<[f64; 3]> {
        self.reported
    }

    /// Takes one feedback sample at time `t` [s]: commanded and achieved τ. Returns an estimate to deliver
    /// when a fault is declared, or when a declared estimate has moved by more than `rereport`. Non-finite
    /// samples and samples older than the newest are ignored.
    pub fn observe(&mut self, t: f64, commanded: [f64; 3], achieved: [f64; 3]) -> Option<FaultEstimate> {
        let finite = t.is_finite() && commanded.iter().chain(&achieved).all(|v| v.is_finite());
        if !finite || self.samples.back().is_some_and(|(t0, _, _)| t < *t0) {
            return None;
        }
        let lagged = match self.lagged {
            Some((t0, prev)) if self.cfg.lag > 0.0 => {
                let a = 1.0 - (-(t - t0) / self.cfg.lag).exp();
                std::array::from_fn(|i| prev[i] + (commanded[i] - prev[i]) * a)
            }
            // The actuators start from where they are.
            None if self.cfg.lag > 0.0 => achieved,
            _ => commanded,
        };
        self.lagged = Some((t, lagged));
        self.samples.push_back((t, lagged, achieved));
        while self.samples.front().is_some_and(|(t0, _, _)| t - t0 > self.cfg.window) {
            self.samples.pop_front();
        }
        let g = self.estimate();
        let suspect = g.iter().any(|v| *v < 1.0 - self.cfg.threshold);
        if !suspect {
            self.suspect_since = None;
            return None;
        }
        let since = *self.suspect_since.get_or_insert(t);
        let due = match self.reported {
            None => t - since >= self.cfg.persistence,
            Some(r) => r.iter().zip(&g).any(|(a, b)| (a - b).abs() > self.cfg.rereport),
        };
        if !due {
            return None;
        }
        // Axes that do not look faulty stay at 1 (an unexcited or healthy axis is not accommodated).
        let g = g.map(|v| if v < 1.0 - self.cfg.threshold { v } else { 1.0 });
        self.reported = Some(g);
        Some(FaultEstimate { vehicle: self.vehicle, gamma_hat: g, delay: Some(t - since + 0.5 * self.cfg.window) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A first-order-lag actuator (0.1 s) starting from rest into cruise with a sway/yaw manoeuvre, 40 % LOE
    /// from t = 10 s, sampled
    /// every 20 ms: the fault is declared within persistence + window of the onset with Γ̂_u ≈ 0.6, the
    /// unexcited axes stay at 1, nothing is declared before the fault, and bad samples are ignored.
    #[test]
    fn feedback_fdi_finds_a_loss_of_effectiveness() {
        let id = VehicleId::new(2).unwrap();
        let mut fdi = FeedbackFdi::new(id, FeedbackFdiConfig::default());
        let (dt, lag) = (0.02, 0.1);
        let mut y = [0.0; 3];
        let mut got = None;
        for i in 0..1500 {
            let t = i as f64 * dt;
            // Cruise with a wobble, after a start-up transient: a thrust step from rest and a decaying yaw
            // manoeuvre of ±60 N·m at 0.5 Hz, which the lagging thrust follows late.
            let start = (-t / 2.0).exp();
            let c = [
                170.0 * (1.0 - (-t / 0.3).exp()) + 5.0 * (0.7 * t).sin(),
                2.0 * (1.3 * t).sin() + 80.0 * start * (2.0 * t).sin(),
                1.0 * (0.9 * t).cos() + 60.0 * start * (3.0 * t).sin(),
            ];
            let eff = if t >= 10.0 { 0.6 } else { 1.0 };
            for a in 0..3 {
                y[a] += (eff * c[a] - y[a]) * (1.0 - (-dt / lag).exp());
            }
            assert!(fdi.observe(t, [f64::NAN, 0.0, 0.0], y).is_none());
            if let Some(e) = fdi.observe(t, c, y) {
                assert!(t > 10.0, "false alarm at {t}");
                got.get_or_insert((t, e));
            }
        }
        let (t, e) = got.expect("declared");
        assert_eq!(e.vehicle, id);
        assert!(t - 10.0 <= 1.5 + 2.0 + 0.05, "declared {:.2} s after the onset", t - 10.0);
        assert!((e.gamma_hat[0] - 0.6).abs() < 0.08, "{:?}", e.gamma_hat);
        assert_eq!((e.gamma_hat[1], e.gamma_hat[2]), (1.0, 1.0), "unexcited axes stay nominal");
        let d = e.delay.unwrap();
        assert!(d > 1.5 && d < 4.5, "delay {d}");
        assert!((fdi.estimate()[0] - 0.6).abs() < 0.02, "settled estimate {:?}", fdi.estimate());
        assert!(FeedbackFdiConfig { threshold: 1.5, ..FeedbackFdiConfig::default() }.validate().is_err());
    }

    /// What one run of the manoeuvre above shows an FDI configured with `cfg` when the actuators' true lag is
    /// `true_lag`: the first declaration (time, estimate), the smallest window estimate per axis before the
    /// fault (a value below 1 − threshold is a suspicion), and the estimate at the end.
    fn manoeuvre(cfg: FeedbackFdiConfig, true_lag: f64) -> (Option<(f64, FaultEstimate)>, [f64; 3], [f64; 3]) {
        let mut fdi = FeedbackFdi::new(VehicleId::new(2).unwrap(), cfg);
        let dt = 0.02;
        let mut y = [0.0; 3];
        let mut first = None;
        let mut before = [1.0f64; 3];
        for i in 0..1500 {
            let t = i as f64 * dt;
            let start = (-t / 2.0).exp();
            let c = [
                170.0 * (1.0 - (-t / 0.3).exp()) + 5.0 * (0.7 * t).sin(),
                2.0 * (1.3 * t).sin() + 80.0 * start * (2.0 * t).sin(),
                1.0 * (0.9 * t).cos() + 60.0 * start * (3.0 * t).sin(),
            ];
            let eff = if t >= 10.0 { 0.6 } else { 1.0 };
            for a in 0..3 {
                y[a] += (eff * c[a] - y[a]) * (1.0 - (-dt / true_lag).exp());
            }
            let e = fdi.observe(t, c, y);
            if t < 10.0 {
                let g = fdi.estimate();
                for a in 0..3 {
                    before[a] = before[a].min(g[a]);
                }
            }
            if let Some(e) = e {
                first.get_or_insert((t, e));
            }
        }
        (first, before, fdi.estimate())
    }

    /// The true actuator lag differs from the FDI's nominal one (0.1 s). Within a factor of two (0.05 s,
    /// 0.2 s) the lag compensation still keeps the start-up transient from looking like a loss — the window
    /// estimate never drops to the suspicion threshold before the fault — and the 40 % loss is found as with
    /// the nominal lag: declared within persistence + window, Γ̂_u within 0.02 of 0.6. A five times slower
    /// actuator (0.5 s) is beyond that: its lagging start-up thrust is taken for a loss and declared before
    /// the fault (the limitation that `fdi.feedback.lag` exists for), and configuring the true lag removes it.
    #[test]
    fn feedback_fdi_with_a_mismatched_actuator_lag() {
        let cfg = FeedbackFdiConfig::default();
        let limit = 1.0 - cfg.threshold;
        for true_lag in [0.05, 0.2] {
            let (first, before, end) = manoeuvre(cfg, true_lag);
            assert!(before.iter().all(|g| *g > limit), "true lag {true_lag}: suspected before the fault: {before:?}");
            let (t, e) = first.unwrap_or_else(|| panic!("true lag {true_lag}: never declared"));
            assert!(t > 10.0 && t - 10.0 <= cfg.persistence + cfg.window + 0.05, "true lag {true_lag}: at {t:.2} s");
            assert!((e.gamma_hat[0] - 0.6).abs() < 0.02, "true lag {true_lag}: {:?}", e.gamma_hat);
            assert_eq!((e.gamma_hat[1], e.gamma_hat[2]), (1.0, 1.0));
            assert!((end[0] - 0.6).abs() < 0.01, "true lag {true_lag}: settled {end:?}");
        }
        // Five times slower than nominal: a false alarm in the start-up transient, before t_f = 10 s.
        let (first, before, _) = manoeuvre(cfg, 0.5);
        let (t, e) = first.expect("the mismatch is declared");
        assert!(t < 10.0, "declared at {t:.2} s, {:?}", e.gamma_hat);
        assert!(before.iter().any(|g| *g < limit), "{before:?}");
        // With the true lag configured, the same actuator is judged correctly again.
        let (first, before, end) = manoeuvre(FeedbackFdiConfig { lag: 0.5, ..cfg }, 0.5);
        assert!(before.iter().all(|g| *g > limit), "configured lag 0.5: suspected before the fault: {before:?}");
        let (t, e) = first.expect("declared");
        assert!(t > 10.0 && t - 10.0 <= cfg.persistence + cfg.window + 0.5, "configured lag 0.5: at {t:.2} s");
        assert!((e.gamma_hat[0] - 0.6).abs() < 0.04, "configured lag 0.5: {:?}", e.gamma_hat);
        assert!((end[0] - 0.6).abs() < 0.01, "configured lag 0.5: settled {end:?}");
    }
}
