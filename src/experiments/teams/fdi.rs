//! A run's FDI judged against the faults it had (which the FDI itself never knew): each decision a hit on
//! a faulty axis after its onset, or a false alarm; the detection delay t_d and the estimation error e of
//! the first fault found.

use crate::runner::RunOutput;

/// A run's FDI decisions judged against its faults (which the run's FDI did not know).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FdiOutcome {
    /// Decisions the controllers took.
    pub decisions: usize,
    /// Decisions that match no fault: an axis declared on a vehicle without an active fault, on another axis
    /// than its fault's, or before t_f.
    pub false_alarms: usize,
    /// Detection delay t_d = (first decision declaring the fault's axis) − t_f [s] of the run's first
    /// detected fault.
    pub delay: Option<f64>,
    /// Estimation error Γ̂ − Γ of the last decision on that fault (> 0: the fault under-estimated, as the
    /// thesis's e > 0).
    pub error: Option<f64>,
}

/// One fault as the run's FDI saw it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FaultDetection {
    /// Faulty vehicle's id.
    pub vehicle: u16,
    /// Axis index (0 surge, 1 sway, 2 yaw).
    pub axis: usize,
    /// Fault time t_f [s].
    pub t_f: f64,
    /// True effectiveness Γ after the fault.
    pub gamma: f64,
    /// Measured detection delay t_d = (first decision declaring the axis) − t_f [s]; `None`: not detected.
    pub t_d: Option<f64>,
    /// Γ̂ of the last decision on the axis.
    pub gamma_hat: Option<f64>,
}

impl FaultDetection {
    /// The estimation error e = Γ̂ − Γ (> 0: the fault under-estimated).
    pub fn error(&self) -> Option<f64> {
        self.gamma_hat.map(|g| g - self.gamma)
    }
}

/// Every fault of `r` with what `out`'s FDI decided on its vehicle and axis.
pub fn fault_detections(r: &crate::config::Resolved, out: &RunOutput) -> Vec<FaultDetection> {
    let ts = r.plant.ts;
    r.faults
        .iter()
        .map(|f| {
            let id = r.ids[f.vehicle].get();
            let a = f.axis.index();
            let mut d = FaultDetection {
                vehicle: id,
                axis: a,
                t_f: f.t_f,
                gamma: f.effectiveness(),
                t_d: None,
                gamma_hat: None,
            };
            for e in out.stats.units.fdi_events.iter().filter(|e| e.vehicle == id) {
                let t = e.step as f64 * ts;
                if t + 1e-9 >= f.t_f && e.gamma_hat[a] < 1.0 {
                    d.t_d.get_or_insert(t - f.t_f);
                    d.gamma_hat = Some(e.gamma_hat[a]);
                }
            }
            d
        })
        .collect()
}

/// Judges `out`'s FDI decisions against the faults of `r`.
pub fn fdi_outcome(r: &crate::config::Resolved, out: &RunOutput) -> FdiOutcome {
    let ts = r.plant.ts;
    let mut o = FdiOutcome { decisions: out.stats.units.fdi_events.len(), ..FdiOutcome::default() };
    let mut first: Option<usize> = None;
    for e in &out.stats.units.fdi_events {
        let t = e.step as f64 * ts;
        let Some(i) = r.ids.iter().position(|v| v.get() == e.vehicle) else { continue };
        for a in (0..3).filter(|a| e.gamma_hat[*a] < 1.0) {
            let hit = r.faults.iter().position(|f| f.vehicle == i && f.axis.index() == a && t + 1e-9 >= f.t_f);
            match hit {
                Some(j) => {
                    let f = &r.faults[j];
                    if first.is_none_or(|k| k == j) {
                        first = Some(j);
                        o.delay.get_or_insert(t - f.t_f);
                        o.error = Some(e.gamma_hat[a] - f.effectiveness());
                    }
                }
                None => o.false_alarms += 1,
            }
        }
    }
    o
}
