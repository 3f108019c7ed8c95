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
    pub fn validate(&self, p: &VehicleParams) -> Result<(), crate::FieldError> {
        if !self.t_f.is_finite() || self.t_f < 0.0 {
            return Err(crate::FieldError::new("t_f", format!("= {}: must be a finite time ≥ 0", self.t_f)));
        }
        match self.kind {
            FaultKind::Loe { loss } if !(loss > 0.0 && loss < 1.0) => Err(crate::FieldError::new(
                "loss",
                format!("= {loss}: a loss of effectiveness lies strictly between 0 and 1 (use kind = \"float\" for 1)"),
            )),
            FaultKind::LockInPlace { value } => {
                let m = p.tau_max[self.axis.index()];
                if value.is_finite() && value.abs() < m {
                    Ok(())
                } else {
                    Err(crate::FieldError::new(
                        "value",
                        format!("= {value}: a locked actuator sits strictly inside ±{m}"),
                    ))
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

    /// Limits that differ per axis, so a fault landing on the wrong axis shows.
    fn params() -> VehicleParams {
        VehicleParams { tau_max: [400.0, 300.0, 100.0], ..VehicleParams::default() }
    }

    fn on(axis: Axis, kind: FaultKind) -> ActuatorFault {
        ActuatorFault { vehicle: 1, axis, t_f: 10.0, kind }
    }

    #[test]
    fn axis_indices() {
        assert_eq!([Axis::X.index(), Axis::Y.index(), Axis::Yaw.index()], [0, 1, 2]);
    }

    #[test]
    fn each_class_acts_on_its_own_axis() {
        let p = params();
        let u0 = Input::new(100.0, 50.0, 10.0);
        for (axis, i) in [(Axis::X, 0), (Axis::Y, 1), (Axis::Yaw, 2)] {
            for (kind, want) in [
                (FaultKind::Loe { loss: 0.25 }, 0.75 * u0[i]),
                (FaultKind::Float, 0.0),
                (FaultKind::LockInPlace { value: -7.0 }, -7.0),
                (FaultKind::HardOver { high: true }, p.tau_max[i]),
                (FaultKind::HardOver { high: false }, -p.tau_max[i]),
            ] {
                let mut u = u0;
                on(axis, kind).apply(10.0, &p, &mut u);
                let mut expected = u0;
                expected[i] = want;
                assert_eq!(u, expected, "{axis:?} {kind:?}");
                let mut u = u0;
                on(axis, kind).apply(9.9, &p, &mut u);
                assert_eq!(u, u0, "{axis:?} {kind:?} before t_f");
            }
        }
    }

    #[test]
    fn activation_tolerance_at_t_f() {
        // Active for t ≥ t_f − 1e-9 (t + 1e-9 == t_f exactly for these values), inactive before.
        let p = params();
        let f = on(Axis::Y, FaultKind::Float);
        let run = |t: f64| {
            let mut u = Input::new(1.0, 2.0, 3.0);
            f.apply(t, &p, &mut u);
            u[1]
        };
        assert_eq!(run(10.0 - 1e-9), 0.0);
        assert_eq!(run(10.0 - 3e-9), 2.0);
        assert_eq!(run(10.0), 0.0);
        assert_eq!(run(1e6), 0.0);
    }

    #[test]
    fn effectiveness_of_each_class() {
        assert_eq!(on(Axis::X, FaultKind::Loe { loss: 0.25 }).effectiveness(), 0.75);
        assert_eq!(on(Axis::X, FaultKind::Loe { loss: 0.5 }).effectiveness(), 0.5);
        assert_eq!(on(Axis::X, FaultKind::Float).effectiveness(), 0.0);
        assert_eq!(on(Axis::X, FaultKind::LockInPlace { value: 3.0 }).effectiveness(), 0.0);
        assert_eq!(on(Axis::X, FaultKind::HardOver { high: true }).effectiveness(), 0.0);
    }

    #[test]
    fn validate_fault_time() {
        let p = params();
        let at = |t_f| ActuatorFault { t_f, ..on(Axis::X, FaultKind::Float) };
        assert_eq!(at(0.0).validate(&p), Ok(()));
        assert_eq!(at(10.0).validate(&p), Ok(()));
        for t_f in [-1e-12, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(at(t_f).validate(&p).is_err(), "t_f = {t_f}");
        }
    }

    #[test]
    fn validate_loss_bounds() {
        let p = params();
        for loss in [1e-12, 0.2, 0.5, 1.0 - 1e-12] {
            assert_eq!(on(Axis::X, FaultKind::Loe { loss }).validate(&p), Ok(()), "loss = {loss}");
        }
        for loss in [0.0, 1.0, -0.1, 1.1, f64::NAN] {
            assert!(on(Axis::X, FaultKind::Loe { loss }).validate(&p).is_err(), "loss = {loss}");
        }
    }

    #[test]
    fn validate_lock_value_against_the_axis_limit() {
        // Limits 400, 300, 100: a value must lie strictly inside ±limit of its own axis.
        let p = params();
        for (axis, m) in [(Axis::X, 400.0), (Axis::Y, 300.0), (Axis::Yaw, 100.0)] {
            let lock = |value| on(axis, FaultKind::LockInPlace { value }).validate(&p);
            for value in [0.0, -7.0, m - 1e-9, -(m - 1e-9)] {
                assert_eq!(lock(value), Ok(()), "{axis:?} value = {value}");
            }
            for value in [m, -m, m + 1.0, -m - 1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                assert!(lock(value).is_err(), "{axis:?} value = {value}");
            }
        }
        // 350 is inside X's limit but outside Y's and yaw's.
        assert_eq!(on(Axis::X, FaultKind::LockInPlace { value: 350.0 }).validate(&p), Ok(()));
        assert!(on(Axis::Y, FaultKind::LockInPlace { value: 350.0 }).validate(&p).is_err());
        assert!(on(Axis::Yaw, FaultKind::LockInPlace { value: 200.0 }).validate(&p).is_err());
    }

    #[test]
    fn validate_accepts_classes_without_numbers() {
        let p = params();
        for axis in [Axis::X, Axis::Y, Axis::Yaw] {
            assert_eq!(on(axis, FaultKind::Float).validate(&p), Ok(()));
            assert_eq!(on(axis, FaultKind::HardOver { high: true }).validate(&p), Ok(()));
            assert_eq!(on(axis, FaultKind::HardOver { high: false }).validate(&p), Ok(()));
        }
    }
}
