//! Terminal ingredients of Theorem 2.1 [2.36]–[2.39] and the DARE alternative.
//!
//! A = [V_u V_s] blkdiag(J_u, J_s) [Ṽ_u; Ṽ_s] [2.37] splits the state space into the unstable (|λ| ≥ 1,
//! including the unit circle) and the stable invariant subspaces. nalgebra has neither an ordered Schur
//! form nor non-symmetric eigenvectors, so the right bases come from SVD null spaces of the real products
//!
//! ```text
//! V_u = null Π_{λ unstable} (A − λI),   V_s = null Π_{λ stable} (A − λI)
//! ```
//!
//! (complex pairs as the real factor A² − 2 Re λ A + |λ|² I), and [Ṽ_u; Ṽ_s] = [V_u V_s]⁻¹. The rows of
//! Ṽ_u span a left invariant subspace: Ṽ_u A = J_u Ṽ_u, which [`InvariantSplit::left_residual`] checks.
//! The terminal cost Q_N = Ṽ_sᵀ Π Ṽ_s [2.38] uses Π = V_sᵀ CᵀQC V_s + J_sᵀ Π J_s [2.39], solved by doubling.

use crate::riccati;
use nalgebra::DMatrix;

/// Why terminal ingredients could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TerminalError {
    /// The invariant subspaces are not complementary (numerically).
    #[error("the stable and unstable invariant subspaces of A are not complementary")]
    NotComplementary,
    /// The computed subspaces are not invariant.
    #[error("invariant-subspace residual {0:.3e} is too large")]
    NotInvariant(f64),
    /// The Lyapunov iteration did not converge (J_s not stable).
    #[error("Lyapunov equation [2.39] did not converge (spectral radius of J_s {0})")]
    Lyapunov(f64),
    /// The DARE terminal cost failed.
    #[error("DARE terminal cost: {0}")]
    Dare(#[from] riccati::SolveError),
}

/// The split [2.37] of a square matrix A into unstable and stable parts.
#[derive(Debug, Clone)]
pub struct InvariantSplit {
    /// V_u (n × r).
    pub vu: DMatrix<f64>,
    /// V_s (n × (n − r)).
    pub vs: DMatrix<f64>,
    /// Ṽ_u (r × n).
    pub vtu: DMatrix<f64>,
    /// Ṽ_s ((n − r) × n).
    pub vts: DMatrix<f64>,
    /// J_u = Ṽ_u A V_u.
    pub ju: DMatrix<f64>,
    /// J_s = Ṽ_s A V_s.
    pub js: DMatrix<f64>,
    a: DMatrix<f64>,
}

/// An orthonormal basis (n × dim) of the `dim` right singular vectors of `m` with the smallest singular values.
fn null_space(m: &DMatrix<f64>, dim: usize) -> Option<DMatrix<f64>> {
    let n = m.ncols();
    let svd = m.clone().svd(false, true);
    let vt = svd.v_t?;
    let mut idx: Vec<usize> = (0..svd.singular_values.len()).collect();
    idx.sort_by(|&i, &j| svd.singular_values[i].total_cmp(&svd.singular_values[j]));
    if vt.nrows() < n || idx.len() < dim {
        return None;
    }
    let mut out = DMatrix::zeros(n, dim);
    for (c, &i) in idx.iter().take(dim).enumerate() {
        out.set_column(c, &vt.row(i).transpose());
    }
    Some(out)
}

/// Π (A − λI) over the eigenvalues selected by `take`, real factors only.
fn eigen_product(a: &DMatrix<f64>, eig: &[(f64, f64)], take: impl Fn(f64) -> bool) -> (DMatrix<f64>, usize) {
    let n = a.nrows();
    let id = DMatrix::<f64>::identity(n, n);
    let a2 = a * a;
    let mut p = id.clone();
    let mut count = 0;
    for &(re, im) in eig {
        let modulus = re.hypot(im);
        if !take(modulus) {
            continue;
        }
        count += 1;
        if im.abs() <= 1e-9 * modulus.max(1.0) {
            p = (a - &id * re) * p;
        } else if im > 0.0 {
            p = (&a2 - a * (2.0 * re) + &id * (modulus * modulus)) * p;
        }
    }
    (p, count)
}

