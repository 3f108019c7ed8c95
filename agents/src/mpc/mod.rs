//! Model predictive formation control, chapter 3 (nominal): the centralized (Problem 3.1), semi-decentralized
//! (Problem 3.4) and decentralized (Problem 3.6) schemes, each a condensed QP solved by Clarabel.
//!
//! | module | thesis | what |
//! |---|---|---|
//! | [`params`] | Table 3.4 | `[control.mpc]`: horizons, weights, terminal mode |
//! | [`prediction`] | [2.31]–[2.33], [3.9e] | condensed prediction E = f + Γ U with inputs held after N_c |
//! | [`terminal`] | Theorem 2.1, [2.36]–[2.39] | invariant subspaces Ṽ_u, Ṽ_s, the Lyapunov terminal cost, the DARE cost |
//! | [`qp`] | [2.34]–[2.35] | the QP (cost, bounds, terminal equality or its exact-penalty form) and its Clarabel solve |
//! | [`neighbours`] | [3.21] | formation errors from own measurement and neighbour shares, stale-data policy |
//! | [`centralized`] | Problem 3.1, [3.6]–[3.9] | one QP for the whole team on the complete graph |
//! | [`semi`] | Problem 3.4, [3.23]–[3.24] | own QP; neighbours' previous plans δũ_j(k−1) enter the prediction |
//! | [`decentralized`] | Problem 3.6, [3.31]–[3.33] | own QP over the closed neighbourhood's inputs, only states exchanged |
//!
//! Every scheme predicts with the formation-error dynamics e_i(k+1) = A e_i(k) + Σ_j w_ij B δu_j(k)
//! [3.4a]/[3.22a], δu_j = u_j − u^*, and bounds δu by the saturation limits: δu ∈ [−τ_max − u^*, τ_max − u^*].

pub mod box_qp;
pub mod centralized;
pub mod decentralized;
pub mod neighbours;
pub mod params;
pub mod prediction;
pub mod qp;
pub mod semi;
pub mod terminal;

#[cfg(test)]
pub(crate) mod tests;

pub use centralized::CentralizedMpc;
pub use decentralized::DecentralizedMpc;
pub use params::{Coupling, MpcParams, QpSolverKind, TerminalMode};
pub use qp::{MpcQp, QpError, QpPath, QpPathCounts, QpSolution, QpSpec};
pub use semi::SemiDecentralizedMpc;
pub use terminal::{InvariantSplit, TerminalCost};

use crate::controller::ControlError;
use crate::design::TeamDesign;
use crate::design_error::DesignError;
use auv_plant::model;
use nalgebra::{DMatrix, DVector};

/// The vehicle model (A, B) and output matrix C as dynamic matrices.
pub(crate) fn vehicle_matrices(design: &TeamDesign) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let a = DMatrix::from_column_slice(6, 6, design.model.a.as_slice());
    let b = DMatrix::from_column_slice(6, 3, design.model.b.as_slice());
    let c = model::output_matrix();
    (a, b, DMatrix::from_column_slice(3, 6, c.as_slice()))
}

/// Input-error bounds from the saturation limits: δu ∈ [−τ_max − u^*, τ_max − u^*] (per vehicle, 3 entries).
pub(crate) fn input_error_bounds(design: &TeamDesign) -> (DVector<f64>, DVector<f64>) {
    input_error_bounds_faulty(design, &NOMINAL)
}

/// Γ = 1: the fault-free effectiveness.
pub(crate) const NOMINAL: [f64; 3] = [1.0; 3];

/// The shifted input-error bounds of a vehicle believed to have effectiveness Γ̂ ([4.4d], δU^f): with
/// u = u^*/Γ̂ + δu [4.2] and |u| ≤ τ_max, δu ∈ [−τ_max − u^*/Γ̂, τ_max − u^*/Γ̂] (per axis; Γ̂ = 1 gives the
/// nominal bounds).
pub(crate) fn input_error_bounds_faulty(design: &TeamDesign, gamma_hat: &[f64; 3]) -> (DVector<f64>, DVector<f64>) {
    let t = &design.vehicle.tau_max;
    let u = feed_forward(design.u_star, gamma_hat);
    let lb = DVector::from_fn(3, |i, _| -t[i] - u[i]);
    let ub = DVector::from_fn(3, |i, _| t[i] - u[i]);
    (lb, ub)
}

pub(crate) use crate::effectiveness::{faulty_b, feed_forward};

/// A validated FDI estimate: every Γ̂ finite and in [GAMMA_MIN, 1] (within rounding), else a design error.
pub(crate) fn checked_gamma(gamma_hat: &[f64; 3]) -> Result<[f64; 3], ControlError> {
    if gamma_hat.iter().all(|g| g.is_finite() && *g >= crate::fdi::GAMMA_MIN - 1e-12 && *g <= 1.0 + 1e-12) {
        Ok(*gamma_hat)
    } else {
        Err(ControlError::Design(DesignError::EstimateOutOfRange { gamma: *gamma_hat, min: crate::fdi::GAMMA_MIN }))
    }
}

