//! The exact fast path of the bound-constrained MPC QP: min ½ Uᵀ H U + gᵀ U s.t. δu_min ≤ U ≤ δu_max
//! ([2.34]–[2.35] with the DARE or Lyapunov terminal cost and no terminal equality).
//!
//! 1. **Unconstrained minimiser.** U° = −H⁻¹ g is one matrix–vector product with the inverse kept from the
//!    design. If it lies in the box it is the solution: the bounds are inactive, the KKT conditions hold
//!    with zero multipliers. This is the linear law the MPC applies away from saturation.
//! 2. **Primal active set** (Nocedal & Wright, *Numerical Optimization*, Algorithm 16.3, specialised to
//!    bounds). A working set W fixes some inputs at a bound; the free inputs F solve the reduced
//!    equality-constrained problem H_FF U_F = −(g_F + H_FW U_W). A step towards it stops at the first bound it
//!    meets, which joins W; at the reduced minimiser the multipliers of W are the gradient entries
//!    λ_i = (H U + g)_i at a lower bound and −(H U + g)_i at an upper one, and the most negative leaves W.
//!    It ends when every λ_i ≥ 0: then U satisfies the KKT conditions of the QP exactly (up to round-off),
//!    and since H ≻ 0 it is the unique minimiser. The working set is warm-started from the previous solve,
//!    so a saturation that lasts several steps costs one reduced solve per step.
//!
//! Each iteration either adds a bound (at most n in a row) or strictly lowers the cost and drops one; a
//! budget of iterations guards against cycling on degenerate problems, and the caller falls back to the
//! interior-point solver (Clarabel) when it is spent. Everything here is pure and allocation-light; the
//! problem sizes are m·N_c (3 for the thesis's semi-decentralized step, 3·N·N_c centralized).

use nalgebra::{DMatrix, DVector};
use std::cmp::Ordering;

/// Where an input of the box QP sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bound {
    Free,
    Lower,
    Upper,
}

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoxPath {
    /// The unconstrained minimiser was feasible.
    Unconstrained,
    /// The active-set iterations ended at a KKT point (`iterations` reduced solves).
    ActiveSet {
        /// Reduced solves it took.
        iterations: usize,
    },
}

/// A strictly convex QP with box bounds, its inverse hessian, and the working set of its last solve.
#[derive(Debug, Clone)]
pub struct BoxQp {
    h: DMatrix<f64>,
    h_inv: DMatrix<f64>,
    lb: DVector<f64>,
    ub: DVector<f64>,
    working: Vec<Bound>,
    /// The unconstrained minimiser −H⁻¹g of the solve in progress.
    x_unc: DVector<f64>,
    max_iterations: usize,
}

/// Relative tolerance of the optimality (multiplier sign) and step-size tests, in units of the gradient's
/// and the iterate's size: far below Clarabel's 1e-8, far above round-off of these small solves.
const TOL: f64 = 1e-12;

impl BoxQp {
    /// The QP of hessian `h` (symmetric positive definite) and bounds `lb ≤ U ≤ ub`; `None` when `h` is not
    /// positive definite, the bounds are empty or cross, or the sizes differ.
    pub fn new(h: &DMatrix<f64>, lb: &DVector<f64>, ub: &DVector<f64>) -> Option<Self> {
        let n = h.nrows();
        if n == 0 || h.ncols() != n || lb.len() != n || ub.len() != n {
            return None;
        }
        if lb.iter().zip(ub.iter()).any(|(l, u)| l > u || !l.is_finite() || !u.is_finite()) {
            return None;
        }
        let h_inv = h.clone().cholesky()?.inverse();
        if h_inv.iter().any(|v| !v.is_finite()) {
            return None;
        }
        Some(Self {
            h: h.clone(),
            h_inv,
            lb: lb.clone(),
            ub: ub.clone(),
            working: vec![Bound::Free; n],
            x_unc: DVector::zeros(n),
            max_iterations: 4 * n + 10,
        })
    }

    /// The number of inputs.
    fn len(&self) -> usize {
        self.h.nrows()
    }

