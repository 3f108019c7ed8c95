//! # auv-testbed
//!
//! The `auvtb` launcher's library: scenario configuration, the in-process lockstep runner, result files and
//! plots. The algorithms live in `auv-plant` and `auv-agents`; this crate wires them together.

pub mod plots;
