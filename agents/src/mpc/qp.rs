//! The MPC quadratic programme [2.34]–[2.35] and its solution by Clarabel.
//!
//! With the condensed prediction 𝓔 = f + Γ U (see [`super::prediction`]) and
//! Q̄ = blkdiag(CᵀQC, …, CᵀQC, Q_N), R̄ = blkdiag(R, …, R, (N_p − N_c + 1) R) (the held tail [3.9e] is
//! charged once per step it is applied), the cost [3.9a]/[3.24a]/[3.33a] is, up to a constant,
//!
//! ```text
//! J(U) = ½ Uᵀ H U + gᵀ U,   H = 2(Γᵀ Q̄ Γ + R̄),   g = 2 Γᵀ Q̄ f
//! ```
//!
//! (both divided by one fixed scale for conditioning), subject to the input bounds δu_min ≤ U ≤ δu_max
//! [3.9d] and, per terminal mode, the equality Ṽ_u e(N_p) = Ṽ_u (f_N + Γ_N U) = 0 [3.9f] or its exact L1
//! penalty ρ‖Ṽ_u e(N_p)‖₁ (slacks t ≥ ±Ṽ_u e(N_p), cost ρ 1ᵀt). The hessian and constraint matrices are
//! fixed for a controller's life, so each form keeps one Clarabel solver and only q and b are updated
//! per step (`update_q`, `update_b`).
//!
//! The forms with box bounds only (terminal cost, no equality: the default) are solved first by the exact
//! fast path of [`super::box_qp`]: the unconstrained minimiser when it is feasible, else a warm-started
//! active set. Clarabel stays the reference ([`QpSolverKind::Clarabel`]) and the fallback when the active
//! set gives up. Each solve says which path produced it ([`QpPath`]); the controller counts them.

use super::box_qp::{BoxPath, BoxQp};
use super::params::{QpSolverKind, TerminalMode};
use super::prediction::Prediction;
use super::terminal::TerminalCost;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};

/// Why a QP could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpError {
    /// Clarabel rejected the problem data or settings.
    #[error("QP setup failed: {0}")]
    Setup(String),
    /// The solver finished without a solution.
    #[error("{form} QP ended with status {status}")]
    Status {
        /// Which form (plain, hard, soft).
        form: &'static str,
        /// Clarabel's status.
        status: String,
    },
    /// Wrong dimensions handed to the solve.
    #[error("dimension mismatch: {0}")]
    Dimensions(String),
}

/// The fixed part of one QP form: min ½xᵀPx + qᵀx s.t. A x + s = b, s ∈ {0}^{n_eq} × ℝ₊^{n_in}.
#[derive(Debug, Clone)]
pub struct QpForm {
    /// P (symmetric; Clarabel gets its upper triangle).
    pub p: DMatrix<f64>,
    /// A: the n_eq equality rows first, then the n_in inequality rows.
    pub a: DMatrix<f64>,
    /// Number of equality rows.
    pub n_eq: usize,
}

struct PersistentQp {
    form: QpForm,
    name: &'static str,
    solver: DefaultSolver<f64>,
}

