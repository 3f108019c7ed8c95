//! Many runs at once: [`sweep`] (a grid over config keys, schemes and seeds; sharding, resume, merge, CSV,
//! plots), [`teams`] (random teams of 2–20 vehicles and the formation property) and [`report`]
//! (`auvtb report thesis`: every thesis table re-run and the claims C1–C15 evaluated). The top of the
//! library: imports results, runtime and the core, and nothing imports it but the CLI.

pub mod report;
pub mod sweep;
pub mod teams;
