//! Centralized MPC, Problem 3.1: one QP for the whole team over the complete graph.
//!
//! E(k+1) = Ā E(k) + B̄ δU(k), Ā = I_N ⊗ A, B̄ = W ⊗ B, Z = (I_N ⊗ C) E [3.6]; the cost [3.9a] sums every
//! agent's output and input penalties [3.8]; bounds [3.9d], held inputs [3.9e], terminal [3.9f] per
//! `[control.mpc].terminal`. The central unit measures every vehicle and commands every vehicle.

use super::neighbours::TeamKnowledge;
use super::{ErrorModel, MpcQp, check_design, formation_qp, kron_eye, solve_error, vehicle_matrices};
use crate::controller::{ControlError, ControlUnit, Controller, Decision, DesignReport, Observation};
use crate::formation::VirtualLeader;
use crate::graph::{FormationGraph, Topology};
use crate::scheme::TeamDesign;
use auv_plant::Input;
use nalgebra::{DMatrix, DVector};

/// The central unit of Problem 3.1.
#[derive(Debug)]
pub struct CentralizedMpc {
    graph: FormationGraph,
    w: DMatrix<f64>,
    knowledge: TeamKnowledge,
    qp: MpcQp,
    report: DesignReport,
}

impl CentralizedMpc {
    /// Designs the central unit over the complete graph of the design's team and leader gains.
    pub fn new(design: &TeamDesign) -> Result<Self, ControlError> {
        check_design(design)?;
        let graph = design
            .graph
            .with_topology(&Topology::Complete)
            .map_err(|e| ControlError::Design(format!("complete graph: {e}")))?;
        let n = graph.len();
        let w = graph.w();
        let (a, b, _) = vehicle_matrices(design);
        let mut bbar = DMatrix::zeros(6 * n, 3 * n);
        for i in 0..n {
            for j in 0..n {
                if w[(i, j)] != 0.0 {
                    bbar.view_mut((6 * i, 3 * j), (6, 3)).copy_from(&(&b * w[(i, j)]));
                }
            }
        }
        let model = ErrorModel { a: kron_eye(n, &a), b: bbar, blocks: n, inputs: n };
        let (qp, iterations) = formation_qp(design, &model)?;
        let knowledge = TeamKnowledge::new(
            &graph,
            design.model.clone(),
            design.formation.clone(),
            VirtualLeader::new(design.model.clone(), design.leader_initial, design.u_star),
        );
        Ok(Self {
            graph,
            w,
            knowledge,
            qp,
            report: DesignReport { riccati_iterations: iterations, predicted_spectral_radius: None },
        })
    }
}

/// The one central unit.
pub fn build(design: &TeamDesign) -> Result<Vec<Box<dyn Controller>>, ControlError> {
    Ok(vec![Box::new(CentralizedMpc::new(design)?)])
}

impl Controller for CentralizedMpc {
    fn unit(&self) -> ControlUnit {
        ControlUnit::Central
    }

    fn step(&mut self, obs: &Observation<'_>) -> Result<Decision, ControlError> {
        let k = obs.step;
        let n = self.graph.len();
        self.knowledge.observe_measurements(k, obs.measurements);
        if let Some(j) = (0..n).find(|&j| !self.knowledge.has_state(j)) {
            return Err(ControlError::MissingMeasurement(self.graph.ids()[j], k));
        }
        let all: Vec<usize> = (0..n).collect();
        let mut e0 = DVector::zeros(6 * n);
        for i in 0..n {
            let e = self.knowledge.formation_error(&self.w, i, &all, k);
            e0.rows_mut(6 * i, 6).copy_from(&e);
        }
        let sol = self.qp.solve(&e0, &[]).map_err(|e| solve_error(k, e))?;
        let u_star = self.knowledge.u_star();
        let mut commands = Vec::with_capacity(n);
        for (j, id) in self.graph.ids().iter().enumerate() {
            let plan: Vec<Input> =
                sol.sequence.iter().map(|v| Input::new(v[3 * j], v[3 * j + 1], v[3 * j + 2])).collect();
            commands.push((*id, u_star + plan.first().copied().unwrap_or_default()));
            self.knowledge.observe_plan(j, k, plan);
        }
        Ok(Decision { commands, share: None, fallback: sol.fallback })
    }

    fn design_report(&self) -> DesignReport {
        self.report.clone()
    }
}
