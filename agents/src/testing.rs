//! The test team every unit test, integration test and bench of this crate builds its [`TeamDesign`] from
//! (not part of the API: `#[doc(hidden)]`, public only so that `tests/` and `benches/` can use it).
//!
//! [`TestTeam::thesis`] is the thesis's team of chapter 3: vehicles 1 … n on a ring, every one pinned, the
//! formation y = 0, −2, −4, 2, 4 of the five (wider teams continue the line, y = 2i), the at-rest model
//! discretised at 0.2 s, the leader at the origin at 1 m/s with u^* = (170, 0, 0), and the thesis
//! formulation. Each setter replaces one of those choices:
//!
//! ```
//! use auv_agents::testing::TestTeam;
//! use auv_agents::Topology;
//! let d = TestTeam::thesis(5).topology(Topology::Complete).pinning(&[1.0, 0.0, 0.0, 0.0, 0.0]).build();
//! assert_eq!(d.graph.len(), 5);
//! ```

use crate::design::{ControlConfig, TeamDesign};
use crate::formation::Formation;
use crate::graph::{FormationGraph, Topology};
use crate::mpc::MpcParams;
use auv_plant::{Input, OperatingPoint, State, VehicleId, VehicleParams, zoh};
use nalgebra::{Vector3, Vector6};
use std::f64::consts::PI;

/// The thesis's five formation offsets along y [m] (chapter 3's scenario).
const THESIS_Y: [f64; 5] = [0.0, -2.0, -4.0, 2.0, 4.0];

/// Vehicles 1 … n.
pub fn ids(n: usize) -> Vec<VehicleId> {
    (1..=n as i64).map(|i| VehicleId::new(i).expect("1 … n are valid vehicle ids")).collect()
}

/// Table 3.2's initial states (zero velocities); wider teams repeat them.
pub fn table_3_2(n: usize) -> Vec<State> {
    let base = [
        [0.2, 0.3, PI / 15.0],
        [0.3, 0.3, PI / 20.0],
        [0.25, 0.3, PI / 15.0],
        [0.25, 0.25, PI / 20.0],
        [0.25, 0.3, PI / 20.0],
    ];
    (0..n).map(|i| Vector6::new(base[i % 5][0], base[i % 5][1], base[i % 5][2], 0.0, 0.0, 0.0)).collect()
}

/// A [`TeamDesign`] being built: the thesis's team unless a setter says otherwise.
#[derive(Debug, Clone)]
pub struct TestTeam {
    n: usize,
    topology: Topology,
    pinning: Vec<f64>,
    offsets: Vec<Vector3<f64>>,
    leader_initial: State,
    u_star: Input,
    control: ControlConfig,
}

impl TestTeam {
    /// The thesis's team of `n` vehicles (see the module docs).
    pub fn thesis(n: usize) -> Self {
        let y = |i: usize| THESIS_Y.get(i).copied().unwrap_or(2.0 * i as f64);
        Self {
            n,
            topology: Topology::Ring,
            pinning: vec![1.0; n],
            offsets: (0..n).map(|i| Vector3::new(0.0, y(i), 0.0)).collect(),
            leader_initial: State::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0),
            u_star: Input::new(170.0, 0.0, 0.0),
            control: ControlConfig::thesis(),
        }
    }

    /// The information-exchange graph (the ring by default).
    pub fn topology(mut self, topology: Topology) -> Self {
        self.topology = topology;
        self
    }

    /// The pinning gains g_i, one a vehicle (every one 1 by default).
    pub fn pinning(mut self, g: &[f64]) -> Self {
        assert_eq!(g.len(), self.n, "one pinning gain a vehicle");
        self.pinning = g.to_vec();
        self
    }

    /// The formation offsets: vehicle i's is `offset(i)`.
    pub fn offsets(mut self, offset: impl FnMut(usize) -> Vector3<f64>) -> Self {
        self.offsets = (0..self.n).map(offset).collect();
        self
    }

    /// The virtual leader's initial state and its input u^*.
    pub fn leader(mut self, initial: State, u_star: Input) -> Self {
        self.leader_initial = initial;
        self.u_star = u_star;
        self
    }

    /// The whole `[control]` section (the thesis formulation by default).
    pub fn control(mut self, control: ControlConfig) -> Self {
        self.control = control;
        self
    }

    /// The MPC parameters, the rest of `[control]` kept.
    pub fn mpc(mut self, mpc: MpcParams) -> Self {
        self.control.mpc = mpc;
        self
    }

    /// The design. Panics on a graph [`FormationGraph::new`] refuses (a test's own mistake).
    pub fn build(self) -> TeamDesign {
        let vehicle = VehicleParams::default();
        TeamDesign {
            graph: FormationGraph::new(&ids(self.n), &self.topology, &self.pinning).expect("the test team's graph"),
            formation: Formation::from_offsets(self.offsets),
            model: zoh(&vehicle, &OperatingPoint::default(), 0.2),
            leader_initial: self.leader_initial,
            leader_estimated: Vec::new(),
            u_star: self.u_star,
            vehicle,
            control: self.control,
        }
    }
}