fn csc(m: &DMatrix<f64>, upper_only: bool) -> CscMatrix<f64> {
    let (rows, cols) = m.shape();
    let mut colptr = Vec::with_capacity(cols + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..cols {
        let last = if upper_only { (j + 1).min(rows) } else { rows };
        for i in 0..last {
            let v = m[(i, j)];
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(nzval.len());
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

impl PersistentQp {
    fn new(form: QpForm, name: &'static str, tight: bool) -> Result<Self, QpError> {
        let n = form.p.nrows();
        let m = form.a.nrows();
        let mut cones = Vec::new();
        if form.n_eq > 0 {
            cones.push(SupportedConeT::ZeroConeT(form.n_eq));
        }
        if m > form.n_eq {
            cones.push(SupportedConeT::NonnegativeConeT(m - form.n_eq));
        }
        let mut settings =
            DefaultSettings::<f64> { verbose: false, presolve_enable: false, ..DefaultSettings::default() };
        if tight {
            // The bound-only form: 1e-8 → 1e-12. Clarabel's default answer lies up to 1e-4 N from the exact
            // minimiser on the thesis's thrust scale, which the fast path's agreement test (1e-6 N) could not
            // tell from a bug; 1e-13 stalls (InsufficientProgress) on a zero linear term. The equality forms
            // keep the defaults: a stalled hard solve would be taken for an infeasible one.
            settings.tol_gap_abs = 1e-12;
            settings.tol_gap_rel = 1e-12;
            settings.tol_feas = 1e-12;
            settings.tol_ktratio = 1e-10;
        }
        let solver = DefaultSolver::new(
            &csc(&form.p, true),
            &vec![0.0; n],
            &csc(&form.a, false),
            &vec![0.0; m],
            &cones,
            settings,
        )
        .map_err(|e| QpError::Setup(e.to_string()))?;
        Ok(Self { form, name, solver })
    }

    fn solve(&mut self, q: &DVector<f64>, b: &DVector<f64>) -> Result<(DVector<f64>, SolverStatus), QpError> {
        if q.len() != self.form.p.nrows() || b.len() != self.form.a.nrows() {
            return Err(QpError::Dimensions(format!("q {} / b {} for the {} form", q.len(), b.len(), self.name)));
        }
        self.solver.update_q(&q.as_slice().to_vec()).map_err(|e| QpError::Setup(e.to_string()))?;
        self.solver.update_b(&b.as_slice().to_vec()).map_err(|e| QpError::Setup(e.to_string()))?;
        self.solver.solve();
        let status = self.solver.solution.status;
        Ok((DVector::from_column_slice(&self.solver.solution.x), status))
    }
}

fn solved(s: SolverStatus) -> bool {
    matches!(s, SolverStatus::Solved | SolverStatus::AlmostSolved)
}

/// Which QP form produced a solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpKind {
    /// Bounds only (terminal cost, no equality).
    Plain,
    /// Hard terminal equality [3.9f].
    Hard,
    /// Terminal equality as exact L1 penalty.
    Soft,
}

/// Which method produced a solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpPath {
    /// The unconstrained minimiser, feasible for the bounds (fast path).
    Unconstrained,
    /// The warm-started active set (fast path).
    ActiveSet,
    /// Clarabel's interior-point method.
    Clarabel,
}

impl QpSolution {
    /// Counts this solve (its path, and its check difference) in a unit's statistics.
    pub fn count_in(&self, stats: &mut crate::stats::UnitStats) {
        if let Some(d) = self.check_difference {
            stats.qp_check_difference = Some(stats.qp_check_difference.map_or(d, |m| m.max(d)));
        }
        match self.path {
            QpPath::Unconstrained => stats.qp_unconstrained += 1,
            QpPath::ActiveSet => stats.qp_active_set += 1,
            QpPath::Clarabel => stats.qp_clarabel += 1,
        }
    }
}

/// How many solves each path produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct QpPathCounts {
    /// Solves by the unconstrained minimiser.
    pub unconstrained: u64,
    /// Solves by the active set.
    pub active_set: u64,
    /// Solves by Clarabel (every solve of the equality forms, and the fast path's fallbacks).
    pub clarabel: u64,
}

impl QpPathCounts {
    fn count(&mut self, path: QpPath) {
        match path {
            QpPath::Unconstrained => self.unconstrained += 1,
            QpPath::ActiveSet => self.active_set += 1,
            QpPath::Clarabel => self.clarabel += 1,
        }
    }
}

/// The result of one MPC solve.
#[derive(Debug, Clone)]
pub struct QpSolution {
    /// U = [v(0); …; v(N_c − 1)].
    pub u: DVector<f64>,
    /// v(0 … N_p − 1), the held sequence.
    pub sequence: Vec<DVector<f64>>,
    /// The form that produced it.
    pub kind: QpKind,
    /// Whether the hard equality was infeasible (or unsolved) and the soft form was used instead.
    pub fallback: bool,
    /// ‖Ṽ_u e(N_p)‖_∞ of the solution (0 without equality).
    pub terminal_violation: f64,
    /// The method that produced it.
    pub path: QpPath,
    /// With [`QpSolverKind::Checked`]: max |u_fast − u_Clarabel| over the decision (fast-path solves only).
    pub check_difference: Option<f64>,
}

/// What an [`MpcQp`] is built from.
#[derive(Debug, Clone)]
pub struct QpSpec<'a> {
    /// The condensed prediction.
    pub pred: Prediction,
    /// State weight CᵀQC (n × n) on e(1 … N_p − 1).
    pub q_state: &'a DMatrix<f64>,
    /// Input weight (m × m) of one step.
    pub r: &'a DMatrix<f64>,
    /// Terminal cost and optional equality.
    pub terminal: TerminalCost,
    /// Per-step lower bound on v (m).
    pub lb: &'a DVector<f64>,
    /// Per-step upper bound on v (m).
    pub ub: &'a DVector<f64>,
    /// Terminal mode: only whether the equality is tried hard first matters here.
    pub mode: TerminalMode,
    /// L1 weight ρ of the softened equality.
    pub soft_penalty: f64,
    /// Whether the bound-only form tries the exact fast path first.
    pub solver: QpSolverKind,
}

