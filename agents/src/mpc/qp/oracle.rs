//! The condensed QP of every MPC scheme against an independent forward simulation of its cost.
//!
//! The KKT checks in `tests.rs` verify that the solver found a minimiser of the QP the code built; they
//! cannot see a wrong QP (a wrong hessian, terminal weight or sign of the linear term still has a KKT
//! point). Here each scheme's QP objective ½UᵀPU + qᵀU is compared, for random decisions U, initial
//! errors e(0) and known additive terms d, with the cost [3.9a]/[3.24a]/[3.33a] of a rollout of the
//! scheme's prediction model written out from the definitions (Ā = I ⊗ A, B̄ from W = ℒ + G of the ring
//! or the complete graph built here, Q = I ⊗ CᵀQC, R = I ⊗ R, the terminal weight Q_N):
//!
//! ```text
//! J(U) = Σ_{h=1}^{N_p−1} e(h)ᵀ Q e(h) + e(N_p)ᵀ Q_N e(N_p) + Σ_{h=0}^{N_p−1} v(h)ᵀ R v(h),
//! e(h+1) = Ā e(h) + B̄ v(h) + d(h),   v(h) = U_{min(h, N_c−1)}
//! ```
//!
//! J(U) − J(0) = scale · (½UᵀPU + qᵀU) must hold for every U (the QP drops J's constant and divides by its
//! conditioning scale); a quadratic matched on random points has the right hessian and linear term.

use super::tests::uniform;
use super::{MpcQp, QpKind};
use crate::design::TeamDesign;
use crate::mpc::{
    CentralizedMpc, Coupling, DecentralizedMpc, MpcParams, SemiDecentralizedMpc, TerminalCost, TerminalMode,
};
use crate::testing::TestTeam;
use nalgebra::{DMatrix, DVector};

/// The team size of the thesis.
const N: usize = 5;

/// W = ℒ + G with pinning gains 1, from the edge lists: the ring (i ± 1 mod N) or the complete graph.
fn w_matrix(complete: bool) -> DMatrix<f64> {
    let mut w = DMatrix::zeros(N, N);
    for i in 0..N {
        for j in 0..N {
            let neighbours = i != j && (complete || (i + 1) % N == j || (j + 1) % N == i);
            if neighbours {
                w[(i, j)] = -1.0;
                w[(i, i)] += 1.0;
            }
        }
        w[(i, i)] += 1.0;
    }
    w
}

/// One vehicle's (A, B), Q_1 = CᵀQC with C = [I₃ 0] (positions) and R_1 = diag(r).
fn vehicle(design: &TeamDesign) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let p = &design.control.mpc;
    let a = DMatrix::from_fn(6, 6, |r, c| design.model.a[(r, c)]);
    let b = DMatrix::from_fn(6, 3, |r, c| design.model.b[(r, c)]);
    let q = DMatrix::from_fn(6, 6, |r, c| if r == c && r < 3 { p.q[r] } else { 0.0 });
    let r = DMatrix::from_fn(3, 3, |i, j| if i == j { p.r[i] } else { 0.0 });
    (a, b, q, r)
}

/// Block matrix from per-block entries: block (i, j) = f(i, j) · m.
fn blocks(rows: usize, cols: usize, m: &DMatrix<f64>, f: impl Fn(usize, usize) -> f64) -> DMatrix<f64> {
    let (r, c) = m.shape();
    let mut out = DMatrix::zeros(rows * r, cols * c);
    for i in 0..rows {
        for j in 0..cols {
            out.view_mut((i * r, j * c), (r, c)).copy_from(&(m * f(i, j)));
        }
    }
    out
}

/// A scheme's prediction model and weights, written out independently of the scheme's code.
struct Model {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    blocks: usize,
}

