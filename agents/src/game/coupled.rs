//! N-player discrete linear-quadratic dynamic games and their feedback Nash equilibria (thesis §2.5.2).
//!
//! ```text
//! x(k+1) = A x(k) + Σ_i B_i u_i(k)                                                      [2.40]
//! J_i = Σ_k x(k)ᵀ Q_i x(k) + u_i(k)ᵀ R_i u_i(k)                                         [2.41]
//! (B_iᵀ P_i B_i + R_i) K_i + B_iᵀ P_i Σ_{j≠i} B_j K_j = B_iᵀ P_i A                      [2.48]
//! P_i = (A − Σ_j B_j K_j)ᵀ P_i (A − Σ_j B_j K_j) + Q_i + K_iᵀ R_i K_i,  u_i = −K_i x     [2.49], [2.50]
//! ```
//!
//! Two solvers, neither needing a stabilising start:
//!
//! * [`solve_nash`] — the backward coupled-Riccati recursion: start from P_i = Q_i (the one-stage game), solve the
//!   linear gain equations [2.48] for all K_i at once, update every P_i by [2.49], repeat until the P_i stop
//!   changing. This is the feedback Nash equilibrium of the finite-horizon game with the horizon growing, so
//!   each iterate is a meaningful game solution; its fixed point solves Theorem 2.2's equations. [`solve_nash_from`]
//!   starts from a previous design instead (a redesign after a fault).
//! * [`solve_nash_best_response`] — Jacobi best responses: every player solves the single DARE of
//!   (A − Σ_{j≠i} B_j K_j, B_i, Q_i, R_i) with the others' last gains fixed, from a given start (e.g. each
//!   player's own-error LQR gain). This is the iteration the semi-decentralized protocol distributes.
//!
//! Both report the iteration count (t_Iter of Tables 3.7–3.8) and check the result stabilises A − Σ B_j K_j.

use super::anderson::Anderson;
pub use super::error::GameError;
use super::lyapunov::dlyap;
use super::symmetry::{Classes, GameMatrices};
use crate::riccati::{self, spectral_radius};
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// Iteration controls.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SolverOptions {
    /// Relative change of the iterates at which the iteration stops.
    pub tolerance: f64,
    /// Iteration budget.
    pub max_iter: usize,
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self { tolerance: 1e-10, max_iter: 5000 }
    }
}

/// An N-player LQ game [2.40]–[2.41].
#[derive(Debug, Clone, PartialEq)]
pub struct LqGame {
    /// A (n × n).
    pub a: DMatrix<f64>,
    /// B_i (n × m_i) of every player.
    pub b: Vec<DMatrix<f64>>,
    /// Q_i ⪰ 0 (n × n).
    pub q: Vec<DMatrix<f64>>,
    /// R_i ≻ 0 (m_i × m_i).
    pub r: Vec<DMatrix<f64>>,
}

/// A feedback Nash equilibrium.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NashSolution {
    /// K_i of every player (u_i = −K_i x).
    pub k: Vec<DMatrix<f64>>,
    /// P_i of every player.
    pub p: Vec<DMatrix<f64>>,
    /// Iterations used (t_Iter).
    pub iterations: usize,
    /// Spectral radius of A − Σ B_j K_j.
    pub spectral_radius: f64,
}