/// One MPC problem: prediction, weights, bounds, terminal handling, persistent solvers.
pub struct MpcQp {
    pred: Prediction,
    scale: f64,
    lb: DVector<f64>,
    ub: DVector<f64>,
    vu: Option<DMatrix<f64>>,
    vu_gamma_n: Option<DMatrix<f64>>,
    hard_first: bool,
    soft_penalty: f64,
    plain: Option<PersistentQp>,
    hard: Option<PersistentQp>,
    soft: Option<PersistentQp>,
    /// (2 / scale) Γᵀ Q̄, so that the linear term is one product with the free response.
    g_map: DMatrix<f64>,
    /// g_map Φ with Φ = [A; A²; …; A^N_p]: the linear term of an error e(0) without known additive terms,
    /// in one product of m N_c × n (the centralized step's case: its d is empty).
    g_e0: DMatrix<f64>,
    fast: Option<BoxQp>,
    checked: bool,
    paths: QpPathCounts,
}

impl std::fmt::Debug for MpcQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MpcQp")
            .field("n", &self.pred.n())
            .field("m", &self.pred.m())
            .field("np", &self.pred.np())
            .field("nc", &self.pred.nc())
            .field("equality", &self.vu.as_ref().map(|v| v.nrows()))
            .finish()
    }
}

