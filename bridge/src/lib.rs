//! # auv-bridge
//!
//! The CAN side of the hardware-in-the-loop testbed: thruster allocation, the DBC-described wire codec,
//! SocketCAN I/O with its safety watchdog, and simulated thruster ECUs (ARCHITECTURE §7).
//!
//! - [`allocation`]: τ ↦ per-thruster thrust (pseudo-inverse, null space, uniform scaling) and back.
//! - [`codec`]: the VESC CAN protocol described by a DBC file; candump log lines.
//! - [`curve`]: per-thruster thrust ↔ command curves.
//! - [`safety`]: command freshness / engagement gate and feedback health (pure, time passed in).
//! - [`ecu_sim`]: a simulated thruster ECU (lag, 500 ms watchdog, faults).
//! - [`config`]: the bridge's config file (layout, curves, safety timing).
//! - [`msg`]: the Zenoh message with achieved thrust and health (schema 6).
//! - [`io`]: SocketCAN bus with candump logging; the bridge and ECU-simulator loops.

pub mod allocation;
pub mod codec;
pub mod config;
pub mod curve;
pub mod ecu_sim;
#[doc(hidden)]
pub mod fuzzing;
pub mod io;
pub mod msg;
pub mod safety;

pub use allocation::{Allocated, LayoutError, ThrusterAllocation, ThrusterLayout, ThrusterSpec};