impl LqGame {
    /// A, B_i, Q_i, R_i as [`GameMatrices`] (what the players' symmetry is read from).
    pub fn matrices(&self) -> GameMatrices<'_> {
        GameMatrices { a: &self.a, b: &self.b, q: &self.q, r: &self.r }
    }

    /// Number of players.
    pub fn players(&self) -> usize {
        self.b.len()
    }

    /// Checks sizes and R_i ≻ 0.
    pub fn validate(&self) -> Result<(), GameError> {
        let n = self.a.nrows();
        let np = self.players();
        if self.a.ncols() != n || np == 0 || self.q.len() != np || self.r.len() != np {
            return Err(GameError::Dimensions(format!(
                "A {:?}, {} B, {} Q, {} R",
                self.a.shape(),
                np,
                self.q.len(),
                self.r.len()
            )));
        }
        for i in 0..np {
            let m = self.b[i].ncols();
            if self.b[i].nrows() != n || self.q[i].shape() != (n, n) || self.r[i].shape() != (m, m) {
                return Err(GameError::Dimensions(format!(
                    "player {i}: B {:?}, Q {:?}, R {:?} with n = {n}",
                    self.b[i].shape(),
                    self.q[i].shape(),
                    self.r[i].shape()
                )));
            }
            if self.r[i].clone().cholesky().is_none() {
                return Err(GameError::RNotPositiveDefinite(i));
            }
        }
        Ok(())
    }

    /// A − Σ_{j ∉ skip} B_j K_j.
    pub fn closed_loop_without(&self, k: &[DMatrix<f64>], skip: Option<usize>) -> DMatrix<f64> {
        let mut acl = self.a.clone();
        for (j, (b, kj)) in self.b.iter().zip(k).enumerate() {
            if Some(j) != skip {
                acl -= b * kj;
            }
        }
        acl
    }

    /// A − Σ_j B_j K_j.
    pub fn closed_loop(&self, k: &[DMatrix<f64>]) -> DMatrix<f64> {
        self.closed_loop_without(k, None)
    }

    /// The offsets of the players' inputs in the stacked input, and its size.
    fn offsets(&self) -> (Vec<usize>, usize) {
        let mut offs = Vec::with_capacity(self.players());
        let mut total = 0;
        for b in &self.b {
            offs.push(total);
            total += b.ncols();
        }
        (offs, total)
    }

    /// B̄ = [B_1 … B_N].
    fn stacked_b(&self, offs: &[usize], mt: usize) -> DMatrix<f64> {
        let mut bbar = DMatrix::zeros(self.a.nrows(), mt);
        for (b, &o) in self.b.iter().zip(offs) {
            bbar.columns_mut(o, b.ncols()).copy_from(b);
        }
        bbar
    }

    /// B_iᵀ P_i of every player stacked ([m_1; …; m_N] × n).
    fn stacked_btp(&self, p: &[DMatrix<f64>], offs: &[usize], mt: usize) -> DMatrix<f64> {
        let mut btp = DMatrix::zeros(mt, self.a.nrows());
        for (i, b) in self.b.iter().enumerate() {
            btp.rows_mut(offs[i], b.ncols()).copy_from(&(b.transpose() * &p[i]));
        }
        btp
    }

    /// The stacked linear system of [2.48]: block (i, j) = B_iᵀ P_i B_j + δ_ij R_i, right side B_iᵀ P_i A. Row
    /// block i is (B_iᵀ P_i) B̄, so the whole system is two products with the stacked B_iᵀ P_i (`btp`).
    fn gain_system_of(&self, btp: DMatrix<f64>, offs: &[usize]) -> (DMatrix<f64>, DMatrix<f64>) {
        let mut m = &btp * self.stacked_b(offs, btp.nrows());
        for (i, r) in self.r.iter().enumerate() {
            let mut blk = m.view_mut((offs[i], offs[i]), r.shape());
            blk += r;
        }
        let rhs = btp * &self.a;
        (m, rhs)
    }

    fn gain_system(&self, p: &[DMatrix<f64>]) -> (DMatrix<f64>, DMatrix<f64>, Vec<usize>) {
        let (offs, mt) = self.offsets();
        let (m, rhs) = self.gain_system_of(self.stacked_btp(p, &offs, mt), &offs);
        (m, rhs, offs)
    }

    /// Solves [2.48] for the stacked gain K̄ = [K_1; …; K_N] given the P_i (None if the system is singular).
    fn stacked_gains(&self, p: &[DMatrix<f64>]) -> Option<(DMatrix<f64>, Vec<usize>)> {
        let (m, rhs, offs) = self.gain_system(p);
        let k = m.lu().solve(&rhs)?;
        k.iter().all(|v| v.is_finite()).then_some((k, offs))
    }

    /// Solves [2.48] for every K_i given the P_i (None if the system is singular).
    pub fn gains_from(&self, p: &[DMatrix<f64>]) -> Option<Vec<DMatrix<f64>>> {
        let (k, offs) = self.stacked_gains(p)?;
        Some(self.b.iter().zip(offs).map(|(b, o)| k.rows(o, b.ncols()).into_owned()).collect())
    }

    /// The gains K_i and A − B̄ K̄ (one product for the whole closed loop) from the P_i of the players
    /// `set` holds (every player, or one a class of the players' symmetry).
    fn gains_and_closed_loop(&self, set: &PlayerSet, p: &[DMatrix<f64>]) -> Option<(Vec<DMatrix<f64>>, DMatrix<f64>)> {
        let (offs, mt) = self.offsets();
        let btp = match &set.classes {
            None => self.stacked_btp(p, &offs, mt),
            Some(c) => {
                let mut btp = DMatrix::zeros(mt, self.a.nrows());
                for (slot, &r) in set.who.iter().enumerate() {
                    btp.rows_mut(offs[r], self.b[r].ncols()).copy_from(&(self.b[r].transpose() * &p[slot]));
                }
                for i in 0..self.players() {
                    let r = c.rep(i);
                    if r != i {
                        // B_iᵀ P_i = B_rᵀ T P_r T T = (B_rᵀ P_r) T: row block r with its columns swapped.
                        let from = btp.rows(offs[r], self.b[r].ncols()).into_owned();
                        let mut to = btp.rows_mut(offs[i], self.b[i].ncols());
                        for x in 0..self.a.nrows() {
                            to.column_mut(x).copy_from(&from.column(c.swap_index(x, r, i)));
                        }
                    }
                }
                btp
            }
        };
        let (m, rhs) = self.gain_system_of(btp, &offs);
        let k = m.lu().solve(&rhs)?;
        if !k.iter().all(|v| v.is_finite()) {
            return None;
        }
        let acl = &self.a - self.stacked_b(&offs, k.nrows()) * &k;
        Some((self.b.iter().zip(offs).map(|(b, o)| k.rows(o, b.ncols()).into_owned()).collect(), acl))
    }

    /// Relative residuals of [2.48] (‖M K − rhs‖ / max(1, ‖rhs‖)) and [2.49] (max_i ‖…‖ / max(1, ‖P_i‖)).
    pub fn residuals(&self, k: &[DMatrix<f64>], p: &[DMatrix<f64>]) -> (f64, f64) {
        let (m, rhs, offs) = self.gain_system(p);
        let mut stacked = DMatrix::zeros(rhs.nrows(), rhs.ncols());
        for (kj, o) in k.iter().zip(&offs) {
            stacked.view_mut((*o, 0), kj.shape()).copy_from(kj);
        }
        let r48 = (&m * stacked - &rhs).abs().max() / rhs.abs().max().max(1.0);
        let acl = self.closed_loop(k);
        let r49 = (0..self.players())
            .map(|i| {
                let res = acl.transpose() * &p[i] * &acl + &self.q[i] + k[i].transpose() * &self.r[i] * &k[i] - &p[i];
                res.abs().max() / p[i].abs().max().max(1.0)
            })
            .fold(0.0, f64::max);
        (r48, r49)
    }

    /// P_i of fixed strategies K (the Lyapunov reading of [2.49]); its trace is the expected cost of player i.
    pub fn cost_matrix(&self, i: usize, k: &[DMatrix<f64>]) -> Result<DMatrix<f64>, GameError> {
        let s = &self.q[i] + k[i].transpose() * &self.r[i] * &k[i];
        dlyap(&self.closed_loop(k), &s)
    }

    /// Every player's expected cost tr(P_i) of fixed strategies K in one Lyapunov solve
    /// ([`super::lyapunov::expected_costs`]), where [`LqGame::cost_matrix`] would solve one per player.
    pub fn expected_costs(&self, k: &[DMatrix<f64>]) -> Result<Vec<f64>, GameError> {
        let s: Vec<_> = (0..self.players()).map(|i| (&self.q[i], &self.r[i], &k[i])).collect();
        super::lyapunov::expected_costs(&self.closed_loop(k), &s)
    }

    /// Σ_i c_i P_i of fixed strategies K in one Lyapunov solve: every P_i solves X = A_clᵀ X A_cl + S_i with
    /// the same A_cl, and the equation is linear in S, so the weighted sum solves it for Σ_i c_i S_i.
    pub fn weighted_cost_matrix(&self, weights: &[f64], k: &[DMatrix<f64>]) -> Result<DMatrix<f64>, GameError> {
        let n = self.a.nrows();
        let mut s = DMatrix::zeros(n, n);
        for (i, &c) in weights.iter().enumerate().filter(|(_, c)| **c != 0.0) {
            s += (&self.q[i] + k[i].transpose() * &self.r[i] * &k[i]) * c;
        }
        dlyap(&self.closed_loop(k), &s)
    }

    /// Player i's best response to the others' gains: the DARE of (A − Σ_{j≠i} B_j K_j, B_i, Q_i, R_i).
    pub fn best_response(
        &self,
        i: usize,
        k: &[DMatrix<f64>],
        opts: &SolverOptions,
    ) -> Result<riccati::DareSolution, GameError> {
        let a_i = self.closed_loop_without(k, Some(i));
        riccati::dare(&a_i, &self.b[i], &self.q[i], &self.r[i], opts.tolerance.min(1e-12), 200)
            .map_err(|source| GameError::BestResponse { player: i, source })
    }
}