    /// The minimiser for the linear term `g`, or `None` when `g` does not fit or is not finite, or the
    /// iteration budget ran out (the caller then solves by another method). Remembers the final working
    /// set for the next call.
    pub fn solve(&mut self, g: &DVector<f64>) -> Option<(DVector<f64>, BoxPath)> {
        let n = self.len();
        if g.len() != n || g.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let x = -(&self.h_inv * g);
        if (0..n).all(|i| self.lb[i] <= x[i] && x[i] <= self.ub[i]) {
            self.working.fill(Bound::Free);
            return Some((x, BoxPath::Unconstrained));
        }
        self.x_unc.copy_from(&x);
        let start = self.warm_start(g, &x);
        match start.and_then(|start| self.active_set(g, start)) {
            Some((x, iterations)) => Some((x, BoxPath::ActiveSet { iterations })),
            None => {
                self.working.fill(Bound::Free);
                None
            }
        }
    }

    /// A feasible starting point. With a remembered working set, its inputs at their bounds and the others at
    /// the reduced minimiser of that set; without one, the unconstrained minimiser `x`. Either is clipped onto
    /// the box, and inputs the clip put on a bound join the working set. When the remembered set is still the
    /// optimal one, the first iteration finds a zero step and stops at the multiplier check.
    fn warm_start(&mut self, g: &DVector<f64>, x: &DVector<f64>) -> Option<DVector<f64>> {
        let n = self.len();
        let mut x0 = x.clone();
        if self.working.iter().any(|b| *b != Bound::Free) {
            for i in 0..n {
                match self.working[i] {
                    Bound::Lower => x0[i] = self.lb[i],
                    Bound::Upper => x0[i] = self.ub[i],
                    Bound::Free => {}
                }
            }
            let free: Vec<usize> = (0..n).filter(|&i| self.working[i] == Bound::Free).collect();
            x0 = self.reduced_minimiser(g, &x0, &free)?;
        }
        for i in 0..n {
            if self.working[i] == Bound::Free {
                if x0[i] < self.lb[i] {
                    x0[i] = self.lb[i];
                    self.working[i] = Bound::Lower;
                } else if x0[i] > self.ub[i] {
                    x0[i] = self.ub[i];
                    self.working[i] = Bound::Upper;
                }
            }
        }
        Some(x0)
    }

    /// Algorithm 16.3 from the feasible `x` with the working set `self.working` (every member at its bound).
    fn active_set(&mut self, g: &DVector<f64>, mut x: DVector<f64>) -> Option<(DVector<f64>, usize)> {
        let n = self.len();
        let scale = 1.0 + g.amax();
        for iteration in 1..=self.max_iterations {
            let free: Vec<usize> = (0..n).filter(|&i| self.working[i] == Bound::Free).collect();
            let target = self.reduced_minimiser(g, &x, &free)?;
            let step_size = free.iter().map(|&i| (target[i] - x[i]).abs()).fold(0.0, f64::max);
            if step_size <= TOL * (1.0 + x.amax()) {
                for &i in &free {
                    x[i] = target[i];
                }
                // Multipliers of the working set: λ_i = ±(H x + g)_i.
                let grad = &self.h * &x + g;
                let worst = (0..n)
                    .filter_map(|i| match self.working[i] {
                        Bound::Free => None,
                        Bound::Lower => Some((i, grad[i])),
                        Bound::Upper => Some((i, -grad[i])),
                    })
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                match worst {
                    Some((i, lambda)) if lambda < -TOL * scale => self.working[i] = Bound::Free,
                    _ => return Some((x, iteration)),
                }
            } else {
                // Longest step towards the target that stays in the box; the bound that blocks it joins W.
                let mut alpha = 1.0;
                let mut blocking = None;
                for &i in &free {
                    let p = target[i] - x[i];
                    // An input that does not move meets no bound (its ratio would be ±∞ or NaN).
                    let (room, side) = match p.partial_cmp(&0.0) {
                        Some(Ordering::Less) => (self.lb[i] - x[i], Bound::Lower),
                        Some(Ordering::Greater) => (self.ub[i] - x[i], Bound::Upper),
                        _ => continue,
                    };
                    let t = room / p;
                    if t < alpha {
                        alpha = t.max(0.0);
                        blocking = Some((i, side));
                    }
                }
                for &i in &free {
                    x[i] += alpha * (target[i] - x[i]);
                    x[i] = x[i].clamp(self.lb[i], self.ub[i]);
                }
                if let Some((i, side)) = blocking {
                    x[i] = if side == Bound::Lower { self.lb[i] } else { self.ub[i] };
                    self.working[i] = side;
                }
            }
        }
        None
    }

