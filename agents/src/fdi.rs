//! Emulated fault detection and isolation (chapter 4).
//!
//! The FDI module of each vehicle reports its estimated actuator effectiveness Γ̂_i at t_f + t_d, with a
//! configured relative estimation error ε: Γ̂ = clamp(Γ · (1 + ε), Γ_min, 1), so ε = 0.2 on a 20 % LOE
//! (Γ = 0.8) reports 0.96. The estimation error of the thesis's performance index is ε_i = Γ_i − Γ̂_i [4.13].

use auv_plant::{ActuatorFault, VehicleId};
use serde::Serialize;

/// Smallest effectiveness an estimate reports (a zero would make the redesign singular).
pub const GAMMA_MIN: f64 = 0.05;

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
    /// Reports for `faults` with detection delay `delay` and relative estimation error `error`.
    pub fn new(faults: &[ActuatorFault], delay: f64, error: f64) -> Self {
        let mut reports: Vec<FdiReport> = Vec::new();
        for f in faults {
            let t = f.t_f + delay;
            let est = (f.effectiveness() * (1.0 + error)).clamp(GAMMA_MIN, 1.0);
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
    use auv_plant::{Axis, FaultKind};

    #[test]
    fn reports_arrive_after_the_delay_with_the_error() {
        let f = [
            ActuatorFault { vehicle: 1, axis: Axis::X, t_f: 40.0, kind: FaultKind::Loe { loss: 0.2 } },
            ActuatorFault { vehicle: 3, axis: Axis::X, t_f: 40.0, kind: FaultKind::Loe { loss: 0.4 } },
        ];
        let fdi = FdiEmulator::new(&f, 4.0, 0.2);
        assert_eq!(fdi.due(Some(43.8), 43.99).count(), 0);
        let due: Vec<_> = fdi.due(Some(43.8), 44.0).collect();
        assert_eq!(due.len(), 2);
        assert!((due[0].gamma_hat[0] - 0.96).abs() < 1e-12);
        assert!((due[1].gamma_hat[0] - 0.72).abs() < 1e-12);
        assert_eq!(due[0].gamma_hat[1], 1.0);
        assert_eq!(fdi.due(Some(44.0), 44.2).count(), 0, "delivered once");
    }
}
