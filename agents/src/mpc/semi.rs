//! Semi-decentralized MPC, Problem 3.4: each agent solves its own QP over δũ_i, and its neighbours'
//! previous optimal sequences δũ_j(k−1) enter its prediction as known inputs [3.24b]:
//!
//! ```text
//! e_i(h+1|k) = A e_i(h|k) + w_ii B δu_i(h|k) + Σ_{j∈N_i} w_ij B δu_j(h|k−1)
//! ```
//!
//! The neighbour sequence is the plan j shared, shifted by its age (one step when fresh) with its last
//! element repeated; a missing plan counts as zero. Each agent broadcasts its state estimate x̂_i(k) and its
//! N_p-step plan δu_i(k … k+N_p−1) every step.

use super::neighbours::TeamKnowledge;
use super::{ErrorModel, MpcQp, check_design, formation_qp, solve_error, vehicle_matrices};
use crate::controller::{ControlError, ControlUnit, Controller, Decision, DesignReport, Observation, Share};
use crate::formation::VirtualLeader;
use crate::scheme::TeamDesign;
use auv_plant::{Input, VehicleId};
use nalgebra::{DMatrix, DVector};

/// The controller on board vehicle i.
#[derive(Debug)]
pub struct SemiDecentralizedMpc {
    id: VehicleId,
    index: usize,
    neighbours: Vec<usize>,
    closed: Vec<usize>,
    w: DMatrix<f64>,
    b: DMatrix<f64>,
    np: usize,
    knowledge: TeamKnowledge,
    qp: MpcQp,
    report: DesignReport,
}

impl SemiDecentralizedMpc {
    /// Designs agent `index` of the design's (ring) graph.
    pub fn new(design: &TeamDesign, index: usize) -> Result<Self, ControlError> {
        check_design(design)?;
        let graph = &design.graph;
        let id = *graph
            .ids()
            .get(index)
            .ok_or_else(|| ControlError::Design(format!("agent index {index} outside a team of {}", graph.len())))?;
        let w = graph.w();
        let (a, b, _) = vehicle_matrices(design);
        let model = ErrorModel { a, b: &b * w[(index, index)], blocks: 1, inputs: 1 };
        let (qp, iterations) = formation_qp(design, &model)?;
        let knowledge = TeamKnowledge::new(
            graph,
            design.model.clone(),
            design.formation.clone(),
            VirtualLeader::new(design.model.clone(), design.leader_initial, design.u_star),
        );
        Ok(Self {
            id,
            index,
            neighbours: graph.neighbours(index),
            closed: graph.closed_neighbourhood(index),
            w,
            b,
            np: design.control.mpc.np,
            knowledge,
            qp,
            report: DesignReport { riccati_iterations: iterations, predicted_spectral_radius: None },
        })
    }
}

/// One agent per vehicle.
pub fn build(design: &TeamDesign) -> Result<Vec<Box<dyn Controller>>, ControlError> {
    (0..design.graph.len())
        .map(|i| SemiDecentralizedMpc::new(design, i).map(|c| Box::new(c) as Box<dyn Controller>))
        .collect()
}

impl Controller for SemiDecentralizedMpc {
    fn unit(&self) -> ControlUnit {
        ControlUnit::Agent(self.id)
    }

    fn step(&mut self, obs: &Observation<'_>) -> Result<Decision, ControlError> {
        let k = obs.step;
        let own: Vec<_> = obs.measurements.iter().filter(|m| m.vehicle == self.id).copied().collect();
        self.knowledge.observe_measurements(k, &own);
        if !self.knowledge.has_state(self.index) {
            return Err(ControlError::MissingMeasurement(self.id, k));
        }
        self.knowledge.observe_shares(k, obs.received, true);
        let e0 = self.knowledge.formation_error(&self.w, self.index, &self.closed, k);
        // Σ_{j∈N_i} w_ij B δũ_j(k+h | k−1), h = 0 … N_p − 1 [3.24b].
        let mut d = vec![DVector::zeros(6); self.np];
        for &j in &self.neighbours {
            let wij = self.w[(self.index, j)];
            for (h, u) in self.knowledge.plan_from(j, k, self.np).into_iter().enumerate() {
                d[h] += &self.b * DVector::from_column_slice(u.as_slice()) * wij;
            }
        }
        let e0 = DVector::from_column_slice(e0.as_slice());
        let sol = self.qp.solve(&e0, &d).map_err(|e| solve_error(k, e))?;
        let plan: Vec<Input> = sol.sequence.iter().map(|v| Input::new(v[0], v[1], v[2])).collect();
        let u = self.knowledge.u_star() + plan.first().copied().unwrap_or_default();
        let state = self.knowledge.state_estimate(self.index, k);
        let share = Share {
            state: Some(state.into()),
            plan: plan.iter().map(|u| [u[0], u[1], u[2]]).collect(),
            gamma_hat: None,
            ..Share::default()
        };
        self.knowledge.observe_plan(self.index, k, plan);
        Ok(Decision { commands: vec![(self.id, u)], share: Some(share), fallback: sol.fallback })
    }

    fn design_report(&self) -> DesignReport {
        self.report.clone()
    }
}