    /// The minimiser over the free inputs with the others held where `x` has them, as a full vector (the held
    /// entries copied from `x`). Of the two exact ways to it, the cheaper for the working set's size:
    /// - range space (few held, w ≤ n − w): with U° = −H⁻¹g and S = (H⁻¹)_WW, the multipliers of the held
    ///   inputs solve S λ = U°_W − x_W and y = U° − (H⁻¹)_{·W} λ (a w × w solve);
    /// - null space (many held): H_FF y_F = −(g_F + H_FW x_W) (an (n − w) × (n − w) solve).
    fn reduced_minimiser(&self, g: &DVector<f64>, x: &DVector<f64>, free: &[usize]) -> Option<DVector<f64>> {
        let n = self.len();
        if free.len() == n {
            return Some(self.x_unc.clone());
        }
        let mut y = x.clone();
        if free.is_empty() {
            return Some(y);
        }
        let held: Vec<usize> = (0..n).filter(|&j| self.working[j] != Bound::Free).collect();
        if held.len() <= free.len() {
            let w = held.len();
            let s = DMatrix::from_fn(w, w, |r, c| self.h_inv[(held[r], held[c])]);
            let rhs = DVector::from_fn(w, |r, _| self.x_unc[held[r]] - x[held[r]]);
            let lambda = s.cholesky()?.solve(&rhs);
            for &i in free {
                y[i] =
                    self.x_unc[i] - held.iter().zip(lambda.iter()).map(|(&j, l)| self.h_inv[(i, j)] * l).sum::<f64>();
            }
            return Some(y);
        }
        let nf = free.len();
        let h_ff = DMatrix::from_fn(nf, nf, |r, c| self.h[(free[r], free[c])]);
        let rhs =
            DVector::from_fn(nf, |r, _| -(g[free[r]] + held.iter().map(|&j| self.h[(free[r], j)] * x[j]).sum::<f64>()));
        let sol = h_ff.cholesky()?.solve(&rhs);
        for (r, &i) in free.iter().enumerate() {
            y[i] = sol[r];
        }
        Some(y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The KKT conditions of the box QP at `x`, checked independently of the solver: feasibility, and
    /// stationarity H x + g = λ_lower − λ_upper with λ ≥ 0 supported on the bounds x touches.
    fn kkt_residual(h: &DMatrix<f64>, g: &DVector<f64>, lb: &DVector<f64>, ub: &DVector<f64>, x: &DVector<f64>) -> f64 {
        let grad = h * x + g;
        let mut worst = 0.0f64;
        for i in 0..x.len() {
            assert!(x[i] >= lb[i] && x[i] <= ub[i], "input {i} = {} outside [{}, {}]", x[i], lb[i], ub[i]);
            let r = if x[i] == lb[i] && x[i] == ub[i] {
                0.0
            } else if x[i] == lb[i] {
                (-grad[i]).max(0.0) // at a lower bound the gradient must point inwards (≥ 0)
            } else if x[i] == ub[i] {
                grad[i].max(0.0)
            } else {
                grad[i].abs()
            };
            worst = worst.max(r);
        }
        worst / (1.0 + g.amax())
    }

    fn spd(n: usize, seed: &[f64]) -> DMatrix<f64> {
        let m = DMatrix::from_fn(n, n, |r, c| seed[(r * n + c) % seed.len()]);
        &m * m.transpose() + DMatrix::identity(n, n) * 0.5
    }

    #[test]
    fn an_interior_minimiser_is_taken_without_iterations() {
        let h = DMatrix::from_row_slice(2, 2, &[2.0, 0.5, 0.5, 1.0]);
        let lb = DVector::from_vec(vec![-10.0, -10.0]);
        let ub = DVector::from_vec(vec![10.0, 10.0]);
        let mut qp = BoxQp::new(&h, &lb, &ub).unwrap();
        let g = DVector::from_vec(vec![1.0, -2.0]);
        let (x, path) = qp.solve(&g).unwrap();
        assert_eq!(path, BoxPath::Unconstrained);
        // By hand: det H = 1.75, H⁻¹ = [[1, −0.5], [−0.5, 2]] / 1.75, so x = H⁻¹(−g) = (−2, 4.5) / 1.75.
        let expect = DVector::from_vec(vec![-2.0 / 1.75, 4.5 / 1.75]);
        assert!((&x - expect).amax() < 1e-14, "{x}");
    }

    #[test]
    fn a_known_saturated_solution() {
        // min ½(x₁² + x₂²) − 3x₁ − x₂ on [−1, 1]²: the unconstrained (3, 1) clips to (1, 1), both bounds active
        // with multipliers 2 and 0 (degenerate on x₂).
        let h = DMatrix::identity(2, 2);
        let lb = DVector::from_element(2, -1.0);
        let ub = DVector::from_element(2, 1.0);
        let mut qp = BoxQp::new(&h, &lb, &ub).unwrap();
        let (x, path) = qp.solve(&DVector::from_vec(vec![-3.0, -1.0])).unwrap();
        assert_eq!(x, DVector::from_vec(vec![1.0, 1.0]));
        assert!(matches!(path, BoxPath::ActiveSet { .. }));
        // Coupled: H = [[2, 1], [1, 2]], g = (−6, 0): unconstrained (4, −2); with x₁ ≤ 1 the reduced minimiser
        // of x₂ is −(0 + 1·1)/2 = −0.5, and λ₁ = −(2 − 0.5 − 6) = 4.5 > 0.
        let h = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0]);
        let mut qp = BoxQp::new(&h, &lb, &DVector::from_element(2, 1.0)).unwrap();
        let (x, _) = qp.solve(&DVector::from_vec(vec![-6.0, 0.0])).unwrap();
        assert!((x[0] - 1.0).abs() < 1e-15 && (x[1] + 0.5).abs() < 1e-15, "{x}");
    }

