//! # auv-bridge
//!
//! The CAN side of the hardware-in-the-loop testbed: thruster allocation, the DBC-described wire codec,
//! SocketCAN I/O with its safety watchdog, and simulated thruster ECUs (ARCHITECTURE §7).
//!
//! This crate is where the CAN bridge lands; it depends only on `auv-plant` for the vehicle's input
//! vector and limits. Nothing is exported yet.
