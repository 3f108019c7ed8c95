//! Why a run could not produce results ([`RunError`]), below the runner and the vessel side that return it.

use auv_plant::PlantError;
use auv_plant::metrics::MetricsError;

/// Why a run could not produce results.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The plant rejected its configuration.
    #[error(transparent)]
    Plant(#[from] PlantError),
    /// The scheme's design failed.
    #[error("{0}")]
    Control(#[from] auv_agents::ControlError),
    /// Metrics could not be computed.
    #[error(transparent)]
    Metrics(#[from] MetricsError),
    /// The acoustic links could not be built.
    #[error("links: {0}")]
    Link(#[from] crate::link_error::LinkError),
}
