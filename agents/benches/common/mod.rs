//! The team the game and memory benches share: n vehicles on a line 2 m apart, thesis model and weights.

use auv_agents::scheme::ControlConfig;
use auv_agents::{Formation, FormationGraph, TeamDesign, Topology};
use auv_plant::{Input, OperatingPoint, State, VehicleId, VehicleParams, zoh};
use nalgebra::Vector3;

/// n vehicles (ids 1 … n) on `topology`, every one pinned, offsets 2 m apart along y.
pub fn design(n: usize, topology: &Topology) -> TeamDesign {
    let ids: Vec<VehicleId> = (1..=n as i64).filter_map(|i| VehicleId::new(i).ok()).collect();
    let graph = FormationGraph::new(&ids, topology, &vec![1.0; n]).expect("valid graph");
    TeamDesign {
        graph,
        formation: Formation::from_offsets((0..n).map(|i| Vector3::new(0.0, 2.0 * i as f64, 0.0)).collect()),
        model: zoh(&VehicleParams::default(), &OperatingPoint::default(), 0.2),
        leader_initial: State::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0),
        leader_estimated: Vec::new(),
        u_star: Input::new(170.0, 0.0, 0.0),
        vehicle: VehicleParams::default(),
        control: ControlConfig::thesis(),
    }
}
