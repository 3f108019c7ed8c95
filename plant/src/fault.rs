//! Actuator faults [2.25], per vehicle and axis, active from t_f.

use crate::model::Input;
use crate::params::VehicleParams;
use serde::{Deserialize, Serialize};

/// Actuator axis: surge force τ_u, sway force τ_v or yaw moment τ_r.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// τ_u, the thesis's "X-axis actuator".
    X,
    /// τ_v.
    Y,
    /// τ_r.
    Yaw,
}

impl Axis {
    /// Index into τ.
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Yaw => 2,
        }
    }
}

/// The fault classes of [2.25].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum FaultKind {
    /// Loss of effectiveness: u^f = Γ u with Γ = 1 − loss, 0 < Γ < 1.
    Loe {
        /// Lost fraction of effectiveness (0.2 is the thesis's "20 % LOE").
        loss: f64,
    },
    /// Float: Γ = 0, the actuator produces nothing.
    Float,
    /// Lock-in-place: Γ = 0, the actuator stays at `value` (u_min < value < u_max).
    LockInPlace {
        /// The stuck actuation level.
        value: f64,
    },
    /// Hard-over: Γ = 0, the actuator goes to its maximum (`high`) or minimum.
    HardOver {
        /// true: u_max, false: u_min.
        high: bool,
    },
}

/// A fault on one actuator of one vehicle, active for t ≥ `t_f`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActuatorFault {
    /// Index of the vehicle in the team (0-based).
    pub vehicle: usize,
    /// Faulty axis.
    pub axis: Axis,
    /// Fault time t_f [s].
    pub t_f: f64,
    /// Fault class.
    pub kind: FaultKind,
}

impl ActuatorFault {
    /// Effectiveness Γ of the axis once the fault is active.
    pub fn effectiveness(&self) -> f64 {
        match self.kind {
            FaultKind::Loe { loss } => 1.0 - loss,
            _ => 0.0,
        }
    }

    /// Checks the fault's own numbers against the vehicle's limits.
    pub fn validate(&self, p: &VehicleParams) -> Result<(), String> {
        if !self.t_f.is_finite() || self.t_f < 0.0 {
            return Err(format!("t_f = {}: must be a finite time ≥ 0", self.t_f));
        }
        match self.kind {
            FaultKind::Loe { loss } if !(loss > 0.0 && loss < 1.0) => Err(format!(
                "loss = {loss}: a loss of effectiveness lies strictly between 0 and 1 (use kind = \"float\" for 1)"
            )),
            FaultKind::LockInPlace { value } => {
                let m = p.tau_max[self.axis.index()];
                if value.is_finite() && value.abs() < m {
                    Ok(())
                } else {
                    Err(format!("value = {value}: a locked actuator sits strictly inside ±{m}"))
                }
            }
            _ => Ok(()),
        }
    }

    /// Applies the fault to the (already saturated) input of its vehicle if it is active at `t`.
    pub fn apply(&self, t: f64, p: &VehicleParams, u: &mut Input) {
        if t + 1e-9 < self.t_f {
            return;
        }
        let i = self.axis.index();
        u[i] = match self.kind {
            FaultKind::Loe { loss } => (1.0 - loss) * u[i],
            FaultKind::Float => 0.0,
            FaultKind::LockInPlace { value } => value,
            FaultKind::HardOver { high } => {
                if high {
                    p.tau_max[i]
                } else {
                    -p.tau_max[i]
                }
            }
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_class_acts_as_2_25() {
        let p = VehicleParams::default();
        let mk = |kind| ActuatorFault { vehicle: 0, axis: Axis::X, t_f: 40.0, kind };
        let u0 = Input::new(100.0, 50.0, 10.0);
        let run = |f: ActuatorFault, t| {
            let mut u = u0;
            f.apply(t, &p, &mut u);
            u
        };
        assert_eq!(run(mk(FaultKind::Loe { loss: 0.2 }), 39.9), u0);
        assert_eq!(run(mk(FaultKind::Loe { loss: 0.2 }), 40.0), Input::new(80.0, 50.0, 10.0));
        assert_eq!(run(mk(FaultKind::Float), 41.0)[0], 0.0);
        assert_eq!(run(mk(FaultKind::LockInPlace { value: -30.0 }), 41.0)[0], -30.0);
        assert_eq!(run(mk(FaultKind::HardOver { high: true }), 41.0)[0], 400.0);
        assert_eq!(run(mk(FaultKind::HardOver { high: false }), 41.0)[0], -400.0);
        assert!(mk(FaultKind::Loe { loss: 1.0 }).validate(&p).is_err());
        assert!(mk(FaultKind::LockInPlace { value: 400.0 }).validate(&p).is_err());
        assert!((mk(FaultKind::Loe { loss: 0.4 }).effectiveness() - 0.6).abs() < 1e-15);
    }
}
