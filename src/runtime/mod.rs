//! Running a team: the Zenoh runtime ([`net`]: plant server, control units, the channel role, the embedded
//! launcher), hardware in the loop ([`hil`]: a vehicle's CAN bridge, simulated ECUs, faults injected into them)
//! and the MCAP recording of a run's traffic with its replay ([`record`]). Imports the lockstep core only.

pub mod hil;
pub mod net;
pub mod record;
