//! # auv-bridge
//!
//! The CAN side of the hardware-in-the-loop testbed: thruster allocation, the DBC-described wire codec,
//! SocketCAN I/O with its safety watchdog, and simulated thruster ECUs (ARCHITECTURE §7).
//!
//! - [`allocation`]: τ ↦ per-thruster thrust (pseudo-inverse, null space, uniform scaling) and back.
//! - [`codec`]: the VESC CAN protocol described by a DBC file; candump log lines.
//! - [`curve`]: per-thruster thrust ↔ command curves.

pub mod allocation;
pub mod codec;
pub mod curve;

pub use allocation::{Allocated, LayoutError, ThrusterAllocation, ThrusterLayout, ThrusterSpec};