    #[test]
    fn a_bound_the_clip_would_keep_is_released() {
        // Unconstrained (2, −3) on [−1, 1]²; clipping gives (1, −1), but with H coupling x₁ strongly to x₂
        // the optimum has x₁ interior: H = [[1, 0.9], [0.9, 1]], g = −H (2, −3).
        let h = DMatrix::from_row_slice(2, 2, &[1.0, 0.9, 0.9, 1.0]);
        let g = -(&h * DVector::from_vec(vec![2.0, -3.0]));
        let lb = DVector::from_element(2, -1.0);
        let ub = DVector::from_element(2, 1.0);
        let mut qp = BoxQp::new(&h, &lb, &ub).unwrap();
        let (x, _) = qp.solve(&g).unwrap();
        // x₂ = −1 active; x₁ = −(g₁ + 0.9·(−1)) = −(−(2 − 2.7) − 0.9) = 0.2.
        assert!((x[0] - 0.2).abs() < 1e-14 && x[1] == -1.0, "{x}");
        assert!(kkt_residual(&h, &g, &lb, &ub, &x) < 1e-14);
    }

    #[test]
    fn the_warm_start_keeps_a_lasting_saturation_to_one_solve() {
        let h = spd(3, &[1.0, 0.3, -0.2, 0.1, 0.9, 0.4, -0.5, 0.2, 1.1]);
        let lb = DVector::from_element(3, -1.0);
        let ub = DVector::from_element(3, 1.0);
        let mut qp = BoxQp::new(&h, &lb, &ub).unwrap();
        let g = DVector::from_vec(vec![-20.0, 0.1, 0.2]);
        let (x1, p1) = qp.solve(&g).unwrap();
        let (x2, p2) = qp.solve(&(&g * 1.01)).unwrap();
        let BoxPath::ActiveSet { iterations: cold } = p1 else { panic!("{p1:?}") };
        assert_eq!(p2, BoxPath::ActiveSet { iterations: 1 }, "cold start took {cold}");
        assert!(kkt_residual(&h, &g, &lb, &ub, &x1) < 1e-12);
        assert!(kkt_residual(&h, &(&g * 1.01), &lb, &ub, &x2) < 1e-12);
    }

