//! The validated parameters every scheme family shares: the weight pair of Table 3.4, the field-named
//! [`ParamError`], and the parameters of the LQR schemes, of offset-free tracking and of the leader observer.
//! The MPC and game families keep theirs beside their code ([`crate::mpc::params`], [`crate::game::params`]);
//! [`crate::design::ControlConfig`] gathers them all. Nothing here depends on a scheme, so every scheme and the
//! registry ([`crate::scheme`]) build on it.

pub use crate::field::FieldError;
use nalgebra::{DMatrix, Matrix3};
use serde::{Deserialize, Serialize};

/// A diagonal weight pair (Table 3.4): output penalty Q on z = C e and input penalty R on δu.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Weights {
    /// diag(Q).
    pub q: [f64; 3],
    /// diag(R).
    pub r: [f64; 3],
}

impl Weights {
    /// Checks Q ⪰ 0 and R ≻ 0; `field` names the config section in the error.
    pub fn validate(&self, field: &str) -> Result<(), ParamError> {
        if let Some(v) = self.q.iter().find(|v| !v.is_finite() || **v < 0.0) {
            return Err(ParamError::new(
                format!("{field}.q"),
                format!("contains {v}: Q must be positive semidefinite (finite entries ≥ 0)"),
            ));
        }
        if let Some(v) = self.r.iter().find(|v| !v.is_finite() || **v <= 0.0) {
            return Err(ParamError::new(
                format!("{field}.r"),
                format!("contains {v}: R must be positive definite (finite entries > 0)"),
            ));
        }
        Ok(())
    }

    /// Q as a matrix.
    pub fn q_matrix(&self) -> Matrix3<f64> {
        Matrix3::from_diagonal(&self.q.into())
    }

    /// R as a matrix.
    pub fn r_matrix(&self) -> DMatrix<f64> {
        DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&self.r))
    }
}

/// A scheme parameter its validation rejected: the dotted config field and what is wrong with it
/// ("control.mpc.np: = 0: the prediction horizon must be at least 1"); the one [`FieldError`] of every
/// configuration.
pub type ParamError = FieldError;

/// LQR parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LqrParams {
    /// Q and R.
    #[serde(flatten)]
    pub weights: Weights,
}

impl Default for LqrParams {
    /// The MPC weights of Table 3.4 (Q = 1e5 I, R = I).
    fn default() -> Self {
        Self { weights: Weights { q: [1e5; 3], r: [1.0; 3] } }
    }
}

impl LqrParams {
    /// Validates the weights.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.weights.validate("control.lqr")
    }
}

/// `[control.offset_free]`: the switch and the observer's tuning.
///
/// ```toml
/// [control.offset_free]
/// enabled = true              # default: the formulation's ("robust": on, "thesis": off)
/// disturbance_sigma = 2.0     # N per step: random-walk intensity of d (speed of the estimate)
/// model_sigma = 1e-3          # per step: model error on every state
/// measurement_sigma = 1e-2    # measurement noise on every state (m, rad, m/s, rad/s)
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OffsetFreeParams {
    /// Whether each control unit estimates and cancels the input disturbance; `None` (not in the file):
    /// as `[control] formulation` says ([`crate::design::ControlConfig::offset_free_enabled`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub enabled: Option<bool>,
    /// Standard deviation of the per-step change of d (N; N·m on yaw).
    pub disturbance_sigma: f64,
    /// Standard deviation of the per-step model error on each state.
    pub model_sigma: f64,
    /// Standard deviation of the measurement noise on each state.
    pub measurement_sigma: f64,
}

impl Default for OffsetFreeParams {
    fn default() -> Self {
        Self { enabled: None, disturbance_sigma: 2.0, model_sigma: 1e-3, measurement_sigma: 1e-2 }
    }
}

impl OffsetFreeParams {
    /// Checks every σ is finite and positive (errors start with the field name).
    pub fn validate(&self) -> Result<(), ParamError> {
        for (name, v) in [
            ("disturbance_sigma", self.disturbance_sigma),
            ("model_sigma", self.model_sigma),
            ("measurement_sigma", self.measurement_sigma),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ParamError::new(
                    format!("control.offset_free.{name}"),
                    format!("= {v}: must be a finite number > 0"),
                ));
            }
        }
        Ok(())
    }
}

/// `[control.leader_observer]`: whether unpinned agents estimate the virtual leader from their neighbours'
/// shares, and the pinning gain they then use.
///
/// ```toml
/// [control.leader_observer]
/// enabled = true   # default: the formulation's ("robust": on, "thesis": off — an unpinned agent never knows x^*)
/// gain = 1.0       # g′_i of an agent that estimates the leader, in W = ℒ + G′
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LeaderObserverParams {
    /// Whether agents with g_i = 0 estimate x^* from their neighbours' shares; `None` (not in the file): as
    /// `[control] formulation` says ([`crate::design::ControlConfig::leader_observer_enabled`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub enabled: Option<bool>,
    /// The pinning gain g′_i an estimating agent's design and errors use.
    pub gain: f64,
}

impl Default for LeaderObserverParams {
    fn default() -> Self {
        Self { enabled: None, gain: 1.0 }
    }
}

impl LeaderObserverParams {
    /// Checks the gain is finite and positive.
    pub fn validate(&self) -> Result<(), ParamError> {
        if !(self.gain.is_finite() && self.gain > 0.0) {
            return Err(ParamError::new(
                "control.leader_observer.gain",
                format!("= {}: must be a finite number > 0", self.gain),
            ));
        }
        Ok(())
    }
}
