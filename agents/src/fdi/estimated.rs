//! The estimated FDI of one vehicle: the [`LoeEstimator`] fed with the vehicle's measured states and applied
//! commands, and the [`Detector`] on its Γ̂ (issue 32).

use super::{Detector, DetectorConfig, EstimatorConfig, FaultEstimate, LoeEstimator};
use auv_plant::model::State;
use auv_plant::{Input, VehicleId, VehicleParams};
use serde::{Deserialize, Serialize};

/// Where a unit's fault estimates come from (`[fdi] mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FdiMode {
    /// The thesis's oracle: the true Γ at t_f + t_d with the configured error ([`super::FdiEmulator`]).
    #[default]
    Emulated,
    /// Estimated from each vehicle's motion and its commands ([`EstimatedFdi`]); beside the feedback FDI in
    /// hardware-in-the-loop runs.
    Estimated,
    /// Only from actuator feedback ([`super::FeedbackFdi`], hardware-in-the-loop): a simulated run without
    /// thrust telemetry receives no estimate.
    Feedback,
}

impl FdiMode {
    /// The mode's config name.
    pub fn name(self) -> &'static str {
        match self {
            FdiMode::Emulated => "emulated",
            FdiMode::Estimated => "estimated",
            FdiMode::Feedback => "feedback",
        }
    }
}

/// Estimator and detector of one vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatedFdi {
    estimator: LoeEstimator,
    detector: Detector,
    ts: f64,
}

impl EstimatedFdi {
    /// The FDI of `vehicle` (parameters `params`, sampling time `ts`).
    pub fn new(vehicle: VehicleId, params: VehicleParams, ts: f64, est: EstimatorConfig, det: DetectorConfig) -> Self {
        Self { estimator: LoeEstimator::new(est, params, ts), detector: Detector::new(vehicle, det), ts }
    }

    /// The estimator (Γ̂, d̂, P).
    pub fn estimator(&self) -> &LoeEstimator {
        &self.estimator
    }

    /// The detector (what is declared).
    pub fn detector(&self) -> &Detector {
        &self.detector
    }

    /// The state measured at step `k`: updates the estimate (with step k−1's state and command) and returns
    /// a decision, if one is due.
    pub fn measured(&mut self, k: u64, x: &State) -> Option<FaultEstimate> {
        let before = self.estimator.updates();
        self.estimator.measured(k, x);
        if self.estimator.updates() == before {
            return None;
        }
        let lag = self.estimator.config().time_constant(self.ts);
        self.detector.observe(k as f64 * self.ts, self.estimator.gamma(), if lag.is_finite() { lag } else { 0.0 })
    }

    /// The command applied at step `k`.
    pub fn commanded(&mut self, k: u64, tau: &Input) {
        self.estimator.commanded(k, tau);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use auv_plant::{ActuatorFault, Axis, FaultKind, PlantConfig, TeamSim};

    /// One vehicle of the thesis's plant (current, noise) under a speed-and-heading law with a slow heading
    /// manoeuvre, optionally with `fault`; the FDI's decisions (time, estimate) and its Γ̂ at `t_probe`.
    fn cruise(fault: Option<ActuatorFault>, seed: u64, t_probe: f64) -> (Vec<(f64, FaultEstimate)>, [f64; 3]) {
        let mut cfg = PlantConfig::thesis(seed);
        cfg.faults.extend(fault);
        let mut sim = TeamSim::new(cfg, vec![State::new(0.0, 0.0, 0.2, 0.0, 0.0, 0.0)]).unwrap();
        let id = VehicleId::new(1).unwrap();
        let mut fdi =
            EstimatedFdi::new(id, VehicleParams::default(), 0.2, EstimatorConfig::default(), DetectorConfig::default());
        let mut out = Vec::new();
        let mut probe = [1.0; 3];
        for k in 0..600u64 {
            let t = k as f64 * 0.2;
            let x = sim.measurements()[0].state;
            if let Some(e) = fdi.measured(k, &x) {
                out.push((t, e));
            }
            if (t - t_probe).abs() < 1e-9 {
                probe = fdi.estimator().gamma();
            }
            let psi_ref = 0.3 * (t / 20.0).sin();
            let tau = Input::new(170.0 + 300.0 * (1.0 - x[3]), -100.0 * x[4], 80.0 * (psi_ref - x[2]) - 60.0 * x[5]);
            fdi.commanded(k, &tau);
            sim.step(&[tau]).unwrap();
        }
        (out, probe)
    }

    /// 20 % and 40 % LOE on surge at t_f = 40 s: declared within 4 s on surge only, |Γ̂ − Γ| ≤ 0.05 ten seconds
    /// after the declaration; a healthy vehicle (three seeds) is never declared.
    #[test]
    fn detects_loe_within_the_thesis_delay() {
        for loss in [0.2, 0.4] {
            let f = ActuatorFault { vehicle: 0, axis: Axis::X, t_f: 40.0, kind: FaultKind::Loe { loss } };
            let (first, _) = cruise(Some(f), 1, -1.0);
            let (t, e) = first.first().copied().expect("declared");
            assert!(t > 40.0 && t - 40.0 <= 4.0, "{loss}: declared at {t}");
            assert!(e.gamma_hat[0] < 0.9 && e.gamma_hat[1..] == [1.0, 1.0], "{loss}: {e:?}");
            let (_, probe) = cruise(Some(f), 1, t + 10.0);
            assert!((probe[0] - (1.0 - loss)).abs() <= 0.05, "{loss}: Γ̂ {probe:?} ten seconds after");
        }
        for seed in 1..=3 {
            let (d, _) = cruise(None, seed, -1.0);
            assert!(d.is_empty(), "seed {seed}: false alarm {d:?}");
        }
    }
}