impl Model {
    /// `q` vehicle blocks, input columns `b`.
    fn new(design: &TeamDesign, q: usize, b: DMatrix<f64>) -> Self {
        let (a1, _, q1, r1) = vehicle(design);
        let eye = |n: usize, m: &DMatrix<f64>| blocks(n, n, m, |i, j| if i == j { 1.0 } else { 0.0 });
        Model { a: eye(q, &a1), r: eye(b.ncols() / 3, &r1), q: eye(q, &q1), b, blocks: q }
    }

    /// The terminal weight the configured mode prescribes for this model: the DARE solution of (A, B, Q, R)
    /// (checked against the Riccati equation here) or Theorem 2.1's Q_N of the vehicle blocks.
    fn terminal(&self, design: &TeamDesign) -> DMatrix<f64> {
        let (a1, _, q1, _) = vehicle(design);
        match design.control.mpc.terminal {
            TerminalMode::Dare => {
                let p = TerminalCost::dare(&self.a, &self.b, &self.q, &self.r).unwrap().qn;
                let (a, b) = (&self.a, &self.b);
                let gain = (&self.r + b.transpose() * &p * b).try_inverse().unwrap() * b.transpose() * &p * a;
                let residual = &self.q + a.transpose() * &p * a - a.transpose() * &p * b * gain - &p;
                assert!(residual.abs().max() < 1e-6 * p.abs().max(), "the DARE cost is no DARE solution");
                p
            }
            TerminalMode::Equality | TerminalMode::Soft => {
                TerminalCost::theorem_2_1(&a1, &q1, self.blocks, true).unwrap().qn
            }
            TerminalMode::CostOnly => TerminalCost::theorem_2_1(&a1, &q1, self.blocks, false).unwrap().qn,
        }
    }

    /// J(U) of the rollout from e(0) with the known terms d.
    fn cost(
        &self,
        qn: &DMatrix<f64>,
        np: usize,
        nc: usize,
        u: &DVector<f64>,
        e0: &DVector<f64>,
        d: &[DVector<f64>],
    ) -> f64 {
        let m = self.b.ncols();
        let mut e = e0.clone();
        let mut j = 0.0;
        for (h, dh) in d.iter().enumerate().take(np) {
            let v = u.rows(h.min(nc - 1) * m, m).into_owned();
            j += v.dot(&(&self.r * &v));
            e = &self.a * &e + &self.b * &v + dh;
            let w = if h + 1 == np { qn } else { &self.q };
            j += e.dot(&(w * &e));
        }
        j
    }
}

/// The QP's objective ½UᵀPU + qᵀU (times its scale) for the decision U, from the form the problem solves
/// first (plain, or the hard equality form; the soft form shares its hessian block and linear term).
fn qp_objective(qp: &MpcQp, u: &DVector<f64>, e0: &DVector<f64>, d: &[DVector<f64>]) -> f64 {
    let kind = [QpKind::Plain, QpKind::Hard, QpKind::Soft].into_iter().find(|k| qp.form(*k).is_some()).unwrap();
    let nu = u.len();
    let p = qp.form(kind).unwrap().p.view((0, 0), (nu, nu)).into_owned();
    let (q, _) = qp.vectors(kind, e0, d);
    let q = q.rows(0, nu).into_owned();
    qp.scale * (0.5 * u.dot(&(&p * u)) + q.dot(u))
}

