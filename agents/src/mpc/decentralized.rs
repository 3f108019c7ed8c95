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
//!
//! Fault accommodation, Problem 4.6: only the agent's own FDI report is used (nothing but states is
//! exchanged, so the neighbours' Γ̂ stay unknown and are taken as 1). When Γ̂_i arrives the agent rebuilds
//! its QP once with the own input column B_ii Γ̂_i in every block row, δu_i = u_i − u^*/Γ̂_i [4.2], its
//! shifted bounds δU^f [4.4d] and the DARE terminal cost of the new stacked model.

use super::neighbours::TeamKnowledge;
use super::{
    ErrorModel, MpcQp, NOMINAL, check_design, checked_gamma, faulty_b, feed_forward, formation_qp_faulty, kron_eye,
    solve_error, vehicle_matrices,
};
use crate::controller::{ControlError, ControlUnit, Controller, Decision, Observation, Share};
use crate::design::TeamDesign;
use crate::design_error::DesignError;
use crate::fdi::FaultEstimate;
use crate::stats::UnitStats;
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
    report: UnitStats,
    design: TeamDesign,
    /// Γ̂_i from the own FDI (1 until it reports).
    gamma_hat: [f64; 3],
}

/// The stacked model [3.31] with the own input column scaled by Γ̂_i (neighbours nominal).
fn stacked_model(design: &TeamDesign, w: &DMatrix<f64>, closed: &[usize], gamma_own: &[f64; 3]) -> ErrorModel {
    let q = closed.len();
    let (a, b, _) = vehicle_matrices(design);
    let b_own = faulty_b(&b, gamma_own);
    let mut bi = DMatrix::zeros(6 * q, 3 * q);
    for (r, &j) in closed.iter().enumerate() {
        for (c, &n) in closed.iter().enumerate() {
            if w[(j, n)] != 0.0 {
                let bn = if c == 0 { &b_own } else { &b };
                bi.view_mut((6 * r, 3 * c), (6, 3)).copy_from(&(bn * w[(j, n)]));
            }
        }
    }
    ErrorModel { a: kron_eye(q, &a), b: bi, blocks: q, inputs: q, kron: None }
}

fn block_gammas(q: usize, gamma_own: &[f64; 3]) -> Vec<[f64; 3]> {
    (0..q).map(|c| if c == 0 { *gamma_own } else { NOMINAL }).collect()
}

impl DecentralizedMpc {
    /// Designs agent `index` of the design's graph.
    pub fn new(design: &TeamDesign, index: usize) -> Result<Self, ControlError> {
        check_design(design)?;
        let graph = &design.graph;
        let id = *graph
            .ids()
            .get(index)
            .ok_or_else(|| ControlError::Design(DesignError::AgentIndex { index, team: graph.len() }))?;
        let w = graph.w();
        let closed = graph.closed_neighbourhood(index);
        if closed.first() != Some(&index) {
            return Err(ControlError::Design(DesignError::Neighbourhood { index }));
        }
        let q = closed.len();
        let enter = closed.iter().map(|&j| closed.iter().copied().filter(|&n| w[(j, n)] != 0.0).collect()).collect();
        let model = stacked_model(design, &w, &closed, &NOMINAL);
        let (qp, iterations) = formation_qp_faulty(design, &model, &block_gammas(q, &NOMINAL))?;
        let knowledge = TeamKnowledge::new(
            graph,
            design.model.clone(),
            design.formation.clone(),
            crate::leader::LeaderTrack::for_unit(design, Some(index)),
        )
        .with_closed_loop(crate::lqr::design_gain(design, &[1.0; 3])?.0);
        Ok(Self {
            id,
            index,
            closed,
            enter,
            w,
            knowledge,
            qp,
            report: UnitStats { riccati_iterations: iterations as u64, ..UnitStats::default() },
            design: design.clone(),
            gamma_hat: NOMINAL,
        })
    }

    /// The own Γ̂ the agent designs with.
    pub fn gamma_hat(&self) -> [f64; 3] {
        self.gamma_hat
    }

    /// The QP.
    pub fn qp(&self) -> &MpcQp {
        &self.qp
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
        self.knowledge.observe_step(obs, (self.id, self.index), false, &self.closed[1..])?;
        let q = self.closed.len();
        let mut e0 = DVector::zeros(6 * q);
        for (r, &j) in self.closed.iter().enumerate() {
            let e = self.knowledge.formation_error(&self.w, j, &self.enter[r], k);
            e0.rows_mut(6 * r, 6).copy_from(&e);
        }
        let sol = self.qp.solve(&e0, &[]).map_err(|e| solve_error(k, e))?;
        sol.count_in(&mut self.report);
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
        let share = Share { state: Some(state.into()), leader: self.knowledge.leader_share(k), ..Share::default() };
        Ok(Decision {
            commands: vec![(self.id, feed_forward(self.knowledge.u_star(), &self.gamma_hat) + own_first)],
            share: Some(share),
            fallback: sol.fallback,
        })
    }

    fn design_report(&self) -> UnitStats {
        self.report.clone()
    }

    fn on_fault_estimate(&mut self, estimate: &FaultEstimate) -> Result<(), ControlError> {
        if estimate.vehicle != self.id {
            return Ok(()); // decentralized information: only its own FDI
        }
        let g = checked_gamma(&estimate.gamma_hat)?;
        if self.gamma_hat == g {
            return Ok(());
        }
        let model = stacked_model(&self.design, &self.w, &self.closed, &g);
        let (qp, iterations) = formation_qp_faulty(&self.design, &model, &block_gammas(self.closed.len(), &g))?;
        self.qp = qp;
        self.gamma_hat = g;
        self.knowledge.set_gamma(self.index, g);
        self.report.riccati_iterations += iterations as u64;
        self.report.redesigns += 1;
        self.report.redesign_iterations += iterations as u64;
        Ok(())
    }
}
