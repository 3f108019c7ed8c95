//! The team the game and memory benches share: n vehicles on a line 2 m apart, thesis model and weights.

use auv_agents::testing::TestTeam;
use auv_agents::{TeamDesign, Topology};
use nalgebra::Vector3;

/// n vehicles (ids 1 … n) on `topology`, every one pinned, offsets 2 m apart along y.
pub fn design(n: usize, topology: &Topology) -> TeamDesign {
    TestTeam::thesis(n).topology(topology.clone()).offsets(|i| Vector3::new(0.0, 2.0 * i as f64, 0.0)).build()
}