/// J(U) − J(0) against the QP's objective on 12 random (U, e(0), d); `with_d`: the scheme takes known terms.
fn check(what: &str, qp: &MpcQp, model: &Model, design: &TeamDesign, with_d: bool, seed: u64) {
    let (np, nc) = (design.control.mpc.np, design.control.mpc.nc);
    assert_eq!((qp.prediction().np(), qp.prediction().nc()), (np, nc), "{what}: horizons");
    let qn = model.terminal(design);
    let (n, m) = (model.a.nrows(), model.b.ncols());
    let mut rnd = uniform(seed);
    for trial in 0..12 {
        let u = DVector::from_fn(m * nc, |_, _| 150.0 * rnd());
        let e0 = DVector::from_fn(n, |r, _| rnd() * if r % 6 < 3 { 2.0 } else { 0.3 });
        let d: Vec<DVector<f64>> =
            (0..np).map(|_| DVector::from_fn(n, |_, _| if with_d { 0.05 * rnd() } else { 0.0 })).collect();
        let want = model.cost(&qn, np, nc, &u, &e0, &d) - model.cost(&qn, np, nc, &(&u * 0.0), &e0, &d);
        let got = qp_objective(qp, &u, &e0, if with_d { &d } else { &[] });
        let scale = model.cost(&qn, np, nc, &u, &e0, &d).abs() + 1.0;
        assert!(
            (got - want).abs() < 1e-8 * scale,
            "{what} trial {trial}: the QP's objective {got:e} is not the rollout's cost difference {want:e}"
        );
    }
}

/// The configurations checked: each terminal mode, N_c = 1 (the thesis) and N_c = 3 (a held tail of 7).
fn configurations() -> Vec<MpcParams> {
    let modes = [TerminalMode::Dare, TerminalMode::Equality, TerminalMode::Soft, TerminalMode::CostOnly];
    modes
        .into_iter()
        .flat_map(|terminal| {
            [1, 3].map(|nc| MpcParams { terminal, nc, coupling: Coupling::Thesis, ..MpcParams::default() })
        })
        .collect()
}

/// Problem 3.1: Ā = I₅ ⊗ A, B̄ = W_complete ⊗ B.
#[test]
fn the_centralized_qp_is_the_cost_of_its_team_rollout() {
    for (k, params) in configurations().into_iter().enumerate() {
        let design = TestTeam::thesis(N).mpc(params).build();
        let (_, b1, _, _) = vehicle(&design);
        let w = w_matrix(true);
        let model = Model::new(&design, N, blocks(N, N, &b1, |i, j| w[(i, j)]));
        let c = CentralizedMpc::new(&design).unwrap();
        check(&format!("centralized {params:?}"), c.qp(), &model, &design, false, 0x51 + k as u64);
    }
}

/// Problem 3.4: agent i predicts e_i(h+1) = A e_i + w_ii B δu_i + d(h) (d: the neighbours' plans).
#[test]
fn every_semi_decentralized_qp_is_the_cost_of_its_own_rollout() {
    for (k, params) in configurations().into_iter().enumerate() {
        let design = TestTeam::thesis(N).mpc(params).build();
        let (_, b1, _, _) = vehicle(&design);
        let w = w_matrix(false);
        for i in 0..N {
            let model = Model::new(&design, 1, &b1 * w[(i, i)]);
            let agent = SemiDecentralizedMpc::new(&design, i).unwrap();
            check(&format!("semi agent {i} {params:?}"), agent.qp(), &model, &design, true, 0x77 + k as u64);
        }
    }
}

/// Problem 3.6: agent i's stacked model over N̄_i = {i, i − 1, i + 1} (i first, then ascending), block
/// (r, c) of B̄_i = w_{j_r j_c} B.
#[test]
fn every_decentralized_qp_is_the_cost_of_its_neighbourhood_rollout() {
    for (k, params) in configurations().into_iter().enumerate() {
        let design = TestTeam::thesis(N).mpc(params).build();
        let (_, b1, _, _) = vehicle(&design);
        let w = w_matrix(false);
        for i in 0..N {
            let mut others = [(i + N - 1) % N, (i + 1) % N];
            others.sort_unstable();
            let closed = [i, others[0], others[1]];
            let model = Model::new(&design, 3, blocks(3, 3, &b1, |r, c| w[(closed[r], closed[c])]));
            let agent = DecentralizedMpc::new(&design, i).unwrap();
            check(&format!("decentralized agent {i} {params:?}"), agent.qp(), &model, &design, true, 0x99 + k as u64);
        }
    }
}