/// max_i ‖new_i − old_i‖_max / ‖new_i‖_max, in one pass without temporaries.
fn rel_change(new: &[DMatrix<f64>], old: &[DMatrix<f64>]) -> f64 {
    new.iter()
        .zip(old)
        .map(|(a, b)| {
            let (d, m) =
                a.iter().zip(b.iter()).fold((0.0f64, 0.0f64), |(d, m), (x, y)| (d.max((x - y).abs()), m.max(x.abs())));
            d / m.max(f64::MIN_POSITIVE)
        })
        .fold(0.0, f64::max)
}

/// One step of [2.49] for the players `who` (their P_i in `p`, in `who`'s order): A_clᵀ P_i A_cl + Q_i +
/// K_iᵀ R_i K_i, symmetrised, in `who`'s order. The products with A_cl are batched over the players, [P_1; …; P_N] A_cl and then
/// A_clᵀ [X_1 … X_N]: two products of N n × n blocks run the blocked kernel far better than 2N small ones
/// (an explicit A_clᵀ, since `tr_mul` does not).
fn riccati_steps(
    game: &LqGame,
    acl: &DMatrix<f64>,
    p: &[DMatrix<f64>],
    k: &[DMatrix<f64>],
    who: &[usize],
) -> Vec<DMatrix<f64>> {
    let (n, np) = (acl.nrows(), who.len());
    let mut tall = DMatrix::zeros(np * n, n);
    for (row, pi) in p.iter().enumerate() {
        tall.rows_mut(row * n, n).copy_from(pi);
    }
    let x = tall * acl;
    let mut wide = DMatrix::zeros(n, np * n);
    for row in 0..np {
        wide.columns_mut(row * n, n).copy_from(&x.rows(row * n, n));
    }
    let y = acl.transpose() * wide;
    who.iter()
        .enumerate()
        .map(|(row, &i)| {
            let mut pi = y.columns(row * n, n).into_owned();
            pi += &game.q[i];
            pi += k[i].transpose() * (&game.r[i] * &k[i]);
            for c in 0..n {
                for r in 0..c {
                    let v = 0.5 * (pi[(r, c)] + pi[(c, r)]);
                    pi[(r, c)] = v;
                    pi[(c, r)] = v;
                }
            }
            pi
        })
        .collect()
}

