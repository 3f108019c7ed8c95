//! Messages of the runtime beyond the plant's own (plant::wire): modem transmissions carrying a unit's
//! [`Share`], and the end-of-run summary each unit sends to the plant.

use auv_agents::controller::Share;
use auv_plant::wire::{DecodeError, Schema, check_finite};
use serde::{Deserialize, Serialize};

/// What a vehicle's modem transmits at step k (schema 3): the unit's share, or nothing this step.
/// Sent every step, so receivers know a step's transmissions are complete.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TxMsg {
    /// The share, if the scheme sent one.
    pub share: Option<Share>,
}

impl Schema for TxMsg {
    const SCHEMA: u16 = 3;
    fn check(&self) -> Result<(), DecodeError> {
        let Some(s) = &self.share else { return Ok(()) };
        if let Some(x) = &s.state {
            check_finite("share.state", x)?;
        }
        for p in &s.plan {
            check_finite("share.plan", p)?;
        }
        if s.plan.len() > 1000 {
            return Err(DecodeError::Size { field: "share.plan", got: s.plan.len(), expected: 1000 });
        }
        if let Some(g) = &s.gamma_hat
            && g.iter().any(|v| !(v.is_finite() && *v > 0.0 && *v <= 1.0))
        {
            return Err(DecodeError::Range(format!("share.gamma_hat {g:?}: each Γ̂ must lie in (0, 1]")));
        }
        Ok(())
    }
}

/// A unit's statistics at the end of a run (schema 11; 8 lacked `skipped_steps`, 7 the redesign figures),
/// merged by the plant into metrics.json. Repeated until the plant acknowledges it
/// ([`auv_plant::wire::SummaryAckMsg`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SummaryMsg {
    /// Solve time of every step [s].
    pub solve_times: Vec<f64>,
    /// Fallbacks.
    pub fallbacks: u64,
    /// Failed steps.
    pub failed_steps: u64,
    /// Shares offered.
    pub messages_offered: u64,
    /// FDI deliveries.
    pub fdi_deliveries: u64,
    /// Riccati iterations.
    pub riccati_iterations: u64,
    /// Predicted spectral radius.
    pub predicted_spectral_radius: Option<f64>,
    /// Neighbour-steps without usable data.
    pub absent_neighbours: u64,
    /// Online redesigns after FDI estimates.
    pub redesigns: u64,
    /// Riccati iterations of those redesigns.
    pub redesign_iterations: u64,
    /// Predicted post-fault cost of the last redesign.
    pub predicted_cost: Option<f64>,
    /// Bargaining weights α (cooperative game).
    pub alpha: Option<Vec<f64>>,
    /// Fault estimates delivered to the unit's controller.
    pub fdi_events: Vec<crate::runner::FdiEvent>,
    /// Steps on which some agent's transmission did not arrive within the barrier timeout.
    pub silent_steps: u64,
    /// Steps this unit never decided because the plant had moved past them (their data were lost).
    pub skipped_steps: u64,
    /// Messages rejected by strict decoding.
    pub rejected: u64,
    /// First error, if any.
    pub first_error: Option<String>,
    /// The links into this unit's vehicle.
    pub links: Option<crate::links::LinkReport>,
}

impl Schema for SummaryMsg {
    const SCHEMA: u16 = 11;
    fn check(&self) -> Result<(), DecodeError> {
        check_finite("solve_times", &self.solve_times)?;
        check_finite("predicted_cost", self.predicted_cost.as_slice())?;
        check_finite("alpha", self.alpha.as_deref().unwrap_or(&[]))?;
        for e in &self.fdi_events {
            check_finite("fdi_events.gamma_hat", &e.gamma_hat)?;
        }
        Ok(())
    }
}
