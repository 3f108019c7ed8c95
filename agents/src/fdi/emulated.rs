//! The thesis's FDI, emulated: Γ̂ at t_f + t_d with a configured estimation error.

use super::ErrorModel;
use auv_plant::ActuatorFault;
use serde::Serialize;

/// One FDI report: from time `t` on, vehicle `vehicle` believes its effectiveness is `gamma_hat`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FdiReport {
    /// Team index of the vehicle.
    pub vehicle: usize,
    /// Time the report becomes available: t_f + t_d.
    pub t: f64,
    /// Γ̂ for the three axes.
    pub gamma_hat: [f64; 3],
}

/// The FDI emulator of the whole team (each vehicle's module sees only its own faults).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FdiEmulator {
    reports: Vec<FdiReport>,
}

impl FdiEmulator {
    /// Reports for `faults`, with detection delay `delay`; `errors[i]` is the estimation error of fault `i`
    /// (a missing entry counts as 0, a perfect estimate), read by `model`.
    pub fn new(faults: &[ActuatorFault], delay: f64, errors: &[f64], model: ErrorModel) -> Self {
        let mut reports: Vec<FdiReport> = Vec::new();
        for (i, f) in faults.iter().enumerate() {
            let t = f.t_f + delay;
            let est = model.estimate(f.effectiveness(), errors.get(i).copied().unwrap_or(0.0));
            // Faults of one vehicle detected at the same time share one report.
            match reports.iter_mut().find(|r| r.vehicle == f.vehicle && (r.t - t).abs() < 1e-9) {
                Some(r) => r.gamma_hat[f.axis.index()] = est,
                None => {
                    let mut g = [1.0; 3];
                    g[f.axis.index()] = est;
                    reports.push(FdiReport { vehicle: f.vehicle, t, gamma_hat: g });
                }
            }
        }
        reports.sort_by(|a, b| a.t.total_cmp(&b.t).then(a.vehicle.cmp(&b.vehicle)));
        // A later report of the same vehicle carries the earlier estimates forward.
        for i in 0..reports.len() {
            for j in 0..i {
                if reports[j].vehicle == reports[i].vehicle {
                    for a in 0..3 {
                        if reports[i].gamma_hat[a] == 1.0 {
                            reports[i].gamma_hat[a] = reports[j].gamma_hat[a];
                        }
                    }
                }
            }
        }
        Self { reports }
    }

    /// Reports that become available in (t_prev, t] (each is delivered once in a stepped run).
    pub fn due(&self, t_prev: Option<f64>, t: f64) -> impl Iterator<Item = &FdiReport> {
        self.reports.iter().filter(move |r| r.t <= t + 1e-9 && t_prev.is_none_or(|p| r.t > p + 1e-9))
    }

    /// Every report.
    pub fn reports(&self) -> &[FdiReport] {
        &self.reports
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use auv_plant::{Axis, FaultKind};

    #[test]
    fn reports_arrive_after_the_delay_with_the_error() {
        let f = [
            ActuatorFault { vehicle: 1, axis: Axis::X, t_f: 40.0, kind: FaultKind::Loe { loss: 0.2 } },
            ActuatorFault { vehicle: 3, axis: Axis::X, t_f: 40.0, kind: FaultKind::Loe { loss: 0.4 } },
        ];
        let fdi = FdiEmulator::new(&f, 4.0, &[0.2, 0.2], ErrorModel::GammaRelative);
        assert_eq!(fdi.due(Some(43.8), 43.99).count(), 0);
        let due: Vec<_> = fdi.due(Some(43.8), 44.0).collect();
        assert_eq!(due.len(), 2);
        assert!((due[0].gamma_hat[0] - 0.96).abs() < 1e-12);
        assert!((due[1].gamma_hat[0] - 0.72).abs() < 1e-12);
        // Per-fault errors, read loss-relative: the thesis's Scenario 5 pair (20 % LOE with 20 %, 40 % LOE
        // with 7 %) gives 1 − 0.2·0.8 and 1 − 0.4·0.93.
        let fdi = FdiEmulator::new(&f, 4.0, &[0.2, 0.07], ErrorModel::LossRelative);
        let g: Vec<f64> = fdi.reports().iter().map(|r| r.gamma_hat[0]).collect();
        assert!((g[0] - 0.84).abs() < 1e-12 && (g[1] - 0.628).abs() < 1e-12, "{g:?}");
        // A missing error is a perfect estimate.
        let fdi = FdiEmulator::new(&f, 4.0, &[], ErrorModel::LossRelative);
        assert!((fdi.reports()[1].gamma_hat[0] - 0.6).abs() < 1e-12);
        assert_eq!(due[0].gamma_hat[1], 1.0);
        assert_eq!(fdi.due(Some(44.0), 44.2).count(), 0, "delivered once");
    }
}
