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
//!
//! Fault accommodation, Problem 4.4: an agent's FDI reports its own Γ̂_i; it rebuilds its QP once on
//! (A, w_ii B Γ̂_i) with δu_i = u_i − u^*/Γ̂_i [4.2], the shifted bounds δU^f [4.4d] and the DARE terminal cost
//! of the new model, and from then on puts Γ̂_i in `Share::gamma_hat`. A neighbour reads Γ̂_j from the
//! shares it receives and redesigns the part of its prediction that depends on it: the known-input term
//! Σ_j w_ij B Γ̂_j δũ_j(k−1) and the carry-forward of j's stale state (its own QP's hessian and bounds depend
//! on Γ̂_i alone, so no re-factorisation is needed for a neighbour's change).

use super::neighbours::TeamKnowledge;
use super::{
    ErrorModel, MpcQp, NOMINAL, check_design, checked_gamma, faulty_b, feed_forward, formation_qp_faulty, solve_error,
    vehicle_matrices,
};
use crate::controller::{ControlError, ControlUnit, Controller, Decision, DesignReport, Observation, Share};
use crate::fdi::FaultEstimate;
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
    design: TeamDesign,
    /// Γ̂ of every vehicle as this agent knows it: its own from its FDI, its neighbours' from their shares.
    gammas: Vec<[f64; 3]>,
    /// How many times a neighbour's changed Γ̂ was taken into the prediction.
    neighbour_updates: usize,
}

fn own_model(design: &TeamDesign, w: &DMatrix<f64>, index: usize, gamma: &[f64; 3]) -> ErrorModel {
    let (a, b, _) = vehicle_matrices(design);
    ErrorModel { a, b: faulty_b(&b, gamma) * w[(index, index)], blocks: 1, inputs: 1 }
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
        let (_, b, _) = vehicle_matrices(design);
        let (qp, iterations) = formation_qp_faulty(design, &own_model(design, &w, index, &NOMINAL), &[NOMINAL])?;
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
            report: DesignReport { riccati_iterations: iterations, ..DesignReport::default() },
            design: design.clone(),
            gammas: vec![NOMINAL; graph.len()],
            neighbour_updates: 0,
        })
    }

    /// The Γ̂ this agent currently believes, per vehicle index.
    pub fn gamma_hat(&self) -> &[[f64; 3]] {
        &self.gammas
    }

    /// How many neighbour Γ̂ changes were taken in.
    pub fn neighbour_updates(&self) -> usize {
        self.neighbour_updates
    }

    /// The QP (its prediction carries w_ii B Γ̂_i after a redesign).
    pub fn qp(&self) -> &MpcQp {
        &self.qp
    }

    /// Takes in the neighbours' shared Γ̂_j (semi-decentralized information: own and neighbours').
    fn observe_neighbour_gammas(&mut self, received: &[crate::controller::Received]) {
        for r in received {
            let Some(g) = r.share.gamma_hat else { continue };
            let Some(j) = self.knowledge_index(r.from) else { continue };
            if j == self.index || !self.neighbours.contains(&j) {
                continue;
            }
            let Ok(g) = checked_gamma(&g) else { continue }; // a malformed share is ignored
            if self.gammas[j] != g {
                self.gammas[j] = g;
                self.knowledge.set_gamma(j, g);
                self.neighbour_updates += 1;
            }
        }
    }

    fn knowledge_index(&self, id: VehicleId) -> Option<usize> {
        self.design.graph.index_of(id)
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
        self.knowledge.observe_neighbours(k, obs.received, true, &self.neighbours);
        self.observe_neighbour_gammas(obs.received);
        let e0 = self.knowledge.formation_error(&self.w, self.index, &self.closed, k);
        // Σ_{j∈N_i} w_ij B δũ_j(k+h | k−1), h = 0 … N_p − 1 [3.24b].
        let mut d = vec![DVector::zeros(6); self.np];
        for &j in &self.neighbours {
            let wij = self.w[(self.index, j)];
            let bj = faulty_b(&self.b, &self.gammas[j]);
            for (h, u) in self.knowledge.plan_from(j, k, self.np).into_iter().enumerate() {
                d[h] += &bj * DVector::from_column_slice(u.as_slice()) * wij;
            }
        }
        let e0 = DVector::from_column_slice(e0.as_slice());
        let sol = self.qp.solve(&e0, &d).map_err(|e| solve_error(k, e))?;
        let plan: Vec<Input> = sol.sequence.iter().map(|v| Input::new(v[0], v[1], v[2])).collect();
        let own_gamma = self.gammas[self.index];
        let u = feed_forward(self.knowledge.u_star(), &own_gamma) + plan.first().copied().unwrap_or_default();
        let state = self.knowledge.state_estimate(self.index, k);
        let share = Share {
            state: Some(state.into()),
            plan: plan.iter().map(|u| [u[0], u[1], u[2]]).collect(),
            gamma_hat: (own_gamma != NOMINAL).then_some(own_gamma),
            ..Share::default()
        };
        self.knowledge.observe_plan(self.index, k, plan);
        Ok(Decision { commands: vec![(self.id, u)], share: Some(share), fallback: sol.fallback })
    }

    fn design_report(&self) -> DesignReport {
        self.report.clone()
    }

    fn on_fault_estimate(&mut self, estimate: &FaultEstimate) -> Result<(), ControlError> {
        if estimate.vehicle != self.id {
            return Ok(()); // neighbours' Γ̂ arrive through their shares
        }
        let g = checked_gamma(&estimate.gamma_hat)?;
        if self.gammas[self.index] == g {
            return Ok(());
        }
        let model = own_model(&self.design, &self.w, self.index, &g);
        let (qp, iterations) = formation_qp_faulty(&self.design, &model, &[g])?;
        self.qp = qp;
        self.gammas[self.index] = g;
        self.knowledge.set_gamma(self.index, g);
        self.report.riccati_iterations += iterations;
        self.report.redesigns += 1;
        self.report.redesign_iterations += iterations;
        Ok(())
    }
}