    /// A held bound whose multiplier is positive but below the tolerance (λ = 1e-13: the unconstrained minimiser
    /// just outside the box) is optimal and stays held: one reduced solve, no release. Releasing it would
    /// step outwards, be blocked at once by the same bound, and cycle until the budget sends the step to
    /// Clarabel.
    #[test]
    fn a_barely_positive_multiplier_keeps_its_bound() {
        let h = DMatrix::identity(2, 2);
        let lb = DVector::from_element(2, -1.0);
        let ub = DVector::from_element(2, 1.0);
        let mut qp = BoxQp::new(&h, &lb, &ub).unwrap();
        let g = DVector::from_vec(vec![-(1.0 + 1e-13), 0.5]);
        let (x, path) = qp.solve(&g).unwrap();
        assert_eq!(path, BoxPath::ActiveSet { iterations: 1 });
        assert_eq!(x, DVector::from_vec(vec![1.0, -0.5]));
        // The same at a scale of 100 (bounds ±100, |g| ≈ 100, λ = 1e-11): the tolerances are relative, to
        // 1 + |g| for the multipliers and 1 + |U| for the step, so they stay positive and below λ.
        let wide = DVector::from_element(2, 100.0);
        let mut qp = BoxQp::new(&h, &(-&wide), &wide).unwrap();
        let (x, path) = qp.solve(&DVector::from_vec(vec![-(100.0 + 1e-11), 0.5])).unwrap();
        assert_eq!(path, BoxPath::ActiveSet { iterations: 1 });
        assert_eq!(x, DVector::from_vec(vec![100.0, -0.5]));
    }

    /// A held bound whose multiplier is negative but within the tolerance (λ = −1e-11 against 1e-12 · (1 + |g|)
    /// = 1.5e-10) is a KKT point to that tolerance and stays held: the warm start's one reduced solve ends it.
    /// Releasing it would move that input by 1e-11. The same at a small scale.
    #[test]
    fn a_multiplier_within_the_tolerance_keeps_its_bound() {
        let h = DMatrix::identity(2, 2);
        let wide = DVector::from_element(2, 100.0);
        let mut qp = BoxQp::new(&h, &(-&wide), &wide).unwrap();
        let (x, _) = qp.solve(&DVector::from_vec(vec![-200.0, -150.0])).unwrap();
        assert_eq!(x, wide, "both inputs held at their upper bounds");
        let (x, path) = qp.solve(&DVector::from_vec(vec![-(100.0 - 1e-11), -150.0])).unwrap();
        assert_eq!(path, BoxPath::ActiveSet { iterations: 1 });
        assert_eq!(x, wide);
        // At a scale of 10⁻³ the multiplier tolerance is still 1e-12 · (1 + |g|) ≈ 1e-12, not 1e-12 · |g|:
        // λ = −5e-13 keeps its bound.
        let narrow = DVector::from_element(2, 1e-3);
        let mut qp = BoxQp::new(&h, &(-&narrow), &narrow).unwrap();
        qp.solve(&DVector::from_vec(vec![-2e-3, -1.5e-3])).unwrap();
        let (x, path) = qp.solve(&DVector::from_vec(vec![-(1e-3 - 5e-13), -1.5e-3])).unwrap();
        assert_eq!(path, BoxPath::ActiveSet { iterations: 1 });
        assert_eq!(x, narrow);
    }

    /// The multiplier test is inclusive: a held bound whose multiplier is exactly −TOL · (1 + |g|) is a KKT
    /// point to that tolerance and stays held. Input 0 at its lower bound 0 with H = I has λ = (H U + g)_0 =
    /// g_0 exactly, so g_0 is set to the tolerance itself (|g| = 150 from input 1, held at its upper bound).
    #[test]
    fn a_multiplier_exactly_at_the_tolerance_keeps_its_bound() {
        let h = DMatrix::identity(2, 2);
        let lb = DVector::from_vec(vec![0.0, -100.0]);
        let ub = DVector::from_vec(vec![1.0, 100.0]);
        let mut qp = BoxQp::new(&h, &lb, &ub).unwrap();
        let (x, _) = qp.solve(&DVector::from_vec(vec![5.0, -150.0])).unwrap();
        assert_eq!(x, DVector::from_vec(vec![0.0, 100.0]), "input 0 held at its lower bound, input 1 at its upper");
        let tol = TOL * (1.0 + 150.0);
        let (x, path) = qp.solve(&DVector::from_vec(vec![-tol, -150.0])).unwrap();
        assert_eq!(path, BoxPath::ActiveSet { iterations: 1 }, "λ = −tol exactly: no release");
        assert_eq!(x, DVector::from_vec(vec![0.0, 100.0]));
        // Just past it the bound is released and input 0 moves to its free minimiser.
        let past = -tol - tol * 1e-3;
        let (x, path) = qp.solve(&DVector::from_vec(vec![past, -150.0])).unwrap();
        assert_ne!(path, BoxPath::ActiveSet { iterations: 1 });
        assert_eq!(x[0], -past);
    }