impl InvariantSplit {
    /// Splits A; eigenvalues with |λ| > 1 − `unit_tol` count as unstable (the unit circle included).
    pub fn new(a: &DMatrix<f64>, unit_tol: f64) -> Result<Self, TerminalError> {
        let n = a.nrows();
        let eig: Vec<(f64, f64)> = a.complex_eigenvalues().iter().map(|z| (z.re, z.im)).collect();
        let threshold = 1.0 - unit_tol;
        let (pu, r) = eigen_product(a, &eig, |m| m > threshold);
        let (ps, s) = eigen_product(a, &eig, |m| m <= threshold);
        debug_assert_eq!(r + s, n);
        let vu =
            if r == 0 { DMatrix::zeros(n, 0) } else { null_space(&pu, r).ok_or(TerminalError::NotComplementary)? };
        let vs =
            if s == 0 { DMatrix::zeros(n, 0) } else { null_space(&ps, s).ok_or(TerminalError::NotComplementary)? };
        let mut t = DMatrix::zeros(n, n);
        t.columns_mut(0, r).copy_from(&vu);
        t.columns_mut(r, s).copy_from(&vs);
        let ti = t.try_inverse().ok_or(TerminalError::NotComplementary)?;
        if !ti.iter().all(|v| v.is_finite()) || ti.abs().max() > 1e8 {
            return Err(TerminalError::NotComplementary);
        }
        let vtu = ti.rows(0, r).into_owned();
        let vts = ti.rows(r, s).into_owned();
        let ju = &vtu * a * &vu;
        let js = &vts * a * &vs;
        let split = Self { vu, vs, vtu, vts, ju, js, a: a.clone() };
        let res = split.left_residual().max(split.right_residual());
        if res.is_nan() || res >= 1e-6 {
            return Err(TerminalError::NotInvariant(res));
        }
        Ok(split)
    }

    /// Number r of unstable (unit-circle included) modes.
    pub fn unstable_count(&self) -> usize {
        self.vu.ncols()
    }

    /// Left invariance ‖Ṽ_u A − J_u Ṽ_u‖ and ‖Ṽ_s A − J_s Ṽ_s‖ (max-norm), relative to max(1, ‖A‖).
    pub fn left_residual(&self) -> f64 {
        let scale = self.a.abs().max().max(1.0);
        let ru = (&self.vtu * &self.a - &self.ju * &self.vtu).abs().max();
        let rs = (&self.vts * &self.a - &self.js * &self.vts).abs().max();
        ru.max(rs) / scale
    }

    /// Right invariance ‖A V_u − V_u J_u‖, ‖A V_s − V_s J_s‖, relative.
    pub fn right_residual(&self) -> f64 {
        let scale = self.a.abs().max().max(1.0);
        let ru = (&self.a * &self.vu - &self.vu * &self.ju).abs().max();
        let rs = (&self.a * &self.vs - &self.vs * &self.js).abs().max();
        ru.max(rs) / scale
    }

    /// Q_N = Ṽ_sᵀ Π Ṽ_s [2.38] with Π = V_sᵀ Q V_s + J_sᵀ Π J_s [2.39] for the state weight Q (= CᵀQC).
    pub fn lyapunov_terminal_cost(&self, q_state: &DMatrix<f64>) -> Result<DMatrix<f64>, TerminalError> {
        let s = self.vs.ncols();
        if s == 0 {
            return Ok(DMatrix::zeros(self.a.nrows(), self.a.nrows()));
        }
        let rho = riccati::spectral_radius(&self.js);
        if rho.is_nan() || rho >= 1.0 {
            return Err(TerminalError::Lyapunov(rho));
        }
        // Doubling: Π_{k+1} = Π_k + A_kᵀ Π_k A_k, A_{k+1} = A_k², Π_0 = M.
        let mut pi = self.vs.transpose() * q_state * &self.vs;
        let mut ak = self.js.clone();
        for _ in 0..64 {
            let next = &pi + ak.transpose() * &pi * &ak;
            ak = &ak * &ak;
            let change = (&next - &pi).abs().max() / next.abs().max().max(f64::MIN_POSITIVE);
            pi = next;
            if change < 1e-15 || ak.abs().max() < 1e-300 {
                break;
            }
        }
        let pi = (&pi + pi.transpose()) * 0.5;
        Ok(self.vts.transpose() * pi * &self.vts)
    }
}

/// What the QP does at the end of the horizon.
#[derive(Debug, Clone)]
pub struct TerminalCost {
    /// Q_N on e(N_p).
    pub qn: DMatrix<f64>,
    /// Ṽ_u of the equality Ṽ_u e(N_p) = 0 (None: no equality).
    pub vu: Option<DMatrix<f64>>,
    /// Riccati doublings spent (DARE terminal cost only).
    pub riccati_iterations: usize,
}

impl TerminalCost {
    /// Theorem 2.1 for a model made of `blocks` identical vehicle blocks I ⊗ A with output weight I ⊗ CᵀQC:
    /// the split is block-wise, so Ṽ_u = I ⊗ Ṽ_u(A), Q_N = I ⊗ Q_N(A).
    pub fn theorem_2_1(
        a: &DMatrix<f64>,
        q_state: &DMatrix<f64>,
        blocks: usize,
        with_equality: bool,
    ) -> Result<Self, TerminalError> {
        let split = InvariantSplit::new(a, 1e-6)?;
        let qn = split.lyapunov_terminal_cost(q_state)?;
        Ok(Self {
            qn: super::kron_eye(blocks, &qn),
            vu: with_equality.then(|| super::kron_eye(blocks, &split.vtu)),
            riccati_iterations: 0,
        })
    }

