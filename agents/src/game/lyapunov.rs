//! The discrete Lyapunov equation X = A_clᵀ X A_cl + S and the infinite-horizon cost of fixed strategies.
//!
//! For fixed linear strategies δu_j = −K_j x the closed loop is x(k+1) = A_cl x(k), A_cl = A − Σ_j B_j K_j, and
//! player i's cost [2.41] from x(0) is x(0)ᵀ P_i x(0) with P_i = A_clᵀ P_i A_cl + Q_i + K_iᵀ R_i K_i — the
//! coupled ARE [2.49] read with the gains held fixed. Solved by doubling: X_{k+1} = X_k + A_kᵀ X_k A_k,
//! A_{k+1} = A_k², which sums the series Σ (A_clᵀ)^t S A_cl^t in log₂ of its length.

use super::error::GameError;
use crate::riccati::spectral_radius;
use nalgebra::DMatrix;

/// Solves X = Aᵀ X A + S for a Schur-stable A (doubling, at most 64 squarings).
pub fn dlyap(a: &DMatrix<f64>, s: &DMatrix<f64>) -> Result<DMatrix<f64>, GameError> {
    let rho = spectral_radius(a);
    if rho >= 1.0 || rho.is_nan() {
        return Err(GameError::NotStabilising(rho));
    }
    let mut x = s.clone();
    let mut ak = a.clone();
    for _ in 0..64 {
        let dx = ak.transpose() * &x * &ak;
        let change = dx.abs().max();
        x += dx;
        if change <= 1e-15 * x.abs().max().max(f64::MIN_POSITIVE) {
            break;
        }
        ak = &ak * &ak;
    }
    Ok((&x + x.transpose()) * 0.5)
}

/// Every player's expected cost tr(P_i) of fixed strategies, in one Lyapunov solve: P_i = Σ_t (A_clᵀ)^t S_i
/// A_cl^t, so tr(P_i) = tr(S_i Y) with Y = Σ_t A_cl^t (A_clᵀ)^t, the solution of the dual equation
/// Y = A_cl Y A_clᵀ + I. `s` gives each S_i as (Q_i, R_i, K_i): tr(S_i Y) = Σ (Q_i ∘ Y) + tr(R_i K_i Y K_iᵀ).
pub fn expected_costs(
    a_cl: &DMatrix<f64>,
    s: &[(&DMatrix<f64>, &DMatrix<f64>, &DMatrix<f64>)],
) -> Result<Vec<f64>, GameError> {
    let y = dlyap(&a_cl.transpose(), &DMatrix::identity(a_cl.nrows(), a_cl.ncols()))?;
    Ok(s.iter().map(|(q, r, k)| q.component_mul(&y).sum() + (*r * (*k * &y * k.transpose())).trace()).collect())
}

/// The expected cost E[x(0)ᵀ P x(0)] = tr(P) for x(0) with identity covariance: the scalar the bargaining of
/// Algorithm 3.1 compares (the thesis does not state which initial condition its J_i refer to).
pub fn expected_cost(p: &DMatrix<f64>) -> f64 {
    p.trace()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_geometric_series() {
        // x = a² x + s ⇒ x = s / (1 − a²).
        let a = DMatrix::from_element(1, 1, 0.9);
        let s = DMatrix::from_element(1, 1, 2.0);
        let x = dlyap(&a, &s).unwrap();
        assert!((x[(0, 0)] - 2.0 / (1.0 - 0.81)).abs() < 1e-10);
        assert!(matches!(dlyap(&DMatrix::from_element(1, 1, 1.0), &s), Err(GameError::NotStabilising(_))));
    }

    #[test]
    fn matrix_residual() {
        let a = DMatrix::from_row_slice(2, 2, &[0.5, 0.4, -0.3, 0.8]);
        let s = DMatrix::from_row_slice(2, 2, &[2.0, 0.3, 0.3, 1.0]);
        let x = dlyap(&a, &s).unwrap();
        let r = a.transpose() * &x * &a + &s - &x;
        assert!(r.abs().max() < 1e-12, "{r}");
    }
}
