//! # auv-lockstep
//!
//! The pure lockstep core of the testbed, shared by the in-process runner, the Zenoh runtime of the
//! `auvtb` launcher and the closed-loop tests: no Zenoh, no tokio, no I/O beyond reading config files.
//!
//! | module | what |
//! |---|---|
//! | [`config`] | scenario TOML: typed sections with the thesis's defaults, validation naming field and fix |
//! | [`links`] | the acoustic link layer of a run: channel engine, ground-truth distances, link figures |
//! | [`modem`] | the emulated channel as an `auv_modem::Modem`: the team's shared water, one modem handle per node |
//! | [`payload`] | fitting a share to a modem's payload: the leader estimate on leader turns, the rest in order |
//! | [`schedule`] | when a vehicle offers its share: a period, its own TDMA slots, event-triggered sharing |
//! | [`runner`] | the lockstep loop: the plant's half ([`runner::PlantLoop`]), a unit's half ([`runner::UnitDriver`]), and both in one process ([`runner::run`]) |
//! | [`stats`] | a run's statistics: the units' merged figures, the network and hardware sides |

pub mod config;
pub mod link_error;
pub mod link_setup;
pub mod links;
pub mod modem;
pub mod payload;
pub mod run_error;
pub mod runner;
pub mod schedule;
pub mod stats;
pub mod vessel;
