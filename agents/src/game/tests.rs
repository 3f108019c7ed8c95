//! Tests of the game solvers against their defining properties (Theorem 2.2, Definitions 2.1–2.2,
//! Algorithm 3.1) and of the distributed protocol.

use super::bargaining::{alpha_hat, nash_bargaining, pareto};
use super::centralized::{self, Mode};
use super::coupled::*;
use super::exchange::{GainExchange, neighbour_delivery, run_exchange};
use super::lyapunov::expected_cost;
use super::model::{VehicleBlocks, sub_game};
use super::semi::design_exchange;
use super::*;
use crate::formation::Formation;
use crate::graph::{FormationGraph, Topology};
use crate::riccati;
use crate::scheme::{ControlConfig, TeamDesign};
use auv_plant::{Input, OperatingPoint, State, VehicleId, VehicleParams, zoh};
use nalgebra::{DMatrix, Vector3};

pub(crate) fn thesis_design(n: usize, topology: &Topology) -> TeamDesign {
    let ids: Vec<VehicleId> = (1..=n as i64).map(|i| VehicleId::new(i).unwrap()).collect();
    let graph = FormationGraph::new(&ids, topology, &vec![1.0; n]).unwrap();
    let ys = [0.0, -2.0, -4.0, 2.0, 4.0, 6.0, -6.0, 8.0, -8.0, 10.0];
    TeamDesign {
        graph,
        formation: Formation::from_offsets((0..n).map(|i| Vector3::new(0.0, ys[i % ys.len()], 0.0)).collect()),
        model: zoh(&VehicleParams::default(), &OperatingPoint::default(), 0.2),
        leader_initial: State::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0),
        u_star: Input::new(170.0, 0.0, 0.0),
        vehicle: VehicleParams::default(),
        control: ControlConfig::default(),
    }
}

fn centralized_game(n: usize, gamma: &[[f64; 3]]) -> LqGame {
    let d = thesis_design(n, &Topology::Complete);
    let blocks = VehicleBlocks::new(&d.model, &d.control.game);
    sub_game(&blocks, &d.graph.w(), &(0..n).collect::<Vec<_>>(), gamma)
}

fn m1(v: f64) -> DMatrix<f64> {
    DMatrix::from_element(1, 1, v)
}

#[test]
fn explore() {
    let g = centralized_game(5, &[[1.0; 3]; 5]);
    let t = std::time::Instant::now();
    let s = solve_nash(&g, &SolverOptions::default()).unwrap();
    eprintln!(
        "nash iters {} rho {} {:?} res {:?}",
        s.iterations,
        s.spectral_radius,
        t.elapsed(),
        g.residuals(&s.k, &s.p)
    );
    let ex = design_exchange(&thesis_design(5, &Topology::Ring)).unwrap();
    eprintln!("exchange {:?} rho {}", ex.stats, ex.spectral_radius);
    let d = thesis_design(5, &Topology::Ring);
    let l = super::decentralized::local_game(&d, 0, [1.0; 3]).unwrap();
    eprintln!("dec iters {} rho {}", l.iterations, l.spectral_radius);
    let mut gam = [[1.0; 3]; 5];
    gam[1] = [0.6, 1.0, 1.0];
    let dc = thesis_design(5, &Topology::Complete);
    let c = centralized::design(&dc, Mode::Cooperative, &gam).unwrap();
    eprintln!(
        "coop alpha {:?} iters {} rho {}",
        c.bargain.as_ref().unwrap().alpha,
        c.bargain.as_ref().unwrap().iterations,
        c.spectral_radius
    );
}