/// The players whose P_i the recursion carries: every one, or one a class of the players' symmetry
/// ([`Classes`]), with the weight √(class size) that makes the acceleration's least squares over the
/// representatives the same as over every player.
struct PlayerSet {
    classes: Option<Classes>,
    who: Vec<usize>,
    weight: Vec<f64>,
}

impl PlayerSet {
    fn new(players: usize, classes: Option<Classes>) -> Self {
        match classes {
            None => Self { classes: None, who: (0..players).collect(), weight: vec![1.0; players] },
            Some(c) => {
                let who = c.representatives();
                let weight = who.iter().map(|&r| (c.class_size(r) as f64).sqrt()).collect();
                Self { classes: Some(c), who, weight }
            }
        }
    }

    /// The carried P_i of a full set.
    fn pick(&self, p: Vec<DMatrix<f64>>) -> Vec<DMatrix<f64>> {
        if self.classes.is_none() {
            return p;
        }
        self.who.iter().map(|&r| p[r].clone()).collect()
    }

    /// The full set from the carried P_i.
    fn expand(&self, carried: Vec<DMatrix<f64>>) -> Vec<DMatrix<f64>> {
        let Some(c) = &self.classes else { return carried };
        let mut p = vec![DMatrix::zeros(0, 0); c.players()];
        for (&r, pr) in self.who.iter().zip(carried) {
            p[r] = pr;
        }
        c.fill(&mut p);
        p
    }

