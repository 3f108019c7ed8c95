//! Centralized MPC, Problem 3.1: one QP for the whole team over the complete graph.
//!
//! E(k+1) = Ā E(k) + B̄ δU(k), Ā = I_N ⊗ A, B̄ = W ⊗ B, Z = (I_N ⊗ C) E [3.6]; the cost [3.9a] sums every
//! agent's output and input penalties [3.8]; bounds [3.9d], held inputs [3.9e], terminal [3.9f] per
//! `[control.mpc].terminal`. The central unit measures every vehicle and commands every vehicle.
//!
//! Fault accommodation, Problem 4.1: the central unit hears every FDI report. When Γ̂_j arrives it rebuilds
//! the QP once on B̄^f = [w_ij B Γ̂_j] (every Γ̂ it knows), with the input errors δu_j = u_j − u^*/Γ̂_j [4.2],
//! their shifted bounds δU^f [4.4d] and the terminal cost of the new model, and commands u_j = u^*/Γ̂_j + δu_j.

use super::neighbours::TeamKnowledge;
use super::{
    ErrorModel, MpcQp, NOMINAL, check_design, checked_gamma, faulty_b, feed_forward, formation_qp_faulty, kron_eye,
    solve_error, vehicle_matrices,
};
use crate::controller::{ControlError, ControlUnit, Controller, Decision, Observation};
use crate::design::TeamDesign;
use crate::design_error::DesignError;
use crate::fdi::FaultEstimate;
use crate::graph::{FormationGraph, Topology};
use crate::stats::UnitStats;
use auv_plant::Input;
use nalgebra::{DMatrix, DVector};

/// The central unit of Problem 3.1.
#[derive(Debug)]
pub struct CentralizedMpc {
    graph: FormationGraph,
    w: DMatrix<f64>,
    knowledge: TeamKnowledge,
    qp: MpcQp,
    report: UnitStats,
    design: TeamDesign,
    /// Γ̂_j of every vehicle (1 until its FDI report arrives).
    gammas: Vec<[f64; 3]>,
}

/// The team error model of Problem 3.1 / 4.1: Ā = I ⊗ A, B̄ = [w_ij B Γ̂_j].
fn team_model(design: &TeamDesign, w: &DMatrix<f64>, gammas: &[[f64; 3]]) -> ErrorModel {
    let n = gammas.len();
    let (a, b, _) = vehicle_matrices(design);
    let mut bbar = DMatrix::zeros(6 * n, 3 * n);
    for (j, g) in gammas.iter().enumerate() {
        let bj = faulty_b(&b, g);
        for i in 0..n {
            if w[(i, j)] != 0.0 {
                bbar.view_mut((6 * i, 3 * j), (6, 3)).copy_from(&(&bj * w[(i, j)]));
            }
        }
    }
    // Every vehicle's Γ̂ the same: B̄ = W ⊗ (B Γ̂), and the terminal DARE separates.
    let kron = gammas.iter().all(|g| g == &gammas[0]).then(|| (w.clone(), a.clone(), faulty_b(&b, &gammas[0])));
    ErrorModel { a: kron_eye(n, &a), b: bbar, blocks: n, inputs: n, kron }
}

impl CentralizedMpc {
    /// Designs the central unit over the complete graph of the design's team and leader gains.
    pub fn new(design: &TeamDesign) -> Result<Self, ControlError> {
        check_design(design)?;
        let graph = design
            .graph
            .with_topology(&Topology::Complete)
            .map_err(|e| ControlError::Design(DesignError::CompleteGraph(e)))?;
        let n = graph.len();
        let w = graph.w();
        let gammas = vec![NOMINAL; n];
        let (qp, iterations) = formation_qp_faulty(design, &team_model(design, &w, &gammas), &gammas)?;
        let knowledge = TeamKnowledge::new(
            &graph,
            design.model.clone(),
            design.formation.clone(),
            crate::leader::LeaderTrack::for_unit(design, None),
        )
        .with_closed_loop(crate::lqr::design_gain(design, &[1.0; 3])?.0);
        Ok(Self {
            graph,
            w,
            knowledge,
            qp,
            report: UnitStats { riccati_iterations: iterations as u64, ..UnitStats::default() },
            design: design.clone(),
            gammas,
        })
    }

    /// The Γ̂ the unit currently designs with, per vehicle index.
    pub fn gamma_hat(&self) -> &[[f64; 3]] {
        &self.gammas
    }

    /// The QP (its prediction carries B̄^f after a redesign).
    pub fn qp(&self) -> &MpcQp {
        &self.qp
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
        sol.count_in(&mut self.report);
        let u_star = self.knowledge.u_star();
        let mut commands = Vec::with_capacity(n);
        for (j, id) in self.graph.ids().iter().enumerate() {
            let plan: Vec<Input> =
                sol.sequence.iter().map(|v| Input::new(v[3 * j], v[3 * j + 1], v[3 * j + 2])).collect();
            let ff = feed_forward(u_star, &self.gammas[j]);
            commands.push((*id, ff + plan.first().copied().unwrap_or_default()));
            self.knowledge.observe_plan(j, k, plan);
        }
        Ok(Decision { commands, share: None, fallback: sol.fallback })
    }

    fn design_report(&self) -> UnitStats {
        self.report.clone()
    }

    fn on_fault_estimate(&mut self, estimate: &FaultEstimate) -> Result<(), ControlError> {
        let Some(j) = self.graph.index_of(estimate.vehicle) else { return Ok(()) };
        let g = checked_gamma(&estimate.gamma_hat)?;
        if self.gammas[j] == g {
            return Ok(());
        }
        let mut gammas = self.gammas.clone();
        gammas[j] = g;
        let (qp, iterations) = formation_qp_faulty(&self.design, &team_model(&self.design, &self.w, &gammas), &gammas)?;
        self.qp = qp;
        self.gammas = gammas;
        self.knowledge.set_gamma(j, g);
        self.report.riccati_iterations += iterations as u64;
        self.report.redesigns += 1;
        self.report.redesign_iterations += iterations as u64;
        Ok(())
    }
}
