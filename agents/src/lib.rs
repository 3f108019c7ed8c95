//! # auv-agents
//!
//! The agent side of the testbed: the information-exchange graph, the virtual-leader reference and the
//! formation errors of chapter 3, the pure [`Controller`] interface every formation-control scheme
//! implements, the Riccati solvers, and the schemes themselves.
//!
//! Nothing in this crate touches a network, a runtime or a clock: a controller is a value built from a
//! configuration and stepped with numbers, so the same code runs in one process, as separate processes
//! over Zenoh, in tests and in benchmarks.
//!
//! | module | thesis | what |
//! |---|---|---|
//! | [`graph`] | §3.2, §3.3 | adjacency 𝒜, Laplacian ℒ, W = ℒ + G, neighbour sets N_i / N̄_i, connectivity |
//! | [`formation`] | [3.2]–[3.5], [3.20]–[3.22] | formation offsets, virtual leader, formation errors |
//! | [`leader`] | [3.2] | what a unit knows of the virtual leader: seen, unknown, or estimated (the leader observer) |
//! | [`controller`] | — | the interface between a scheme and the runtime |
//! | [`design_error`] | — | why a design failed: [`DesignError`], one variant per cause |
//! | [`fdi`] | chapter 4 | FDI: emulated (Γ̂ at t_f + t_d with an error), from actuator feedback, and estimated from the motion (RLS) |
//! | [`riccati`] | [2.40]–[2.41] | discrete algebraic Riccati equation by the structured doubling algorithm |
//! | [`spectral`] | — | the spectral radius of a team closed loop: dense Schur when small, Arnoldi on large teams |
//! | [`link`] | — | acoustic-modem channel engine: airtime, propagation, half-duplex, collisions, TDMA, loss, outages |
//! | [`lqr`] | — | oracle lane tracker: each vehicle an LQR on its own tracking error x_i − x_i^* (needs x^*) |
//! | [`lqr_distributed`] | [3.21] | the honest baseline: δu_i = −c K e_i, coupling gain c chosen from the graph |
//! | [`mpc`] | §2.4, Problems 3.1, 3.4, 3.6 | centralized, semi-decentralized and decentralized MPC (Clarabel QPs) |
//! | [`game`] | §2.5, §3.2.2–§3.4.2, ch. 4 | the dynamic-game schemes: coupled Riccati, Nash, Pareto + bargaining, gain exchange |
//! | [`messages`] | [3.29] | the gain-exchange message a [`Share`] carries (re-exported by `game::exchange`) |
//! | [`offset_free`] | — | offset-free tracking: an input-disturbance observer around any scheme |
//! | [`gains`] | [2.48]–[2.49], [3.13]–[3.19], [3.28]–[3.38] | the static K and P of lqr and the game schemes, for `auvtb gains` |
//! | [`params`] | Table 3.4 | the weight pair, the field-named [`params::ParamError`], the LQR, offset-free and leader-observer parameters |
//! | [`kind`] | — | the schemes by name ([`SchemeKind`]) |
//! | [`design`] | — | the team-level design inputs: `[control]` and [`TeamDesign`] |
//! | [`scheme`] | — | the registry: [`SchemeKind::build`] makes a scheme's units (the top of the crate) |
//! | [`stats`] | — | one unit's run statistics and their merge rules, from the design report to metrics.json |

pub mod controller;
pub mod design;
pub mod design_error;
pub(crate) mod effectiveness;
pub mod fdi;
pub mod field;
pub mod formation;
#[doc(hidden)]
pub mod fuzzing;
pub mod gains;
pub mod game;
pub mod graph;
pub mod kind;
pub mod leader;
pub mod link;
pub mod lqr;
pub mod lqr_distributed;
pub mod messages;
pub mod mpc;
pub mod offset_free;
pub mod params;
pub mod riccati;
pub mod scheme;
pub mod spectral;
pub mod stats;
#[doc(hidden)]
pub mod testing;

pub use controller::{ControlError, ControlUnit, Controller, Decision, MeasuredState, Observation, Received, Share};
pub use design::{Formulation, TeamDesign};
pub use design_error::DesignError;
pub use field::FieldError;
pub use formation::{Formation, FormationError, VirtualLeader};
pub use graph::{FormationGraph, GraphError, Topology};
pub use kind::SchemeKind;
pub use link::{AcousticChannel, Delivery, LinkProfile, LinkStats};
pub use params::Weights;
pub use riccati::{DareSolution, SolveError};