    /// The carried P_i, weighted, one after another (column-major): the vector the acceleration works on.
    fn stack(&self, p: &[DMatrix<f64>]) -> DVector<f64> {
        DVector::from_iterator(
            p.iter().map(|pi| pi.len()).sum(),
            p.iter().zip(&self.weight).flat_map(|(pi, w)| pi.iter().map(move |v| v * w)),
        )
    }

    fn unstack(&self, v: &DVector<f64>, p: &mut [DMatrix<f64>]) {
        let mut at = 0;
        for (pi, w) in p.iter_mut().zip(&self.weight) {
            let len = pi.len();
            pi.iter_mut().zip(&v.as_slice()[at..at + len]).for_each(|(x, y)| *x = y / w);
            at += len;
        }
    }
}

/// How many past steps the Anderson acceleration of the recursion mixes.
pub const ANDERSON_DEPTH: usize = 8;
/// Relative change below which the acceleration starts: near the recursion's limit, so that it speeds the
/// recursion towards the fixed point the recursion itself approaches (the coupled equations have other,
/// spurious solutions, such as P = −1/3 of x⁺ = 2x with no control, that a secant method started far away
/// could find).
pub const ANDERSON_START: f64 = 5e-2;

/// Feedback Nash equilibrium from P_i = Q_i (the one-stage game): see [`solve_nash_from`].
pub fn solve_nash(game: &LqGame, opts: &SolverOptions) -> Result<NashSolution, GameError> {
    solve_nash_from(game, game.q.clone(), opts)
}

/// Feedback Nash equilibrium of Theorem 2.2 by the backward coupled-Riccati recursion from the start `p` (one
/// P_i per player: Q_i, or a previous design when the game changed a little, as after a fault). Each
/// iteration solves [2.48] for the gains of the current P_i and takes one step of [2.49],
/// P_i ← A_clᵀ P_i A_cl + Q_i + K_iᵀ R_i K_i, until that step changes the P_i by at most the tolerance (relative);
/// `iterations` counts the steps (t_Iter).
///
/// The recursion converges linearly at about ρ(A_cl)² a step (0.76 on the thesis's 5-vehicle game: 89 steps
/// to 1e-10). Once its steps are below [`ANDERSON_START`] the next iterate is the [`Anderson`] mix of the
/// last [`ANDERSON_DEPTH`] steps instead of the plain step: the same fixed point and stopping test, in about
/// half the steps (47 on that game).
///
/// Players the game cannot tell apart ([`Classes`]: identical, equally pinned vehicles of the complete
/// graph) share one Riccati step, permuted: on the centralized team game that is one step a class instead of
/// one a player, and the same iterates.
pub fn solve_nash_from(game: &LqGame, p: Vec<DMatrix<f64>>, opts: &SolverOptions) -> Result<NashSolution, GameError> {
    recursion(game, p, opts, ANDERSON_DEPTH, true)
}