    /// The warm start's clip puts on a bound only the inputs it moves: an unconstrained minimiser exactly on
    /// its bound stays free. With a coupled H, holding it there would cost a release (its multiplier is
    /// negative once the other input is clipped) and one more reduced solve. Lower and upper bound alike:
    /// input 0's bound is set to the bits of its unconstrained minimiser −H⁻¹g (H⁻¹ computed as `new` does).
    #[test]
    fn a_minimiser_exactly_on_its_bound_stays_free() {
        let h = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0]);
        let h_inv = h.clone().cholesky().unwrap().inverse();
        for sign in [1.0, -1.0] {
            // sign 1: input 0 on its lower bound, input 1 above its upper; sign −1: the mirror image.
            let g = DVector::from_vec(vec![0.0, -10.0 * sign]);
            let x_unc = -(&h_inv * &g);
            let (lb, ub) = if sign > 0.0 {
                (DVector::from_vec(vec![x_unc[0], -1.0]), DVector::from_vec(vec![5.0, 1.0]))
            } else {
                (DVector::from_vec(vec![-5.0, -1.0]), DVector::from_vec(vec![x_unc[0], 1.0]))
            };
            let (x, path) = BoxQp::new(&h, &lb, &ub).unwrap().solve(&g).unwrap();
            // Input 1 held at ±1, input 0 at its reduced minimiser −(g_0 + H_01 x_1) / H_00 = ∓0.5: the
            // clip, one step to the target, the multiplier check.
            assert_eq!(path, BoxPath::ActiveSet { iterations: 2 }, "sign {sign}");
            assert!((x[0] + 0.5 * sign).abs() < 1e-12 && x[1] == sign, "sign {sign}: {x}");
            assert!(kkt_residual(&h, &g, &lb, &ub, &x) < 1e-12);
        }
    }

    /// The step test's tolerance is TOL · (1 + |U|), not TOL · |U|: with inputs of size 10⁻³, a last step of
    /// 10⁻¹³ (input 0 nudged through a coupling of 10⁻¹⁰ when input 1 is clipped) ends the solve at the
    /// first reduced solve; a tolerance relative to |U| alone (10⁻¹⁵) would take it as a step and solve once
    /// more.
    #[test]
    fn a_step_below_the_absolute_floor_ends_the_solve() {
        let eps = 1e-10;
        let h = DMatrix::from_row_slice(2, 2, &[1.0, eps, eps, 1.0]);
        let narrow = DVector::from_element(2, 1e-3);
        let mut qp = BoxQp::new(&h, &(-&narrow), &narrow).unwrap();
        let g = DVector::from_vec(vec![0.0, -2e-3]);
        let (x, path) = qp.solve(&g).unwrap();
        assert_eq!(path, BoxPath::ActiveSet { iterations: 1 });
        assert_eq!(x[1], 1e-3);
        // The reduced minimiser −ε x_1 = −10⁻¹³ (the clip left input 0 at −H⁻¹g = 2·10⁻¹³ / (1 − ε²)).
        assert!((x[0] + 1e-13).abs() < 1e-20, "{x}");
    }

    /// The tolerances are relative (to 1 + |g| and 1 + |U|), so a problem in other units (thrust in N or in
    /// 10⁻⁴ N: g and the bounds scaled by 10⁴) takes the same path, the same number of reduced solves, to the
    /// scaled answer. Over 200 seeded problems of 2–6 inputs, most of them saturated: at 10⁴ the final step
    /// of a solve is round-off of that size, and an absolute tolerance would spend extra iterations on it.
    #[test]
    fn the_path_does_not_depend_on_the_units() {
        let mut state = 0x1234_5678_9abc_def0u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut saturated = 0;
        for case in 0..200 {
            let n = 2 + case % 5;
            let m = DMatrix::from_fn(n, n, |_, _| next());
            let h = &m * m.transpose() + DMatrix::identity(n, n) * 0.1;
            let g = DVector::from_fn(n, |_, _| 5.0 * next());
            let one = DVector::from_element(n, 1.0);
            let (x, path) = BoxQp::new(&h, &(-&one), &one).unwrap().solve(&g).unwrap();
            let big = &one * 1e4;
            let (xs, path_s) = BoxQp::new(&h, &(-&big), &big).unwrap().solve(&(&g * 1e4)).unwrap();
            assert_eq!(path, path_s, "case {case}");
            assert!((&xs / 1e4 - &x).amax() < 1e-9, "case {case}: {x} vs {xs}");
            saturated += usize::from(path != BoxPath::Unconstrained);
        }
        assert!(saturated > 100, "{saturated} of 200 saturated");
    }

    #[test]
    fn bad_problems_are_refused() {
        let lb = DVector::from_element(2, -1.0);
        let ub = DVector::from_element(2, 1.0);
        let indefinite = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert!(BoxQp::new(&indefinite, &lb, &ub).is_none());
        assert!(BoxQp::new(&DMatrix::identity(2, 2), &ub, &lb).is_none(), "crossed bounds");
        assert!(BoxQp::new(&DMatrix::identity(3, 3), &lb, &ub).is_none(), "sizes");
        assert!(BoxQp::new(&DMatrix::identity(2, 2), &DVector::from_element(2, f64::NEG_INFINITY), &ub).is_none());
        let mut qp = BoxQp::new(&DMatrix::identity(2, 2), &lb, &ub).unwrap();
        assert!(qp.solve(&DVector::from_vec(vec![f64::NAN, 0.0])).is_none());
        assert!(qp.solve(&DVector::zeros(3)).is_none());
    }

    proptest! {
        /// On random strictly convex problems every answer is a KKT point, and therefore the unique minimiser;
        /// it also equals the brute-force minimum over every active-set guess (an independent oracle for n ≤ 4).
        #[test]
        fn every_answer_is_the_kkt_point(
            n in 1usize..5,
            seed in proptest::collection::vec(-2.0f64..2.0, 16),
            g in proptest::collection::vec(-30.0f64..30.0, 4),
            width in proptest::collection::vec(0.1f64..3.0, 4),
            repeat in 0usize..3,
        ) {
            let h = spd(n, &seed);
            let lb = DVector::from_fn(n, |i, _| -width[i]);
            let ub = DVector::from_fn(n, |i, _| width[(i + 1) % 4]);
            let mut qp = BoxQp::new(&h, &lb, &ub).unwrap();
            let mut g = DVector::from_fn(n, |i, _| g[i]);
            for _ in 0..=repeat {
                let (x, _) = qp.solve(&g).expect("converges");
                prop_assert!(kkt_residual(&h, &g, &lb, &ub, &x) < 1e-10);
                let best = brute_force(&h, &g, &lb, &ub);
                let cost = |x: &DVector<f64>| 0.5 * x.dot(&(&h * x)) + g.dot(x);
                prop_assert!((&x - &best).amax() < 1e-8 * (1.0 + best.amax()), "{x} vs {best}");
                prop_assert!(cost(&x) <= cost(&best) + 1e-9 * (1.0 + cost(&best).abs()));
                g = g.map(|v| v * 0.7 + 1.0); // the next solve is warm-started from this one's working set
            }
        }
    }

    /// Every assignment of {free, lower, upper} to the inputs: solve the reduced system, keep the feasible
    /// candidates, return the cheapest.
    fn brute_force(h: &DMatrix<f64>, g: &DVector<f64>, lb: &DVector<f64>, ub: &DVector<f64>) -> DVector<f64> {
        let n = g.len();
        let cost = |x: &DVector<f64>| 0.5 * x.dot(&(h * x)) + g.dot(x);
        let mut best: Option<DVector<f64>> = None;
        for code in 0..3usize.pow(n as u32) {
            let mut x = DVector::zeros(n);
            let mut free = Vec::new();
            let mut c = code;
            for i in 0..n {
                match c % 3 {
                    0 => free.push(i),
                    1 => x[i] = lb[i],
                    _ => x[i] = ub[i],
                }
                c /= 3;
            }
            if !free.is_empty() {
                let nf = free.len();
                let hff = DMatrix::from_fn(nf, nf, |r, c| h[(free[r], free[c])]);
                let rhs = DVector::from_fn(nf, |r, _| {
                    let i = free[r];
                    -(g[i] + (0..n).filter(|j| !free.contains(j)).map(|j| h[(i, j)] * x[j]).sum::<f64>())
                });
                let y = hff.lu().solve(&rhs).unwrap();
                for (r, &i) in free.iter().enumerate() {
                    x[i] = y[r];
                }
            }
            if (0..n).all(|i| x[i] >= lb[i] - 1e-12 && x[i] <= ub[i] + 1e-12)
                && best.as_ref().is_none_or(|b| cost(&x) < cost(b))
            {
                best = Some(x);
            }
        }
        best.expect("the box is not empty")
    }
}
