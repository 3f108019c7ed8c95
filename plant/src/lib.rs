//! # auv-plant
//!
//! The vehicle side of the testbed: the 3-DOF horizontal-plane AUV model of the thesis (chapter 2), its
//! linearisation and zero-order-hold discretisation, the team simulation with ocean-current drift forces,
//! measurement noise and actuator faults, and the performance measures of Table 3.5.
//!
//! Everything here is pure and deterministic: no clock, no I/O, every random stream seeded.
//!
//! | module | thesis | what |
//! |---|---|---|
//! | [`params`] | Table 3.1 | vehicle parameters and their validation |
//! | [`model`] | [2.7]–[2.13], [2.19], [2.23] | nonlinear dynamics, Coriolis matrix, Jacobians |
//! | [`discretize`] | [2.24] | zero-order hold by the augmented-matrix exponential |
//! | [`fault`] | [2.25] | loss of effectiveness, float, lock-in-place, hard-over |
//! | [`disturbance`] | [2.20] | ocean-current drift force random walk, measurement noise |
//! | [`team`] | §3.5 | the team simulation (RK4 or the linear prediction model) |
//! | [`metrics`] | Table 3.5 | tracking, formation, steady-state, control and total costs, settling times |
//! | [`ids`] | — | validated vehicle identifiers |
//! | [`wire`] | — | key expressions, CBOR message header and strict decoding (ARCHITECTURE §3) |

pub mod discretize;
pub mod disturbance;
pub mod fault;
pub mod field;
#[doc(hidden)]
pub mod fuzzing;
pub mod ids;
pub mod metrics;
pub mod model;
pub mod params;
pub mod team;
pub mod wire;

pub use discretize::{Discretization, zoh};
pub use fault::{ActuatorFault, Axis, FaultKind};
pub use field::FieldError;
pub use ids::VehicleId;
pub use metrics::{Metrics, MetricsWindow, Recording, SettlingBand};
pub use model::{Input, OperatingPoint, State};
pub use params::VehicleParams;
pub use team::{Measurement, PlantConfig, PlantError, PlantModel, StepReport, TeamSim};
