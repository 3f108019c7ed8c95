//! Running a team: the Zenoh runtime ([`net`]: plant server, control units, the channel role, the embedded
//! launcher), hardware in the loop ([`hil`]: a vehicle's CAN bridge, simulated ECUs, faults injected into them)
//! and the MCAP recording of a run's traffic with its replay ([`record`]), and the same traffic served live to
//! Foxglove ([`live_view`]). Imports the lockstep core only.

pub mod hil;
pub mod live_view;
pub mod net;
pub mod record;
