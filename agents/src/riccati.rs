//! Discrete algebraic Riccati equation
//!
//! ```text
//! P = AᵀPA − AᵀPB (R + BᵀPB)⁻¹ BᵀPA + Q,   K = (R + BᵀPB)⁻¹ BᵀPA,   u = −K x        ([2.40]–[2.41])
//! ```
//!
//! solved by the structured doubling algorithm (SDA; Chu, Fan, Lin 2005): with G = B R⁻¹ Bᵀ,
//!
//! ```text
//! A_{k+1} = A_k (I + G_k H_k)⁻¹ A_k
//! G_{k+1} = G_k + A_k (I + G_k H_k)⁻¹ G_k A_kᵀ
//! H_{k+1} = H_k + A_kᵀ H_k (I + G_k H_k)⁻¹ A_k,      H_k → P quadratically.
//! ```
//!
//! It needs no stabilising initial gain and handles the unit-circle (integrator) modes of the at-rest
//! AUV model, provided (A, B) is stabilisable and (A, Q) detectable.

use nalgebra::DMatrix;
use serde::Serialize;

/// Why a Riccati solve failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// Matrices of incompatible sizes.
    #[error("dimension mismatch: {0}")]
    Dimensions(String),
    /// R is not positive definite.
    #[error("R is not positive definite")]
    RNotPositiveDefinite,
    /// An inverse did not exist.
    #[error("singular matrix in iteration {0}")]
    Singular(usize),
    /// No convergence within the iteration budget.
    #[error("did not converge in {iterations} iterations (relative change {change:.3e})")]
    NotConverged {
        /// Iterations run.
        iterations: usize,
        /// Last relative change.
        change: f64,
    },
    /// The result does not stabilise A − BK.
    #[error("the solution is not stabilising: spectral radius of A − BK is {0}")]
    NotStabilising(f64),
}

/// The stabilising solution.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DareSolution {
    /// P.
    pub p: DMatrix<f64>,
    /// K (u = −K x).
    pub k: DMatrix<f64>,
    /// Doubling iterations.
    pub iterations: usize,
    /// Spectral radius of A − BK.
    pub spectral_radius: f64,
}

pub use crate::spectral::spectral_radius;

/// The DARE residual ‖AᵀPA − AᵀPB(R + BᵀPB)⁻¹BᵀPA + Q − P‖_max / max(1, ‖P‖_max).
pub fn dare_residual(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>, p: &DMatrix<f64>) -> f64 {
    let s = r + b.transpose() * p * b;
    let Some(s_inv) = s.try_inverse() else {
        return f64::INFINITY;
    };
    let res = a.transpose() * p * a - a.transpose() * p * b * s_inv * b.transpose() * p * a + q - p;
    res.abs().max() / p.abs().max().max(1.0)
}

/// Solves the DARE for (A, B, Q, R) to relative tolerance `tol` in at most `max_iter` doublings.
pub fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    tol: f64,
    max_iter: usize,
) -> Result<DareSolution, SolveError> {
    let n = a.nrows();
    let m = b.ncols();
    if a.ncols() != n || b.nrows() != n || q.shape() != (n, n) || r.shape() != (m, m) {
        return Err(SolveError::Dimensions(format!(
            "A {:?}, B {:?}, Q {:?}, R {:?}",
            a.shape(),
            b.shape(),
            q.shape(),
            r.shape()
        )));
    }
    let r_chol = r.clone().cholesky().ok_or(SolveError::RNotPositiveDefinite)?;
    let id = DMatrix::<f64>::identity(n, n);
    let mut ak = a.clone();
    let mut gk = b * r_chol.solve(&b.transpose());
    let mut hk = q.clone();
    let mut change = f64::INFINITY;
    for it in 1..=max_iter {
        let w = (&id + &gk * &hk).lu();
        let w_a = w.solve(&ak).ok_or(SolveError::Singular(it))?; // (I + G H)⁻¹ A
        let w_g = w.solve(&gk).ok_or(SolveError::Singular(it))?; // (I + G H)⁻¹ G
        let h_next = &hk + ak.transpose() * &hk * &w_a;
        let g_next = &gk + &ak * &w_g * ak.transpose();
        let a_next = &ak * &w_a;
        change = (&h_next - &hk).abs().max() / h_next.abs().max().max(f64::MIN_POSITIVE);
        hk = (&h_next + h_next.transpose()) * 0.5;
        gk = (&g_next + g_next.transpose()) * 0.5;
        ak = a_next;
        if !change.is_finite() {
            break;
        }
        if change <= tol {
            let p = hk;
            let s = r + b.transpose() * &p * b;
            let k = s.cholesky().ok_or(SolveError::Singular(it))?.solve(&(b.transpose() * &p * a));
            let rho = spectral_radius(&(a - b * &k));
            if rho >= 1.0 {
                return Err(SolveError::NotStabilising(rho));
            }
            return Ok(DareSolution { p, k, iterations: it, spectral_radius: rho });
        }
    }
    Err(SolveError::NotConverged { iterations: max_iter, change })
}

