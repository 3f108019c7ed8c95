//! Cooperative game: Pareto-efficient control on the α-weighted team cost and the Nash bargaining solution
//! (thesis §2.5.1, §3.2.3).
//!
//! ```text
//! J_c = Σ_i α_i J_i,  α ∈ Λ = {α ≥ 0, Σ α_i = 1}                                            [3.15]
//! K̄(α) = (blkdiag(α_i R_i) + B̄ᵀ P̄ B̄)⁻¹ B̄ᵀ P̄ Ā,  B̄ = [B̄_1 … B̄_N]                           [3.17]–[3.18]
//! P̄(α) = Σ_i α_i C̄ᵀQ̄_iC̄ + K̄ᵀ blkdiag(α_i R_i) K̄ + (Ā − B̄K̄)ᵀ P̄ (Ā − B̄K̄)                 [3.19]
//! ```
//!
//! [3.18]–[3.19] are the single DARE of (Ā, B̄, Σ α_i Q_i, blkdiag(α_i R_i)) (Remark 3.3), solved by
//! [`crate::riccati::dare`]; the row blocks of its gain are the K̄_i(α). Algorithm 3.1 then searches α for the
//! N-solution [2.45]–[2.46] against the threat point J^d of the non-cooperative game (Remark 3.4).
//! Costs are compared as expected costs tr(P_i) (x(0) with identity covariance; see [`super::lyapunov`]).

use super::coupled::{GameError, LqGame, SolverOptions};
use crate::riccati;
use nalgebra::DMatrix;
use serde::Serialize;

/// Step of Algorithm 3.1's weight correction (line 3) and its termination threshold (line 6).
pub const ALGORITHM_3_1_STEP: f64 = 0.01;
/// Smallest weight α_i kept (α_i R_i must stay positive definite).
pub const ALPHA_MIN: f64 = 1e-4;

/// The Pareto-efficient solution for one α.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParetoSolution {
    /// α.
    pub alpha: Vec<f64>,
    /// K̄_i(α) of every player.
    pub k: Vec<DMatrix<f64>>,
    /// P̄(α).
    pub p: DMatrix<f64>,
    /// Individual expected costs J_i(α) = tr(P_i(K̄(α))).
    pub costs: Vec<f64>,
    /// DARE doubling iterations.
    pub iterations: usize,
    /// Spectral radius of Ā − Σ B̄_j K̄_j(α).
    pub spectral_radius: f64,
}

/// Solves [3.17]–[3.19] for weights α.
pub fn pareto(game: &LqGame, alpha: &[f64], opts: &SolverOptions) -> Result<ParetoSolution, GameError> {
    game.validate()?;
    let np = game.players();
    if alpha.len() != np {
        return Err(GameError::Dimensions(format!("{} weights for {np} players", alpha.len())));
    }
    let n = game.a.nrows();
    let mt: usize = game.b.iter().map(|b| b.ncols()).sum();
    let mut b = DMatrix::zeros(n, mt);
    let mut r = DMatrix::zeros(mt, mt);
    let mut q = DMatrix::zeros(n, n);
    let mut off = 0;
    for (((bi, ri), qi), ai) in game.b.iter().zip(&game.r).zip(&game.q).zip(alpha) {
        let m = bi.ncols();
        b.columns_mut(off, m).copy_from(bi);
        r.view_mut((off, off), (m, m)).copy_from(&(ri * *ai));
        q += qi * *ai;
        off += m;
    }
    let sol = riccati::dare(&game.a, &b, &q, &r, opts.tolerance.min(1e-12), 200).map_err(GameError::Pareto)?;
    let mut k = Vec::with_capacity(np);
    let mut off = 0;
    for bi in &game.b {
        k.push(sol.k.rows(off, bi.ncols()).into_owned());
        off += bi.ncols();
    }
    let costs = game.expected_costs(&k)?;
    Ok(ParetoSolution {
        alpha: alpha.to_vec(),
        k,
        p: sol.p,
        costs,
        iterations: sol.iterations,
        spectral_radius: sol.spectral_radius,
    })
}

/// The outcome of Algorithm 3.1.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Bargain {
    /// α^N, the weights the algorithm terminated with (line 7).
    pub alpha: Vec<f64>,
    /// The threat point J^d (non-cooperative costs, Remark 3.4).
    pub threat: Vec<f64>,
    /// The weights α⁰ of the last pass, at which the termination test of line 6 held.
    pub alpha_tested: Vec<f64>,
    /// J_i(α⁰) of the last pass (each ≤ J_i^d).
    pub costs_tested: Vec<f64>,
    /// The Pareto solution at α^N (the gains applied).
    pub solution: ParetoSolution,
    /// Passes through line 2.
    pub iterations: usize,
    /// DARE doubling iterations summed over the passes.
    pub riccati_iterations: usize,
}

/// α̂^N of Algorithm 3.1 line 5: α̂_i ∝ Π_{j≠i} (J_j^d − J_j); None if the gains are not all positive.
///
/// α̂ does not change when every gain is scaled by one factor s (each product scales by s^(N−1)), so the
/// gains are first divided by the power of two nearest their geometric mean: exact in floating point (the
/// result is bit for bit the unscaled one wherever that one is representable), and the N − 1 factors of a
/// product stay near 1, where a large team's products would underflow to 0 (100 players with gains of
/// 10⁻⁴: 10⁻³⁹⁶) or overflow.
pub fn alpha_hat(threat: &[f64], costs: &[f64]) -> Option<Vec<f64>> {
    let raw: Vec<f64> = threat.iter().zip(costs).map(|(d, j)| d - j).collect();
    let logs: Vec<f64> = raw.iter().filter(|g| **g != 0.0 && g.is_finite()).map(|g| g.abs().log2()).collect();
    let shift = if logs.is_empty() { 0 } else { (logs.iter().sum::<f64>() / logs.len() as f64).round() as i32 };
    let scale = 2f64.powi(-shift.clamp(-1000, 1000));
    let gains: Vec<f64> = raw.iter().map(|g| g * scale).collect();
    let num: Vec<f64> =
        (0..gains.len()).map(|i| gains.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, g)| g).product()).collect();
    let den: f64 = num.iter().sum();
    (den > 0.0 && den.is_finite() && num.iter().all(|v| *v >= 0.0)).then(|| num.iter().map(|v| v / den).collect())
}

