//! Decentralized MPC, Problem 3.6: each agent optimises its own and its closed neighbourhood's inputs on
//! the stacked error model [3.31]
//!
//! ```text
//! ē_i = [e_j]_{j∈N̄_i},   ē_i(k+1) = (I ⊗ A) ē_i(k) + Σ_{n∈N̄_i} B_in δu_n(k),   B_in = [w_jn B]_{j∈N̄_i}
//! ```
//!
//! and applies only δu_i. Only states are exchanged. As in the thesis, vehicles outside N̄_i are assumed to
//! be on their references (their δx and δu are zero in the neighbours' errors e_j), which is the scheme's
//! model error. The agent's own estimates of its neighbours' inputs carry their (one step old) shared
//! states forward to k.

use super::neighbours::TeamKnowledge;
use super::{ErrorModel, MpcQp, check_design, formation_qp, kron_eye, solve_error, vehicle_matrices};
use crate::controller::{ControlError, ControlUnit, Controller, Decision, DesignReport, Observation, Share};
use crate::formation::VirtualLeader;
use crate::scheme::TeamDesign;
use auv_plant::{Input, VehicleId};
use nalgebra::{DMatrix, DVector};

/// The controller on board vehicle i.
#[derive(Debug)]
pub struct DecentralizedMpc {
    id: VehicleId,
    index: usize,
    /// N̄_i, i first.
    closed: Vec<usize>,
    /// For each j ∈ N̄_i, the members of N̄_i that enter e_j (N̄_j ∩ N̄_i).
    enter: Vec<Vec<usize>>,
    w: DMatrix<f64>,
    knowledge: TeamKnowledge,
    qp: MpcQp,
    report: DesignReport,
}

impl DecentralizedMpc {
    /// Designs agent `index` of the design's graph.
    pub fn new(design: &TeamDesign, index: usize) -> Result<Self, ControlError> {
        check_design(design)?;
        let graph = &design.graph;
        let id = *graph
            .ids()
            .get(index)
            .ok_or_else(|| ControlError::Design(format!("agent index {index} outside a team of {}", graph.len())))?;
        let w = graph.w();
        let closed = graph.closed_neighbourhood(index);
        let q = closed.len();
        let (a, b, _) = vehicle_matrices(design);
        let mut bi = DMatrix::zeros(6 * q, 3 * q);
        for (r, &j) in closed.iter().enumerate() {
            for (c, &n) in closed.iter().enumerate() {
                if w[(j, n)] != 0.0 {
                    bi.view_mut((6 * r, 3 * c), (6, 3)).copy_from(&(&b * w[(j, n)]));
                }
            }
        }
        let enter = closed.iter().map(|&j| closed.iter().copied().filter(|&n| w[(j, n)] != 0.0).collect()).collect();
        let model = ErrorModel { a: kron_eye(q, &a), b: bi, blocks: q, inputs: q };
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
            closed,
            enter,
            w,
            knowledge,
            qp,
            report: DesignReport { riccati_iterations: iterations, predicted_spectral_radius: None },
        })
    }
}

/// One agent per vehicle.
pub fn build(design: &TeamDesign) -> Result<Vec<Box<dyn Controller>>, ControlError> {
    (0..design.graph.len())
        .map(|i| DecentralizedMpc::new(design, i).map(|c| Box::new(c) as Box<dyn Controller>))
        .collect()
}

impl Controller for DecentralizedMpc {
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
        self.knowledge.observe_shares(k, obs.received, false);
        let q = self.closed.len();
        let mut e0 = DVector::zeros(6 * q);
        for (r, &j) in self.closed.iter().enumerate() {
            let e = self.knowledge.formation_error(&self.w, j, &self.enter[r], k);
            e0.rows_mut(6 * r, 6).copy_from(&e);
        }
        let sol = self.qp.solve(&e0, &[]).map_err(|e| solve_error(k, e))?;
        let mut own_first = Input::zeros();
        for (c, &j) in self.closed.iter().enumerate() {
            let plan: Vec<Input> =
                sol.sequence.iter().map(|v| Input::new(v[3 * c], v[3 * c + 1], v[3 * c + 2])).collect();
            if j == self.index {
                own_first = plan.first().copied().unwrap_or_default();
            }
            self.knowledge.observe_plan(j, k, plan);
        }
        let state = self.knowledge.state_estimate(self.index, k);
        let share = Share { state: Some(state.into()), ..Share::default() };
        Ok(Decision {
            commands: vec![(self.id, self.knowledge.u_star() + own_first)],
            share: Some(share),
            fallback: sol.fallback,
        })
    }

    fn design_report(&self) -> DesignReport {
        self.report.clone()
    }
}
