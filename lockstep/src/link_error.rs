//! Why the acoustic links of a run cannot be built ([`LinkError`]): below the link layer and its setup,
//! which both name it.

use auv_agents::FieldError;

/// Why the links of a run cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinkError {
    /// The profile, or the team on it, is invalid (the field named).
    #[error("{0}")]
    Profile(#[from] FieldError),
    /// No built-in profile has this name and no file this path.
    #[error("unknown link profile {name:?}: use one of {known} or a path to a profile file")]
    UnknownProfile {
        /// What was asked for.
        name: String,
        /// The built-in names.
        known: String,
    },
    /// `share_period = "slot"` on a profile without TDMA.
    #[error("share period \"slot\" needs a TDMA profile and {profile} has none: give a period in seconds")]
    SlotsWithoutTdma {
        /// The profile's name.
        profile: String,
    },
    /// The vehicles' thrust limits do not fit the acoustic command frame of a centralized scheme.
    #[error(
        "vehicle.tau_max {tau_max:?} exceeds the ±{range:.0} N of the acoustic command frame: use the ideal link profile"
    )]
    CommandRange {
        /// The limits.
        tau_max: [f64; 3],
        /// What the frame carries.
        range: f64,
    },
    /// A vehicle uses the support vessel's node id.
    #[error(
        "vehicle id {id} is reserved for the support vessel on the acoustic links of a centralized scheme: renumber the vehicle"
    )]
    ReservedVesselId {
        /// The support vessel's node id.
        id: u16,
    },
}