impl MpcQp {
    /// Builds the QP of `spec`.
    pub fn new(spec: QpSpec<'_>) -> Result<Self, QpError> {
        let QpSpec { pred, q_state, r, terminal, lb, ub, mode, soft_penalty, solver } = spec;
        let (n, m, np, nc) = (pred.n(), pred.m(), pred.np(), pred.nc());
        if q_state.shape() != (n, n) || r.shape() != (m, m) || terminal.qn.shape() != (n, n) {
            return Err(QpError::Dimensions(format!(
                "Q {:?}, R {:?}, Q_N {:?} for n = {n}, m = {m}",
                q_state.shape(),
                r.shape(),
                terminal.qn.shape()
            )));
        }
        if lb.len() != m || ub.len() != m {
            return Err(QpError::Dimensions(format!("bounds of length {}/{} for m = {m}", lb.len(), ub.len())));
        }
        if let Some(vu) = &terminal.vu
            && vu.ncols() != n
        {
            return Err(QpError::Dimensions(format!("Ṽ_u has {} columns for n = {n}", vu.ncols())));
        }
        let gamma = pred.gamma();
        let mut qbar_gamma = DMatrix::zeros(n * np, m * nc);
        for h in 0..np {
            let w = if h + 1 == np { &terminal.qn } else { q_state };
            qbar_gamma.rows_mut(h * n, n).copy_from(&(w * gamma.rows(h * n, n)));
        }
        let mut h = gamma.transpose() * &qbar_gamma;
        for c in 0..nc {
            let times = if c + 1 == nc { (np - nc + 1) as f64 } else { 1.0 };
            let mut blk = h.view_mut((c * m, c * m), (m, m));
            blk += r * times;
        }
        let h = (&h + h.transpose()) * 0.5;
        let scale = h.abs().max().max(f64::MIN_POSITIVE);
        let p = &h * (2.0 / scale);
        let lb_all = DVector::from_fn(m * nc, |i, _| lb[i % m]);
        let ub_all = DVector::from_fn(m * nc, |i, _| ub[i % m]);
        let bounds = {
            let id = DMatrix::<f64>::identity(m * nc, m * nc);
            let mut a = DMatrix::zeros(2 * m * nc, m * nc);
            a.rows_mut(0, m * nc).copy_from(&id);
            a.rows_mut(m * nc, m * nc).copy_from(&(-id));
            a
        };
        let vu_gamma_n = terminal.vu.as_ref().map(|vu| vu * pred.gamma_terminal());
        let hard_first = mode == TerminalMode::Equality;
        let (mut plain, mut hard, mut soft, mut fast) = (None, None, None, None);
        match &vu_gamma_n {
            None => {
                if solver != QpSolverKind::Clarabel {
                    fast = BoxQp::new(&p, &lb_all, &ub_all);
                }
                plain = Some(PersistentQp::new(QpForm { p: p.clone(), a: bounds.clone(), n_eq: 0 }, "plain", true)?)
            }
            Some(vg) => {
                let r_eq = vg.nrows();
                let nu = m * nc;
                if hard_first {
                    let mut a = DMatrix::zeros(r_eq + 2 * nu, nu);
                    a.rows_mut(0, r_eq).copy_from(vg);
                    a.rows_mut(r_eq, 2 * nu).copy_from(&bounds);
                    hard = Some(PersistentQp::new(QpForm { p: p.clone(), a, n_eq: r_eq }, "hard", false)?);
                }
                let mut ps = DMatrix::zeros(nu + r_eq, nu + r_eq);
                ps.view_mut((0, 0), (nu, nu)).copy_from(&p);
                let mut a = DMatrix::zeros(2 * r_eq + 2 * nu, nu + r_eq);
                let id_r = DMatrix::<f64>::identity(r_eq, r_eq);
                a.view_mut((0, 0), (r_eq, nu)).copy_from(vg);
                a.view_mut((0, nu), (r_eq, r_eq)).copy_from(&(-&id_r));
                a.view_mut((r_eq, 0), (r_eq, nu)).copy_from(&(-vg));
                a.view_mut((r_eq, nu), (r_eq, r_eq)).copy_from(&(-&id_r));
                a.view_mut((2 * r_eq, 0), (2 * nu, nu)).copy_from(&bounds);
                soft = Some(PersistentQp::new(QpForm { p: ps, a, n_eq: 0 }, "soft", false)?);
            }
        }
        let g_map = qbar_gamma.transpose() * (2.0 / scale);
        // Horner: Σ_h G_h A^{h+1} = ((G_{N_p−1} A + G_{N_p−2}) A + …) A.
        let mut g_e0 = DMatrix::zeros(g_map.nrows(), n);
        for h in (0..np).rev() {
            g_e0 += g_map.columns(h * n, n);
            g_e0 = &g_e0 * pred.a();
        }
        Ok(Self {
            pred,
            scale,
            lb: lb_all,
            ub: ub_all,
            vu: terminal.vu,
            vu_gamma_n,
            hard_first,
            soft_penalty,
            plain,
            hard,
            soft,
            g_map,
            g_e0,
            fast,
            checked: solver == QpSolverKind::Checked,
            paths: QpPathCounts::default(),
        })
    }

    /// How many solves each path has produced so far.
    pub fn path_counts(&self) -> QpPathCounts {
        self.paths
    }

    /// Whether the bound-only fast path is in use.
    pub fn has_fast_path(&self) -> bool {
        self.fast.is_some()
    }

    /// The prediction.
    pub fn prediction(&self) -> &Prediction {
        &self.pred
    }

    /// The fixed data of a form, if this problem has it.
    pub fn form(&self, kind: QpKind) -> Option<&QpForm> {
        match kind {
            QpKind::Plain => self.plain.as_ref(),
            QpKind::Hard => self.hard.as_ref(),
            QpKind::Soft => self.soft.as_ref(),
        }
        .map(|p| &p.form)
    }