    /// The DARE terminal cost of the team error model Ā = I ⊗ A₁, B̄ = W ⊗ B₁, Q̄ = I ⊗ Q₁, R̄ = I ⊗ R₁
    /// (the centralized formation model [3.2] while every vehicle's Γ̂ is the same), separated exactly:
    /// with ẽ = (W⁻¹ ⊗ I) e the dynamics are I ⊗ (A₁, B₁) and the state weight WᵀW ⊗ Q₁; with
    /// WᵀW = V Λ Vᵀ and z = (Vᵀ ⊗ I) ẽ, u = (Vᵀ ⊗ I) v (R̄ is unchanged by the orthogonal V) the problem is
    /// N independent ones, P_j = DARE(A₁, B₁, λ_j Q₁, R₁). So P = (S ⊗ I)ᵀ blockdiag(P_j) (S ⊗ I) with
    /// S = Vᵀ W⁻¹: block (a, b) of P is Σ_j S_ja S_jb P_j. The team loop is similar to blockdiag(A₁ − B₁K_j),
    /// so each small DARE's stabilisation check is the team's. `None` when W is singular (no pinned vehicle
    /// reaches some part of the graph): the caller solves the team's DARE.
    pub fn dare_kron(
        (a1, b1): (&DMatrix<f64>, &DMatrix<f64>),
        q1: &DMatrix<f64>,
        r1: &DMatrix<f64>,
        w: &DMatrix<f64>,
    ) -> Result<Option<Self>, TerminalError> {
        let n = w.nrows();
        let Some(w_inv) = w.clone().try_inverse() else { return Ok(None) };
        let eig = (w.transpose() * w).symmetric_eigen();
        let s = eig.eigenvectors.transpose() * w_inv;
        let (d, mut iterations) = (a1.nrows(), 0);
        let mut parts = Vec::with_capacity(n);
        for lambda in eig.eigenvalues.iter() {
            let t = Self::dare(a1, b1, &(q1 * *lambda), r1)?;
            iterations = iterations.max(t.riccati_iterations);
            parts.push(t.qn);
        }
        let mut qn = DMatrix::zeros(n * d, n * d);
        for a in 0..n {
            for b in a..n {
                let mut block = DMatrix::zeros(d, d);
                for (j, p) in parts.iter().enumerate() {
                    let c = s[(j, a)] * s[(j, b)];
                    if c != 0.0 {
                        block += p * c;
                    }
                }
                qn.view_mut((a * d, b * d), (d, d)).copy_from(&block);
                if a != b {
                    qn.view_mut((b * d, a * d), (d, d)).copy_from(&block.transpose());
                }
            }
        }
        Ok(Some(Self { qn, vu: None, riccati_iterations: iterations }))
    }