#[cfg(test)]
mod tests {
    use super::*;
    use auv_plant::{OperatingPoint, VehicleParams, model, zoh};

    fn dm<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> DMatrix<f64> {
        DMatrix::from_column_slice(R, C, m.as_slice())
    }

    #[test]
    fn scalar_case_by_hand() {
        // a = 2, b = 1, q = 1, r = 1: p² − 4p − 1 = 0 ⇒ p = 2 + √5, k = 2p/(1+p).
        let (a, b, q, r) = (
            DMatrix::from_element(1, 1, 2.0),
            DMatrix::from_element(1, 1, 1.0),
            DMatrix::from_element(1, 1, 1.0),
            DMatrix::from_element(1, 1, 1.0),
        );
        let s = dare(&a, &b, &q, &r, 1e-14, 60).unwrap();
        let p = 2.0 + 5f64.sqrt();
        assert!((s.p[(0, 0)] - p).abs() < 1e-12);
        assert!((s.k[(0, 0)] - 2.0 * p / (1.0 + p)).abs() < 1e-12);
    }

    #[test]
    fn auv_models_residual_and_stability() {
        let pr = VehicleParams::default();
        let c = dm(&model::output_matrix());
        for (op, rw) in
            [(OperatingPoint::default(), 1.0), (OperatingPoint { psi: 0.0, velocity: [1.0, 0.0, 0.0] }, 10.0)]
        {
            let d = zoh(&pr, &op, 0.2);
            let (a, b) = (dm(&d.a), dm(&d.b));
            let q = c.transpose() * DMatrix::<f64>::identity(3, 3) * 1e5 * &c;
            let r = DMatrix::<f64>::identity(3, 3) * rw;
            let s = dare(&a, &b, &q, &r, 1e-13, 100).unwrap();
            assert!(dare_residual(&a, &b, &q, &r, &s.p) < 1e-9, "residual {}", dare_residual(&a, &b, &q, &r, &s.p));
            assert!(s.spectral_radius < 1.0);
            assert!((spectral_radius(&(&a - &b * &s.k)) - s.spectral_radius).abs() < 1e-12);
            // P is symmetric positive semidefinite.
            assert!((&s.p - s.p.transpose()).abs().max() < 1e-9 * s.p.abs().max());
            assert!(s.p.clone().symmetric_eigen().eigenvalues.iter().all(|x| *x > -1e-6));
            assert!(s.iterations < 40, "{} iterations", s.iterations);
        }
    }