    /// The per-step vectors (q, b) of a form for e(0) and the known additive terms d.
    pub fn vectors(&self, kind: QpKind, e0: &DVector<f64>, d: &[DVector<f64>]) -> (DVector<f64>, DVector<f64>) {
        let f = self.pred.free_response(e0, d);
        let g = &self.g_map * &f;
        let bounds = {
            let nu = self.lb.len();
            let mut b = DVector::zeros(2 * nu);
            b.rows_mut(0, nu).copy_from(&self.ub);
            b.rows_mut(nu, nu).copy_from(&(-&self.lb));
            b
        };
        let n = self.pred.n();
        let f_n = f.rows((self.pred.np() - 1) * n, n).into_owned();
        match (kind, &self.vu) {
            (QpKind::Hard, Some(vu)) => {
                let rhs = -(vu * &f_n);
                let mut b = DVector::zeros(rhs.len() + bounds.len());
                b.rows_mut(0, rhs.len()).copy_from(&rhs);
                b.rows_mut(rhs.len(), bounds.len()).copy_from(&bounds);
                (g, b)
            }
            (QpKind::Soft, Some(vu)) => {
                let rhs = vu * &f_n;
                let r_eq = rhs.len();
                let mut q = DVector::zeros(g.len() + r_eq);
                q.rows_mut(0, g.len()).copy_from(&g);
                q.rows_mut(g.len(), r_eq).fill(self.soft_penalty / self.scale);
                let mut b = DVector::zeros(2 * r_eq + bounds.len());
                b.rows_mut(0, r_eq).copy_from(&(-&rhs));
                b.rows_mut(r_eq, r_eq).copy_from(&rhs);
                b.rows_mut(2 * r_eq, bounds.len()).copy_from(&bounds);
                (q, b)
            }
            _ => (g, bounds),
        }
    }

    /// The minimiser without the input bounds, as the full input sequence v(0 … N_p − 1): the linear law the
    /// QP applies while no bound is active. The plain form solves P x = −q; with a terminal equality (hard,
    /// or soft, whose exact penalty gives the same point while the equality is feasible) the KKT system
    /// [P Aᵀ; A 0] of the equality. Used by the design-time closed-loop checks.
    pub fn unconstrained(&self, e0: &DVector<f64>, d: &[DVector<f64>]) -> Option<Vec<DVector<f64>>> {
        self.unconstrained_decision(e0, d).map(|x| self.pred.expand(&x))
    }

    /// As [`MpcQp::unconstrained`], the decision U itself (N_c input blocks).
    pub fn unconstrained_decision(&self, e0: &DVector<f64>, d: &[DVector<f64>]) -> Option<DVector<f64>> {
        let f = self.pred.free_response(e0, d);
        let g = &self.g_map * &f;
        let nu = g.len();
        let p = match (&self.plain, &self.hard, &self.soft) {
            (Some(q), _, _) | (None, Some(q), _) => q.form.p.view((0, 0), (nu, nu)).into_owned(),
            (None, None, Some(q)) => q.form.p.view((0, 0), (nu, nu)).into_owned(),
            _ => return None,
        };
        let x = match (&self.vu, &self.vu_gamma_n) {
            (Some(vu), Some(vg)) => {
                let n = self.pred.n();
                let f_n = f.rows((self.pred.np() - 1) * n, n).into_owned();
                let r_eq = vg.nrows();
                let mut kkt = DMatrix::zeros(nu + r_eq, nu + r_eq);
                kkt.view_mut((0, 0), (nu, nu)).copy_from(&p);
                kkt.view_mut((0, nu), (nu, r_eq)).copy_from(&vg.transpose());
                kkt.view_mut((nu, 0), (r_eq, nu)).copy_from(vg);
                let mut rhs = DVector::zeros(nu + r_eq);
                rhs.rows_mut(0, nu).copy_from(&(-&g));
                rhs.rows_mut(nu, r_eq).copy_from(&(-(vu * &f_n)));
                // The equality may have dependent rows (Ṽ_u Γ_N of less than full row rank): least squares.
                let sol = kkt.svd(true, true).solve(&rhs, 1e-12).ok()?;
                sol.rows(0, nu).into_owned()
            }
            _ => p.cholesky()?.solve(&(-&g)),
        };
        Some(x)
    }