/// [`solve_nash_from`] with `depth` past steps mixed (0: the plain recursion, the tests' reference) and the
/// players' symmetry used or not (`symmetry = false`: every player's step computed, the tests' reference).
pub(crate) fn recursion(
    game: &LqGame,
    p: Vec<DMatrix<f64>>,
    opts: &SolverOptions,
    depth: usize,
    symmetry: bool,
) -> Result<NashSolution, GameError> {
    game.validate()?;
    let n = game.a.nrows();
    if p.len() != game.players() || p.iter().any(|pi| pi.shape() != (n, n)) {
        return Err(GameError::Dimensions(format!(
            "{} start matrices for {} players of {n} states",
            p.len(),
            game.players()
        )));
    }
    // The symmetry is used only from a start that has it (P_i = Q_i always does; a warm start may not).
    let classes = if symmetry { Classes::of(game.matrices()).filter(|c| c.holds_for(&p)) } else { None };
    let set = PlayerSet::new(game.players(), classes);
    let mut p = set.pick(p);
    let mut change = f64::INFINITY;
    let mut acc = Anderson::new(depth);
    for it in 1..=opts.max_iter {
        let (k, acl) = game.gains_and_closed_loop(&set, &p).ok_or(GameError::Singular(it))?;
        let next = riccati_steps(game, &acl, &p, &k, &set.who);
        change = rel_change(&next, &p);
        if next.iter().any(|m| m.iter().any(|v| !v.is_finite())) {
            return Err(GameError::NotConverged { iterations: it, change: f64::INFINITY });
        }
        if change <= opts.tolerance {
            let p = set.expand(next);
            let k = game.gains_from(&p).ok_or(GameError::Singular(it))?;
            let rho = spectral_radius(&game.closed_loop(&k));
            if rho >= 1.0 || rho.is_nan() {
                return Err(GameError::NotStabilising(rho));
            }
            return Ok(NashSolution { k, p, iterations: it, spectral_radius: rho });
        }
        if change > ANDERSON_START {
            p = next;
        } else {
            let mixed = acc.next(&set.stack(&p), &set.stack(&next));
            set.unstack(&mixed, &mut p);
        }
    }
    Err(GameError::NotConverged { iterations: opts.max_iter, change })
}

/// Feedback Nash equilibrium by Jacobi best-response DAREs from `initial` gains (one per player).
/// `iterations` counts rounds; the DAREs' own doubling steps are not included.
pub fn solve_nash_best_response(
    game: &LqGame,
    initial: Vec<DMatrix<f64>>,
    opts: &SolverOptions,
) -> Result<NashSolution, GameError> {
    game.validate()?;
    if initial.len() != game.players() {
        return Err(GameError::Dimensions(format!("{} initial gains for {} players", initial.len(), game.players())));
    }
    let mut k = initial;
    let mut change = f64::INFINITY;
    for it in 1..=opts.max_iter {
        let sols = (0..game.players()).map(|i| game.best_response(i, &k, opts)).collect::<Result<Vec<_>, _>>()?;
        let next: Vec<DMatrix<f64>> = sols.iter().map(|s| s.k.clone()).collect();
        change = rel_change(&next, &k);
        k = next;
        if change <= opts.tolerance {
            let rho = spectral_radius(&game.closed_loop(&k));
            if rho >= 1.0 || rho.is_nan() {
                return Err(GameError::NotStabilising(rho));
            }
            let p = (0..game.players()).map(|i| game.cost_matrix(i, &k)).collect::<Result<Vec<_>, _>>()?;
            return Ok(NashSolution { k, p, iterations: it, spectral_radius: rho });
        }
    }
    Err(GameError::NotConverged { iterations: opts.max_iter, change })
}
