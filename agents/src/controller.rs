//! The interface between a formation-control scheme and whatever runs it.
//!
//! A control unit is either an agent (the controller on board vehicle i, commanding vehicle i) or the
//! central unit of a centralized scheme (commanding every vehicle). Each step it gets an [`Observation`]
//! — the measurements it holds and the neighbour messages that have reached it, each with its age — and
//! returns a [`Decision`]: the command(s) and the [`Share`] it wants to broadcast to its neighbours.
//! There is no clock, network or runtime in here; the runtime measures solve times around `step`.

pub use crate::design_error::{DesignError, GameStage, RiccatiProblem};
use auv_plant::{Input, State, VehicleId};
use serde::{Deserialize, Serialize};

/// A leader estimate as shared: the leader's pose at the share's step and the hops to a unit that sees it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LeaderShare {
    /// x^*(k) position and heading (x, y, ψ).
    pub pose: [f64; 3],
    /// 0: the sender sees the leader; n: the estimate came over n links.
    pub hops: u8,
}

/// Where a controller runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum ControlUnit {
    /// On board the vehicle, commanding it alone.
    Agent(VehicleId),
    /// The central unit, commanding the whole team.
    Central,
}

/// A measured state held by a control unit, with how many steps old it is (0 = this step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredState {
    /// Vehicle the measurement is of.
    pub vehicle: VehicleId,
    /// Age in steps.
    pub age: u64,
    /// Measured state.
    pub state: State,
}

/// What one unit broadcasts to its neighbours each step. Schemes fill what they need; the runtime carries
/// it and reports its encoded size.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Share {
    /// The sender's measured state x_j(k).
    pub state: Option<[f64; 6]>,
    /// The sender's planned input-error sequence δũ_j (semi-decentralized MPC [3.24b]).
    pub plan: Vec<[f64; 3]>,
    /// The sender's estimated actuator effectiveness Γ̂_j (chapter 4).
    pub gamma_hat: Option<[f64; 3]>,
    /// The sender's formation error e_j(k) [3.21] (semi-decentralized game: the blocks of ē_i [3.27]).
    #[serde(default)]
    pub error: Option<[f64; 6]>,
    /// The sender's gain-exchange message (semi-decentralized game [3.29]), while its protocol is active.
    #[serde(default)]
    pub gains: Option<crate::messages::GainMessage>,
    /// The sender's knowledge of the virtual leader, when some neighbour estimates it ([`crate::leader`]).
    #[serde(default)]
    pub leader: Option<LeaderShare>,
}

/// A neighbour's share as received, with its age in steps.
#[derive(Debug, Clone, PartialEq)]
pub struct Received {
    /// Sender.
    pub from: VehicleId,
    /// Steps since it was sent.
    pub age: u64,
    /// Content.
    pub share: Share,
}

/// Everything a unit knows at step k.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// Step k.
    pub step: u64,
    /// Measurements held (an agent: its own; the central unit: every vehicle's as received).
    pub measurements: &'a [MeasuredState],
    /// Neighbour shares that have arrived (the freshest of each sender).
    pub received: &'a [Received],
}

impl Observation<'_> {
    /// The freshest measurement of `vehicle`, or [`ControlError::MissingMeasurement`].
    pub fn own(&self, vehicle: VehicleId) -> Result<&MeasuredState, ControlError> {
        self.measurements
            .iter()
            .filter(|m| m.vehicle == vehicle)
            .min_by_key(|m| m.age)
            .ok_or(ControlError::MissingMeasurement(vehicle, self.step))
    }

    /// The freshest share received from `sender`, if any.
    pub fn from(&self, sender: VehicleId) -> Option<&Received> {
        self.received.iter().filter(|r| r.from == sender).min_by_key(|r| r.age)
    }
}

/// What a unit decided at step k.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Decision {
    /// Command for each vehicle the unit controls.
    pub commands: Vec<(VehicleId, Input)>,
    /// What to broadcast to neighbours (None: nothing this step).
    pub share: Option<Share>,
    /// Whether the step fell back from the scheme's nominal problem (counted in the metrics).
    pub fallback: bool,
}

/// Why a controller could not decide.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// The unit has no usable measurement of a vehicle it needs.
    #[error("no measurement of vehicle {0} at step {1}")]
    MissingMeasurement(VehicleId, u64),
    /// The design could not be computed.
    #[error("controller design failed: {0}")]
    Design(#[from] DesignError),
    /// A numerical solve failed at run time.
    #[error("solve failed at step {step}: {reason}")]
    Solve {
        /// Step.
        step: u64,
        /// Why.
        reason: String,
    },
}

/// A formation-control scheme's controller for one control unit.
pub trait Controller: Send {
    /// Where it runs and what it commands.
    fn unit(&self) -> ControlUnit;

    /// Decides the command(s) of step `obs.step`.
    fn step(&mut self, obs: &Observation<'_>) -> Result<Decision, ControlError>;

    /// What the design cost and predicts (e.g. t_Iter of the thesis's tables), as run statistics whose
    /// counters are zero: the unit's driver adds what it counts itself ([`crate::stats::UnitStats`]).
    fn design_report(&self) -> crate::stats::UnitStats {
        crate::stats::UnitStats::default()
    }

    /// The breakdown of the predicted post-fault performance index [4.14]/[4.24]/[4.37]/[4.49] of the last
    /// redesign (games only; its total is the statistics' `predicted_cost`).
    fn predicted_cost(&self) -> Option<crate::game::index::PredictedCost> {
        None
    }

    /// An FDI estimate Γ̂ has reached this unit (chapter 4): the runtime calls this at t_f + t_d for the
    /// vehicles whose estimates the scheme's information rules allow it to see, when accommodation is on.
    /// Schemes redesign themselves here (prediction model with BΓ̂, δu = u − u^*/Γ̂ [4.2]); the default
    /// ignores it, which is the "no recovery" behaviour.
    fn on_fault_estimate(&mut self, estimate: &crate::fdi::FaultEstimate) -> Result<(), ControlError> {
        let _ = estimate;
        Ok(())
    }
}