    fn run(&mut self, kind: QpKind, e0: &DVector<f64>, d: &[DVector<f64>]) -> Result<(DVector<f64>, bool), QpError> {
        let (q, b) = self.vectors(kind, e0, d);
        let qp = match kind {
            QpKind::Plain => self.plain.as_mut(),
            QpKind::Hard => self.hard.as_mut(),
            QpKind::Soft => self.soft.as_mut(),
        }
        .ok_or_else(|| QpError::Setup(format!("this problem has no {kind:?} form")))?;
        let (x, status) = qp.solve(&q, &b)?;
        if solved(status) {
            Ok((x, true))
        } else if kind == QpKind::Hard {
            Ok((x, false))
        } else {
            Err(QpError::Status { form: qp.name, status: format!("{status:?}") })
        }
    }

    /// Solves for e(0) with the known additive terms d(0 … N_p − 1): the hard equality first when the mode
    /// asks for it, the exact-penalty form on failure (flagged `fallback`).
    pub fn solve(&mut self, e0: &DVector<f64>, d: &[DVector<f64>]) -> Result<QpSolution, QpError> {
        let n = self.pred.n();
        if e0.len() != n || d.iter().any(|v| v.len() != n) {
            return Err(QpError::Dimensions(format!("e(0) of length {} for n = {n}", e0.len())));
        }
        if e0.iter().chain(d.iter().flat_map(|v| v.iter())).any(|v| !v.is_finite()) {
            return Err(QpError::Dimensions("e(0) or the known inputs are not finite".into()));
        }
        let nu = self.lb.len();
        if let Some(fast) = self.fast.as_mut() {
            let g = if d.is_empty() { &self.g_e0 * e0 } else { &self.g_map * self.pred.free_response(e0, d) };
            if let Some((u, path)) = fast.solve(&g) {
                let path = match path {
                    BoxPath::Unconstrained => QpPath::Unconstrained,
                    BoxPath::ActiveSet { .. } => QpPath::ActiveSet,
                };
                self.paths.count(path);
                let check_difference = if self.checked {
                    let (x, _) = self.run(QpKind::Plain, e0, d)?;
                    Some(DVector::from_fn(nu, |i, _| x[i].clamp(self.lb[i], self.ub[i]) - u[i]).amax())
                } else {
                    None
                };
                return Ok(QpSolution {
                    check_difference,
                    sequence: self.pred.expand(&u),
                    u,
                    kind: QpKind::Plain,
                    fallback: false,
                    terminal_violation: 0.0,
                    path,
                });
            }
        }
        self.paths.count(QpPath::Clarabel);
        let (x, kind, fallback) = if self.vu.is_none() {
            (self.run(QpKind::Plain, e0, d)?.0, QpKind::Plain, false)
        } else if self.hard_first {
            match self.run(QpKind::Hard, e0, d)? {
                (x, true) => (x, QpKind::Hard, false),
                (_, false) => (self.run(QpKind::Soft, e0, d)?.0, QpKind::Soft, true),
            }
        } else {
            (self.run(QpKind::Soft, e0, d)?.0, QpKind::Soft, false)
        };
        // Clip interior-point round-off onto the box so the command never exceeds the saturation limits.
        let u = DVector::from_fn(nu, |i, _| x[i].clamp(self.lb[i], self.ub[i]));
        let terminal_violation = match (&self.vu_gamma_n, &self.vu) {
            (Some(vg), Some(vu)) => {
                let f = self.pred.free_response(e0, d);
                let f_n = f.rows((self.pred.np() - 1) * n, n);
                (vg * &u + vu * f_n).abs().max()
            }
            _ => 0.0,
        };
        Ok(QpSolution {
            sequence: self.pred.expand(&u),
            u,
            kind,
            fallback,
            terminal_violation,
            path: QpPath::Clarabel,
            check_difference: None,
        })
    }
}

#[cfg(test)]
mod oracle;
#[cfg(test)]
mod tests;
