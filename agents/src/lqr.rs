//! Baseline: every vehicle an infinite-horizon LQR on its own tracking error δx_i = x_i − x_i^*.
//!
//! δu_i = −K δx_i, u_i = u^* + δu_i, with K from the DARE of (A, B, Cᵀ Q C, R). It ignores the graph and
//! needs no communication; it is what a user would try first and stays as a comparison row.

use crate::controller::{ControlError, ControlUnit, Controller, Decision, Observation};
use crate::design::TeamDesign;
use crate::design_error::{DesignError, RiccatiProblem};
use crate::fdi::FaultEstimate;
use crate::formation::VirtualLeader;
pub use crate::params::LqrParams;
use crate::riccati;
use crate::stats::UnitStats;
use auv_plant::{Input, VehicleId, model};
use nalgebra::{DMatrix, Matrix3x6};

/// The LQR gain of one vehicle: K = (R + BᵀPB)⁻¹BᵀPA, with B replaced by BΓ̂ after a fault estimate.
pub fn design_gain(
    design: &TeamDesign,
    gamma_hat: &[f64; 3],
) -> Result<(Matrix3x6<f64>, riccati::DareSolution), ControlError> {
    let a = DMatrix::from_column_slice(6, 6, design.model.a.as_slice());
    let b = crate::effectiveness::faulty_b(&DMatrix::from_column_slice(6, 3, design.model.b.as_slice()), gamma_hat);
    let c = model::output_matrix();
    let q = c.transpose() * design.control.lqr.weights.q_matrix() * c;
    let q = DMatrix::from_column_slice(6, 6, q.as_slice());
    let r = design.control.lqr.weights.r_matrix();
    let sol = riccati::dare(&a, &b, &q, &r, 1e-12, 200)
        .map_err(|source| ControlError::Design(DesignError::Riccati { problem: RiccatiProblem::Lqr, source }))?;
    let k = Matrix3x6::from_column_slice(sol.k.as_slice());
    Ok((k, sol))
}

/// The own-FDI redesign both LQR agents share: when `estimate` is of vehicle `id`, K is recomputed on BΓ̂,
/// Γ̂ is recorded and the report counts the redesign; an estimate of another vehicle is ignored
/// (decentralized information: only its own FDI).
pub(crate) fn redesign_own(
    design: &TeamDesign,
    id: VehicleId,
    estimate: &FaultEstimate,
    k: &mut Matrix3x6<f64>,
    gamma_hat: &mut [f64; 3],
    report: &mut UnitStats,
) -> Result<(), ControlError> {
    if estimate.vehicle != id {
        return Ok(());
    }
    let (new_k, sol) = design_gain(design, &estimate.gamma_hat)?;
    *k = new_k;
    *gamma_hat = estimate.gamma_hat;
    report.riccati_iterations += sol.iterations as u64;
    report.redesigns += 1;
    report.redesign_iterations += sol.iterations as u64;
    Ok(())
}

/// The controller of one vehicle.
#[derive(Debug, Clone)]
pub struct LqrAgent {
    id: VehicleId,
    index: usize,
    k: Matrix3x6<f64>,
    leader: VirtualLeader,
    formation: crate::formation::Formation,
    report: UnitStats,
    design: TeamDesign,
    gamma_hat: [f64; 3],
}

/// One `LqrAgent` per vehicle.
pub fn build(design: &TeamDesign) -> Result<Vec<Box<dyn Controller>>, ControlError> {
    let (k, sol) = design_gain(design, &[1.0; 3])?;
    let report = UnitStats {
        riccati_iterations: sol.iterations as u64,
        predicted_spectral_radius: Some(sol.spectral_radius),
        ..UnitStats::default()
    };
    Ok(design
        .graph
        .ids()
        .iter()
        .enumerate()
        .map(|(index, id)| {
            Box::new(LqrAgent {
                id: *id,
                index,
                k,
                leader: VirtualLeader::new(design.model.clone(), design.leader_initial, design.u_star),
                formation: design.formation.clone(),
                report: report.clone(),
                design: design.clone(),
                gamma_hat: [1.0; 3],
            }) as Box<dyn Controller>
        })
        .collect())
}

impl Controller for LqrAgent {
    fn unit(&self) -> ControlUnit {
        ControlUnit::Agent(self.id)
    }

    fn step(&mut self, obs: &Observation<'_>) -> Result<Decision, ControlError> {
        let m = obs.own(self.id)?;
        let reference = self.formation.desired(self.index, &self.leader.at(obs.step));
        let dx = crate::formation::state_error(&m.state, &reference);
        // δu = u − u^*/Γ̂ [4.2]: the feed-forward is scaled so that the degraded actuator still delivers u^*.
        let ff = crate::effectiveness::feed_forward(self.leader.u_star(), &self.gamma_hat);
        let u: Input = ff - self.k * dx;
        Ok(Decision { commands: vec![(self.id, u)], share: None, fallback: false })
    }

    fn design_report(&self) -> UnitStats {
        self.report.clone()
    }

    fn on_fault_estimate(&mut self, estimate: &FaultEstimate) -> Result<(), ControlError> {
        redesign_own(&self.design, self.id, estimate, &mut self.k, &mut self.gamma_hat, &mut self.report)
    }
}