/// Block-diagonal I_n ⊗ M.
pub(crate) fn kron_eye(n: usize, m: &DMatrix<f64>) -> DMatrix<f64> {
    let (r, c) = m.shape();
    let mut out = DMatrix::zeros(n * r, n * c);
    for i in 0..n {
        out.view_mut((i * r, i * c), (r, c)).copy_from(m);
    }
    out
}

/// Validates the MPC parameters and the design's u^*/bounds, mapping to a design error.
pub(crate) fn check_design(design: &TeamDesign) -> Result<(), ControlError> {
    design.control.mpc.validate().map_err(|e| ControlError::Design(DesignError::InvalidParameters(e)))?;
    let (lb, ub) = input_error_bounds(design);
    if lb.iter().zip(ub.iter()).any(|(l, u)| !(l.is_finite() && u.is_finite() && l < u)) {
        return Err(ControlError::Design(DesignError::FeedForwardSaturated {
            u_star: [design.u_star[0], design.u_star[1], design.u_star[2]],
            tau_max: design.vehicle.tau_max,
        }));
    }
    Ok(())
}

/// The error model a scheme predicts with: e(k+1) = A e(k) + B v(k) (+ known terms), with `blocks`
/// vehicle error blocks in e and `inputs` vehicle input blocks in v.
pub(crate) struct ErrorModel {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub blocks: usize,
    pub inputs: usize,
    /// Where Ā = I ⊗ A₁ and B̄ = W ⊗ B₁ (the centralized team while every Γ̂ is the same): (W, A₁, B₁), so
    /// that the DARE terminal cost separates ([`terminal::TerminalCost::dare_kron`]).
    pub kron: Option<(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>)>,
}

/// Builds a scheme's QP from its error model and `[control.mpc]`: Q̄ = I ⊗ CᵀQC, R̄ = I ⊗ R, the bounds and
/// the configured terminal handling, for a model whose input blocks belong to vehicles with believed effectiveness
/// `gammas[c]` (chapter 4, Problems 4.1/4.4/4.6): `model.b` must already carry B·diag(Γ̂) (the caller builds
/// it with [`faulty_b`]), the bounds of block c are the shifted δU^f of [4.4d], and the terminal
/// ingredients are recomputed for the model handed in (the DARE cost of (A, BΓ̂); Theorem 2.1's Ṽ_u, Π
/// depend on A alone and are unchanged by the fault).
pub(crate) fn formation_qp_faulty(
    design: &TeamDesign,
    model: &ErrorModel,
    gammas: &[[f64; 3]],
) -> Result<(MpcQp, usize), ControlError> {
    if gammas.len() != model.inputs {
        return Err(ControlError::Design(DesignError::EstimateCount {
            got: gammas.len(),
            expected: model.inputs,
            per: "input blocks",
        }));
    }
    let p = &design.control.mpc;
    let (a1, _, c) = vehicle_matrices(design);
    let w = p.weights();
    let q1 = c.transpose() * DMatrix::from_diagonal(&DVector::from_column_slice(&w.q)) * &c;
    let q_state = kron_eye(model.blocks, &q1);
    let r = kron_eye(model.inputs, &w.r_matrix());
    let mut lb = DVector::zeros(3 * model.inputs);
    let mut ub = DVector::zeros(3 * model.inputs);
    for (c, g) in gammas.iter().enumerate() {
        let (l, u) = input_error_bounds_faulty(design, g);
        if l.iter().zip(u.iter()).any(|(l, u)| !(l.is_finite() && u.is_finite() && l < u)) {
            return Err(ControlError::Design(DesignError::FaultyFeedForwardSaturated {
                gamma: *g,
                tau_max: design.vehicle.tau_max,
            }));
        }
        lb.rows_mut(3 * c, 3).copy_from(&l);
        ub.rows_mut(3 * c, 3).copy_from(&u);
    }
    let terminal = match p.terminal {
        TerminalMode::Equality | TerminalMode::Soft => TerminalCost::theorem_2_1(&a1, &q1, model.blocks, true),
        TerminalMode::CostOnly => TerminalCost::theorem_2_1(&a1, &q1, model.blocks, false),
        TerminalMode::Dare => match &model.kron {
            Some((wk, a1, b1)) => TerminalCost::dare_kron((a1, b1), &q1, &w.r_matrix(), wk).and_then(|t| match t {
                Some(t) => Ok(t),
                None => TerminalCost::dare(&model.a, &model.b, &q_state, &r),
            }),
            None => TerminalCost::dare(&model.a, &model.b, &q_state, &r),
        },
    }
    .map_err(|source| ControlError::Design(DesignError::Terminal { mode: p.terminal.name(), source }))?;
    let iterations = terminal.riccati_iterations;
    let pred = prediction::Prediction::new(&model.a, &model.b, p.np, p.nc);
    let qp = MpcQp::new(QpSpec {
        pred,
        q_state: &q_state,
        r: &r,
        terminal,
        lb: &lb,
        ub: &ub,
        mode: p.terminal,
        soft_penalty: p.soft_penalty,
        solver: p.solver,
    })
    .map_err(|e| ControlError::Design(DesignError::QpSetup(e)))?;
    Ok((qp, iterations))
}

/// Maps a QP failure at step k.
pub(crate) fn solve_error(step: u64, e: QpError) -> ControlError {
    ControlError::Solve { step, reason: e.to_string() }
}