fn renormalise(alpha: &mut [f64]) {
    for a in alpha.iter_mut() {
        *a = a.max(ALPHA_MIN);
    }
    let s: f64 = alpha.iter().sum();
    for a in alpha.iter_mut() {
        *a /= s;
    }
}

/// Line 3 of Algorithm 3.1: every player in `worse` (who would lose by cooperating at α) gains the step
/// ε = [`ALGORITHM_3_1_STEP`], taken evenly from the N − 1 others (ε / (N − 1) each), then α is renormalised.
/// Needs at least two players.
fn raise_losers(alpha: &mut [f64], worse: &[usize]) {
    let others = (alpha.len() - 1) as f64;
    for &i in worse {
        for (j, a) in alpha.iter_mut().enumerate() {
            if j == i {
                *a += ALGORITHM_3_1_STEP;
            } else {
                *a -= ALGORITHM_3_1_STEP / others;
            }
        }
    }
    renormalise(alpha);
}

/// Algorithm 3.1: the N-solution of the cooperative game against the threat point `threat`.
pub fn nash_bargaining(
    game: &LqGame,
    threat: &[f64],
    opts: &SolverOptions,
    max_passes: usize,
) -> Result<Bargain, GameError> {
    game.validate()?;
    bargain_with(game.players(), threat, max_passes, |alpha| pareto(game, alpha, opts))
}

/// Algorithm 3.1 over `players` players with the Pareto solution [3.17]–[3.19] of given weights from
/// `solve` (the whole game's DARE, or the one of a game on its classes).
pub fn bargain_with(
    players: usize,
    threat: &[f64],
    max_passes: usize,
    mut solve: impl FnMut(&[f64]) -> Result<ParetoSolution, GameError>,
) -> Result<Bargain, GameError> {
    let np = players;
    if threat.len() != np {
        return Err(GameError::Dimensions(format!("{} threat costs for {np} players", threat.len())));
    }
    let mut alpha = vec![1.0 / np as f64; np]; // line 1
    let mut riccati_iterations = 0;
    for pass in 1..=max_passes {
        let sol = solve(&alpha)?; // line 2
        riccati_iterations += sol.iterations;
        let worse: Vec<usize> = (0..np).filter(|&i| sol.costs[i] > threat[i]).collect();
        if np > 1 && !worse.is_empty() {
            raise_losers(&mut alpha, &worse);
            continue;
        }
        let hat = if np == 1 { vec![1.0] } else { alpha_hat(threat, &sol.costs).ok_or(GameError::Bargaining(pass))? };
        if hat.iter().zip(&alpha).all(|(h, a)| (h - a).abs() < ALGORITHM_3_1_STEP) {
            // lines 6–7
            let mut final_alpha = hat;
            renormalise(&mut final_alpha);
            let solution = solve(&final_alpha)?;
            riccati_iterations += solution.iterations;
            return Ok(Bargain {
                alpha: final_alpha,
                threat: threat.to_vec(),
                alpha_tested: alpha,
                costs_tested: sol.costs,
                solution,
                iterations: pass,
                riccati_iterations,
            });
        }
        // line 9
        for (a, h) in alpha.iter_mut().zip(&hat) {
            *a = 0.8 * *a + 0.2 * h;
        }
        renormalise(&mut alpha);
    }
    Err(GameError::Bargaining(max_passes))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Weights below α_min are lifted to it, then all are scaled to sum to 1.
    #[test]
    fn renormalise_lifts_and_scales() {
        let mut a = [0.0, 2.0, 1.0];
        renormalise(&mut a);
        let s = 3.0 + ALPHA_MIN;
        for (got, want) in a.iter().zip([ALPHA_MIN / s, 2.0 / s, 1.0 / s]) {
            assert!((got - want).abs() < 1e-15, "{a:?}");
        }
        let mut b = [0.25, 0.75];
        renormalise(&mut b);
        assert_eq!(b, [0.25, 0.75]);
    }

    /// Line 3 by hand: the loser gains 0.01, each of the others gives 0.01 / (N − 1); two losers' steps add.
    #[test]
    fn raise_losers_moves_the_step_to_each_loser() {
        let close = |got: &[f64], want: &[f64]| {
            assert!(got.iter().zip(want).all(|(g, w)| (g - w).abs() < 1e-15), "{got:?} vs {want:?}");
        };
        let mut a = [0.5, 0.3, 0.2];
        raise_losers(&mut a, &[0]);
        close(&a, &[0.51, 0.295, 0.195]);
        let mut a = [0.5, 0.3, 0.2];
        raise_losers(&mut a, &[0, 2]);
        close(&a, &[0.505, 0.29, 0.205]);
        let mut a = [0.4, 0.6];
        raise_losers(&mut a, &[1]);
        close(&a, &[0.39, 0.61]);
        // A weight driven below α_min is lifted to it before the sum is renormalised.
        let mut a = [0.6, 0.395, 0.005];
        raise_losers(&mut a, &[0, 1]);
        let s = 0.605 + 0.4 + ALPHA_MIN;
        close(&a, &[0.605 / s, 0.4 / s, ALPHA_MIN / s]);
    }
}
