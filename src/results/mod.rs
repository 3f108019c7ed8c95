//! What a run leaves behind: [`output`] (`results/<run>/`: metrics.json, trajectories.csv, report.md and the
//! stdout table), [`plots`] (the figure set as SVG), [`thesis`] (the thesis's published numbers, Tables
//! 3.6–3.9 and 4.1–4.16, beside ours) and [`atomic`] (writes that never leave a half-written file). Imports
//! the lockstep core only: neither the runtime nor the experiments.

pub mod atomic;
pub mod output;
pub mod plots;
pub mod thesis;
