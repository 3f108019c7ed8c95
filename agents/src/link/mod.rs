#![doc = include_str!("README.md")]

mod channel;
pub(crate) mod check;
pub mod compact;
pub mod frame;
mod gilbert;
pub mod physics;
pub mod profile;
pub mod rng;
mod share_period;
mod stats;
mod tdma;
#[cfg(test)]
mod tests;

pub use channel::{AcousticChannel, Delivery, SendError};
pub use gilbert::GilbertChain;
pub use profile::{
    Airtime, AirtimeEntry, CollisionModel, GilbertElliott, LinkOverride, LinkParams, LinkProfile, LossConfig, Outage,
    ProfileError, Propagation, QueueConfig, QueuePolicy, SharePeriod, Tdma,
};
pub use stats::{DropCounts, DropReason, Dropped, LinkStats, NodeStats, Signal};

/// A time the channel cannot accept.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum TimeError {
    /// NaN or infinite.
    #[error("time {0} is not a finite number of seconds")]
    NotFinite(f64),
    /// Before what the channel has already processed (or before the sender's previous offer).
    #[error("time {t} s is before {horizon} s, which the channel has already processed: times must not go back")]
    Reversed {
        /// The time given.
        t: f64,
        /// The earliest acceptable time.
        horizon: f64,
    },
}
