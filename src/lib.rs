//! # auv-testbed
//!
//! The `auvtb` launcher's library: scenario configuration, the in-process lockstep runner, result files and
//! plots. The algorithms live in `auv-plant` and `auv-agents`; this crate wires them together.
//!
//! | module | what |
//! |---|---|
//! | [`atomic`] | atomic file writes (unique temporary, fsync of file and directory) |
//! | [`config`], [`links`], [`runner`], [`stats`] | the pure lockstep core, re-exported from `auv-lockstep` (scenario resolution, link layer, runner, run statistics) |
//! | [`output`] | `results/<run>/`: metrics.json, trajectories.csv, report.md, written atomically |
//! | [`hil`] | hardware in the loop: the CAN bridge of a vehicle, simulated ECUs, fault injection into them |
//! | [`net`] | the Zenoh runtime: plant server, control units, embedded launcher |
//! | [`plots`] | the thesis's figure set as SVG, and the link timeline from a recording's link events |
//! | [`record`] | MCAP recording of a run's traffic (Foxglove), replay onto Zenoh, the byte-for-byte replay check |
//! | [`report`] | `auvtb report thesis`: every thesis table re-run, the claims C1–C15 evaluated |
//! | [`sweep`] | `auvtb sweep`: a grid of runs over config keys, schemes and seeds; sharding, resume, merge, CSV, plots |
//! | [`teams`] | random teams (2–20 vehicles, any connected graph, partial pinning, faults) and the formation property |
//! | [`thesis`] | the thesis's published numbers, for side-by-side reports |

pub mod atomic;
pub use auv_lockstep::{config, links, runner, stats};
#[doc(hidden)]
pub mod fuzzing;
pub mod hil;
pub mod net;
pub mod output;
pub mod plots;
pub mod record;
pub mod report;
pub mod sweep;
pub mod teams;
pub mod thesis;