    #[test]
    fn optimal_cost_beats_perturbed_gains() {
        // Independent check of optimality: J(K) = x0ᵀ P_K x0 from the closed-loop Lyapunov sum is minimal at K*.
        let pr = VehicleParams::default();
        let d = zoh(&pr, &OperatingPoint::default(), 0.2);
        let (a, b) = (dm(&d.a), dm(&d.b));
        let c = dm(&model::output_matrix());
        let q = c.transpose() * &c * 1e3;
        let r = DMatrix::<f64>::identity(3, 3);
        let s = dare(&a, &b, &q, &r, 1e-13, 100).unwrap();
        let cost = |k: &DMatrix<f64>| {
            let acl = &a - &b * k;
            let step = &q + k.transpose() * &r * k;
            let mut pk = DMatrix::<f64>::zeros(6, 6);
            let mut m = DMatrix::<f64>::identity(6, 6);
            for _ in 0..4000 {
                pk += m.transpose() * &step * &m;
                m = &acl * m;
            }
            pk.trace()
        };
        let best = cost(&s.k);
        assert!((best - s.p.trace()).abs() / best < 1e-6, "{best} vs {}", s.p.trace());
        for (i, j) in [(0, 0), (1, 4), (2, 5), (0, 3)] {
            for h in [1e-2, -1e-2] {
                let mut k = s.k.clone();
                k[(i, j)] += h * (1.0 + k[(i, j)].abs());
                assert!(cost(&k) >= best * (1.0 - 1e-9));
            }
        }
    }

