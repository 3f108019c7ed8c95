//! `[control.game]`: the game schemes' weights and iteration controls.

use super::coupled::SolverOptions;
use crate::params::{ParamError, Weights};
use serde::{Deserialize, Serialize};

/// `[control.game]`: weights and iteration controls of the dynamic-game schemes.
///
/// ```toml
/// [control.game]
/// q = [1e5, 1e5, 1e5]        # Table 3.4
/// r = [10.0, 10.0, 10.0]     # Table 3.4
/// tolerance = 1e-10          # relative change at which the coupled-Riccati iteration stops
/// max_iter = 5000
/// exchange_tolerance = 1e-6  # semi-decentralized gain exchange: relative gain change of a settled agent
/// exchange_max_rounds = 200
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GameParams {
    /// diag(Q_i) on z_i = C e_i.
    pub q: [f64; 3],
    /// diag(R_i) on δu_i.
    pub r: [f64; 3],
    /// Relative tolerance of the coupled-Riccati iterations.
    pub tolerance: f64,
    /// Iteration budget of the coupled-Riccati iterations.
    pub max_iter: usize,
    /// Relative gain change below which an agent of the gain exchange counts as settled.
    pub exchange_tolerance: f64,
    /// Round budget of the design-time gain exchange.
    pub exchange_max_rounds: usize,
}

impl Default for GameParams {
    /// Table 3.4's game weights (Q = 1e5 I, R = 10 I).
    fn default() -> Self {
        Self {
            q: [1e5; 3],
            r: [10.0; 3],
            tolerance: 1e-10,
            max_iter: 5000,
            exchange_tolerance: 1e-6,
            exchange_max_rounds: 200,
        }
    }
}

impl GameParams {
    /// Validates the weights and iteration controls (errors start with the field name).
    pub fn validate(&self) -> Result<(), ParamError> {
        Weights { q: self.q, r: self.r }.validate("control.game")?;
        for (name, v) in [("tolerance", self.tolerance), ("exchange_tolerance", self.exchange_tolerance)] {
            if !(v.is_finite() && v > 0.0 && v < 1.0) {
                return Err(ParamError::new(format!("control.game.{name}"), format!("= {v}: must lie in (0, 1)")));
            }
        }
        if self.max_iter == 0 {
            return Err(ParamError::new("control.game.max_iter", "must be ≥ 1"));
        }
        if self.exchange_max_rounds == 0 {
            return Err(ParamError::new("control.game.exchange_max_rounds", "must be ≥ 1"));
        }
        Ok(())
    }

    /// The coupled-Riccati iteration controls.
    pub fn solver(&self) -> SolverOptions {
        SolverOptions { tolerance: self.tolerance, max_iter: self.max_iter }
    }
}
