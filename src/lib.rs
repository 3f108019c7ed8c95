//! # auv-testbed
//!
//! The `auvtb` launcher's library: scenario configuration, the in-process lockstep runner, result files and
//! plots. The algorithms live in `auv-plant` and `auv-agents`; this crate wires them together. Its layout is
//! its layering: each group imports only the groups above it in this table (and the lockstep core).
//!
//! | group | modules | what |
//! |---|---|---|
//! | core | [`config`], [`links`], [`runner`], [`stats`] | the pure lockstep core, re-exported from `auv-lockstep` (scenario resolution, link layer, runner, run statistics) |
//! | [`runtime`] | [`net`], [`hil`], [`record`] | running a team: the Zenoh runtime (plant server, control units, channel, embedded launcher), hardware in the loop (a vehicle's CAN bridge, simulated ECUs), MCAP recording and replay of a run's traffic |
//! | [`results`] | [`output`], [`plots`], [`thesis`], [`atomic`] | what a run leaves behind: `results/<run>/` (metrics.json, trajectories.csv, report.md), the figure set as SVG, the thesis's published numbers beside ours, atomic file writes |
//! | [`experiments`] | [`sweep`], [`teams`], [`report`] | many runs: config-key sweeps with sharding and resume, random teams and the formation property, `auvtb report thesis` (every thesis table re-run, the claims C1–C15) |
//!
//! The command-line front end (`src/cli/`) sits on top and belongs to the `auvtb` binary. The old flat paths
//! (`auv_testbed::net`, `auv_testbed::sweep`, …) stay as re-exports.

pub use auv_lockstep::{config, links, runner, stats};
pub mod experiments;
#[doc(hidden)]
pub mod fuzzing;
pub mod results;
pub mod runtime;

pub use experiments::{report, sweep, teams};
pub use results::{atomic, output, plots, thesis};
pub use runtime::{hil, net, record};