    /// The residual against the scalar DARE written out by hand: (a²p − a²b²p²/(r + b²p) + q − p) / max(1, p).
    #[test]
    fn residual_of_a_wrong_p_is_the_scalar_formula() {
        let m = |v: f64| DMatrix::from_element(1, 1, v);
        let (a, b, q, r) = (2.0f64, 3.0, 5.0, 7.0);
        for p in [11.0, 0.5, 2.0] {
            let want = (a * a * p - a * a * b * b * p * p / (r + b * b * p) + q - p).abs() / p.max(1.0);
            let got = dare_residual(&m(a), &m(b), &m(q), &m(r), &m(p));
            assert!((got - want).abs() < 1e-12 * want.max(1.0), "p = {p}: {got} vs {want}");
            assert!(got > 1e-3);
        }
        // A 2×2 case with an off-diagonal P and a non-square B, against the equation assembled term by term.
        let a2 = DMatrix::from_row_slice(2, 2, &[1.0, 0.2, -0.1, 0.9]);
        let b2 = DMatrix::from_row_slice(2, 1, &[0.0, 0.5]);
        let q2 = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 1.0]);
        let r2 = m(0.3);
        let p2 = DMatrix::from_row_slice(2, 2, &[4.0, 1.0, 1.0, 3.0]);
        // s = r + bᵀPb = 0.3 + 0.25·3 = 1.05; bᵀPA = [0.5·(1·1 + 3·(−0.1)), 0.5·(1·0.2 + 3·0.9)] = [0.35, 1.45].
        let s = 1.05f64;
        let g = [0.35f64, 1.45];
        let apa = a2.transpose() * &p2 * &a2;
        let mut worst: f64 = 0.0;
        for i in 0..2 {
            for j in 0..2 {
                worst = worst.max((apa[(i, j)] - g[i] * g[j] / s + q2[(i, j)] - p2[(i, j)]).abs());
            }
        }
        let got = dare_residual(&a2, &b2, &q2, &r2, &p2);
        assert!((got - worst / 4.0).abs() < 1e-12, "{got} vs {}", worst / 4.0);
        // A singular R + BᵀPB has no residual.
        assert_eq!(dare_residual(&m(1.0), &m(1.0), &m(1.0), &m(-1.0), &m(1.0)), f64::INFINITY);
    }

    #[test]
    fn solution_solves_the_equation_it_claims() {
        // Two states, one input, an unstable open loop: P must satisfy the DARE, K must be (R + BᵀPB)⁻¹BᵀPA and
        // A − BK must have the reported spectral radius < 1.
        let a = DMatrix::from_row_slice(2, 2, &[1.1, 0.3, 0.0, 0.95]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.5]);
        let r = DMatrix::from_element(1, 1, 2.0);
        let s = dare(&a, &b, &q, &r, 1e-14, 100).unwrap();
        assert!(dare_residual(&a, &b, &q, &r, &s.p) < 1e-12);
        let k = (&r + b.transpose() * &s.p * &b).try_inverse().unwrap() * b.transpose() * &s.p * &a;
        assert!((&k - &s.k).abs().max() < 1e-10);
        let acl = &a - &b * &s.k;
        // Eigenvalues of a 2×2 from its trace and determinant.
        let (tr, det) = (acl.trace(), acl.determinant());
        let disc = tr * tr / 4.0 - det;
        let rho = if disc >= 0.0 { (tr / 2.0).abs() + disc.sqrt() } else { det.sqrt() };
        assert!((s.spectral_radius - rho).abs() < 1e-10 && rho < 1.0, "{} vs {rho}", s.spectral_radius);
        assert!(s.iterations >= 2);
    }

    /// The stopping test is relative: a tiny and a huge Q give P to full relative accuracy. Scalar a = ½, b = r = 1:
    /// p² + (¾ − q)p − q = 0.
    #[test]
    fn convergence_is_relative_to_the_scale_of_p() {
        let m = |v: f64| DMatrix::from_element(1, 1, v);
        for q in [1e-8f64, 1.0, 1e8] {
            // The positive root, in the form without cancellation.
            let sq = ((0.75 - q) * (0.75 - q) + 4.0 * q).sqrt();
            let want = if q < 0.75 { 2.0 * q / (sq + 0.75 - q) } else { ((q - 0.75) + sq) / 2.0 };
            let s = dare(&m(0.5), &m(1.0), &m(q), &m(1.0), 1e-13, 60).unwrap();
            assert!((s.p[(0, 0)] - want).abs() <= 1e-10 * want, "q = {q}: {} vs {want}", s.p[(0, 0)]);
        }
    }

    #[test]
    fn every_dimension_is_checked() {
        let m = |r: usize, c: usize| DMatrix::<f64>::identity(r, c);
        let ok = dare(&(m(2, 2) * 0.5), &m(2, 1), &m(2, 2), &m(1, 1), 1e-12, 50);
        assert!(ok.is_ok());
        for (a, b, q, r) in [
            (m(2, 3), m(2, 1), m(2, 2), m(1, 1)),
            (m(2, 2), m(3, 1), m(2, 2), m(1, 1)),
            (m(2, 2), m(2, 1), m(3, 3), m(1, 1)),
            (m(2, 2), m(2, 1), m(2, 3), m(1, 1)),
            (m(2, 2), m(2, 1), m(2, 2), m(2, 2)),
            (m(2, 2), m(2, 1), m(2, 2), m(1, 2)),
        ] {
            assert!(matches!(dare(&a, &b, &q, &r, 1e-12, 50), Err(SolveError::Dimensions(_))), "{a} {b} {q} {r}");
        }
        // One doubling is not enough for the scalar case.
        let s = |v: f64| DMatrix::from_element(1, 1, v);
        assert!(matches!(
            dare(&s(2.0), &s(1.0), &s(1.0), &s(1.0), 1e-14, 1),
            Err(SolveError::NotConverged { iterations: 1, .. })
        ));
    }

    #[test]
    fn failures_are_typed() {
        let a = DMatrix::from_element(1, 1, 2.0);
        let b = DMatrix::from_element(1, 1, 0.0); // unstable and uncontrollable
        let q = DMatrix::from_element(1, 1, 1.0);
        let r = DMatrix::from_element(1, 1, 1.0);
        assert!(dare(&a, &b, &q, &r, 1e-12, 50).is_err());
        assert_eq!(
            dare(&a, &DMatrix::from_element(1, 1, 1.0), &q, &DMatrix::from_element(1, 1, -1.0), 1e-12, 50),
            Err(SolveError::RNotPositiveDefinite)
        );
        assert!(matches!(dare(&a, &DMatrix::zeros(2, 1), &q, &r, 1e-12, 50), Err(SolveError::Dimensions(_))));
    }
}