    /// Terminal cost P of the DARE of (A, B, Q, R) (no equality).
    pub fn dare(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        q_state: &DMatrix<f64>,
        r: &DMatrix<f64>,
    ) -> Result<Self, TerminalError> {
        let sol = riccati::dare(a, b, q_state, r, 1e-12, 200)?;
        Ok(Self { qn: sol.p, vu: None, riccati_iterations: sol.iterations })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use auv_plant::{OperatingPoint, VehicleParams, model, zoh};

    fn a_of(op: OperatingPoint) -> DMatrix<f64> {
        let d = zoh(&VehicleParams::default(), &op, 0.2);
        DMatrix::from_column_slice(6, 6, d.a.as_slice())
    }

    #[test]
    fn at_rest_three_unit_circle_modes_and_invariance() {
        let a = a_of(OperatingPoint::default());
        let s = InvariantSplit::new(&a, 1e-6).unwrap();
        assert_eq!(s.unstable_count(), 3);
        assert!(s.left_residual() < 1e-10, "left residual {}", s.left_residual());
        assert!(s.right_residual() < 1e-10);
        // J_u has the eigenvalue 1 thrice; J_s those of the velocity modes.
        let ev_u = s.ju.complex_eigenvalues();
        assert!(ev_u.iter().all(|z| (z.re - 1.0).abs() < 1e-8 && z.im.abs() < 1e-8), "{ev_u}");
        assert!(riccati::spectral_radius(&s.js) < 0.93);
        // [Ṽ_u; Ṽ_s][V_u V_s] = I.
        assert!((&s.vtu * &s.vu - DMatrix::<f64>::identity(3, 3)).abs().max() < 1e-10);
        assert!((&s.vtu * &s.vs).abs().max() < 1e-10);
    }

    #[test]
    fn cruise_exposes_a_fourth_unstable_mode() {
        let a = a_of(OperatingPoint { psi: 0.0, velocity: [1.0, 0.0, 0.0] });
        let s = InvariantSplit::new(&a, 1e-6).unwrap();
        assert_eq!(s.unstable_count(), 4);
        assert!(s.left_residual() < 1e-9, "{}", s.left_residual());
    }

    #[test]
    fn complex_pairs_are_split_too() {
        // A rotation-scaled block (stable complex pair), a real unstable mode and a stable real mode.
        let th: f64 = 0.4;
        let mut a = DMatrix::<f64>::zeros(4, 4);
        a[(0, 0)] = 0.7 * th.cos();
        a[(0, 1)] = -0.7 * th.sin();
        a[(1, 0)] = 0.7 * th.sin();
        a[(1, 1)] = 0.7 * th.cos();
        a[(2, 2)] = 1.2;
        a[(3, 3)] = 0.3;
        a[(0, 2)] = 0.5;
        a[(3, 1)] = -0.2;
        let t = DMatrix::from_fn(4, 4, |i, j| if i == j { 2.0 } else { 0.3 * (i as f64 - j as f64) });
        let a = &t * a * t.clone().try_inverse().unwrap();
        let s = InvariantSplit::new(&a, 1e-6).unwrap();
        assert_eq!(s.unstable_count(), 1);
        assert!(s.left_residual() < 1e-10, "{}", s.left_residual());
        assert!((s.ju[(0, 0)] - 1.2).abs() < 1e-10);
    }

    #[test]
    fn lyapunov_cost_solves_2_39() {
        let a = a_of(OperatingPoint::default());
        let c = DMatrix::from_column_slice(3, 6, model::output_matrix().as_slice());
        let q = c.transpose() * c * 1e5;
        let s = InvariantSplit::new(&a, 1e-6).unwrap();
        let qn = s.lyapunov_terminal_cost(&q).unwrap();
        let pi = &s.vs.transpose() * &qn * &s.vs; // Ṽ_s V_s = I recovers Π
        let res = &s.vs.transpose() * &q * &s.vs + s.js.transpose() * &pi * &s.js - &pi;
        assert!(res.abs().max() < 1e-8 * pi.abs().max(), "{}", res.abs().max());
        // Q_N vanishes on the unstable subspace.
        assert!((&qn * &s.vu).abs().max() < 1e-6 * qn.abs().max());
    }

    /// The separated DARE against the team's own: five vehicles on the complete graph (every one pinned)
    /// and on a ring with one pinned, W = L + G; P solves the team's DARE and equals its solution.
    #[test]
    fn the_kronecker_dare_is_the_team_dare() {
        let op = OperatingPoint { psi: 0.0, velocity: [1.0, 0.0, 0.0] };
        let d = zoh(&VehicleParams::default(), &op, 0.2);
        let a1 = DMatrix::from_column_slice(6, 6, d.a.as_slice());
        let b1 = DMatrix::from_column_slice(6, 3, d.b.as_slice());
        let q1 = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![2.0, 2.0, 1.0, 0.5, 0.5, 0.2]));
        let r1 = DMatrix::from_diagonal_element(3, 3, 0.01);
        let n = 5;
        let complete = DMatrix::from_fn(n, n, |i, j| if i == j { n as f64 } else { -1.0 });
        let ring = DMatrix::from_fn(n, n, |i, j| match (i + n - j) % n {
            0 => 2.0 + if i == 0 { 1.0 } else { 0.0 },
            1 | 4 => -1.0,
            _ => 0.0,
        });
        for w in [complete, ring] {
            let a = super::super::kron_eye(n, &a1);
            let mut b = DMatrix::zeros(6 * n, 3 * n);
            for i in 0..n {
                for j in 0..n {
                    b.view_mut((6 * i, 3 * j), (6, 3)).copy_from(&(&b1 * w[(i, j)]));
                }
            }
            let (q, r) = (super::super::kron_eye(n, &q1), super::super::kron_eye(n, &r1));
            let split = TerminalCost::dare_kron((&a1, &b1), &q1, &r1, &w).unwrap().unwrap();
            let team = TerminalCost::dare(&a, &b, &q, &r).unwrap();
            let scale = team.qn.abs().max();
            let gap = (&split.qn - &team.qn).abs().max();
            assert!(gap < 1e-9 * scale, "{gap} of {scale}");
            assert!(riccati::dare_residual(&a, &b, &q, &r, &split.qn) < 1e-10);
        }
        let singular = DMatrix::from_element(n, n, 1.0);
        assert!(TerminalCost::dare_kron((&a1, &b1), &q1, &r1, &singular).unwrap().is_none());
    }
}
