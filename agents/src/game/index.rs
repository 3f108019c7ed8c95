//! The predicted post-fault cost of the game schemes in the presence of FDI imperfections: the performance
//! indices [4.14] (centralized Nash, per agent), [4.24] (cooperative, the team's α-weighted cost), [4.37]
//! (semi-decentralized, per agent) and [4.49] (decentralized, per agent).
//!
//! The thesis splits the cost over [t_f, ∞) at t_f + t_d [4.9]/[4.19]:
//!
//! * **delay part**, [t_f, t_f + t_d): the fault acts, the nominal gains K are still applied. The thesis
//!   writes it as E(f)ᵀ[P − Φᵈᵀ P Φᵈ]E(f) [4.11], Φ = A − Σ_j B_j Γ_j K_j. Here it is the stage cost
//!   Σ_t [E(t)ᵀ Q E(t) + δu(t)ᵀ R δu(t)] summed along E(t+1) = Φ E(t) + w, which equals [4.11] when w = 0
//!   and P is the cost-to-go of Φ. **Extension:** w = Σ_j B_j (Γ_j − 1) u^* is the feed-forward mismatch
//!   of the still-nominal controller (u_j = u^* + δu_j delivers Γ_j u_j); without it a fault that hits a
//!   settled formation (E(f) ≈ 0) would predict no cost at all, and the index could not grow with t_d.
//! * **nominal part**, [t_f + t_d, ∞) with the accommodated gains K^a and P^a (designed with Γ̂):
//!   E(f+d)ᵀ P^a E(f+d) (first term of [4.13]/[4.23]/[4.36]/[4.48]).
//! * **estimation part**, ε_j = Γ_j − Γ̂_j: reported two ways. `estimation_first_order` is the last two
//!   terms of [4.13], literally, E(f+d)ᵀ[(−2 Δ)ᵀ P^a Φ^a + (2Δ)ᵀ P^a (2Δ)]E(f+d), Δ = Σ_j B_j ε_j K_j^a,
//!   Φ^a = A − Σ_j B_j Γ̂_j K_j^a (cross term symmetrised). `estimation` (used in `total`) is the exact
//!   quantity that expansion approximates: E(f+d)ᵀ[P(K^a on the true Γ) − P^a]E(f+d). Measured: the
//!   first-order terms are far smaller than the drop of P^a that comes with a larger Γ̂, so with them the
//!   total would *fall* as |ε| grows; with the exact term the total grows with |ε| as the thesis claims.
//!   Not modelled (as in the thesis): the feed-forward mismatch (Γ/Γ̂ − 1)u^* after accommodation.
//!
//! Which cost is predicted is given by player weights c_i: [4.14] is c = e_i (agent i); the report of the
//! centralized Nash unit sums every agent (c = 1); [4.24] is c = α^*; [4.37]/[4.49] are c = e_0 of the
//! agent's neighbourhood game. A controller does not know the true Γ: at run time it predicts with Γ := Γ̂
//! (so its estimation part is 0) and E(f) taken from its own error history t_d before the estimate.

use super::coupled::{GameError, LqGame};
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// The predicted post-fault cost and its parts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PredictedCost {
    /// [t_f, t_f + t_d): nominal gains on the faulty team.
    pub delay: f64,
    /// [t_f + t_d, ∞): E(f+d)ᵀ P^a E(f+d).
    pub nominal: f64,
    /// The FDI estimation-error part (ε = Γ − Γ̂): E(f+d)ᵀ[P(K^a, Γ) − P^a]E(f+d), the cost of the accommodated
    /// gains on the true team minus the designed cost (exact for the linear model).
    pub estimation: f64,
    /// The thesis's own estimation terms, the last two of [4.13]/[4.23]/[4.36]/[4.48] (its one-step expansion
    /// of `estimation`, with its factor 2 in the quadratic term).
    pub estimation_first_order: f64,
    /// delay + nominal + estimation.
    pub total: f64,
    /// t_d in steps used.
    pub delay_steps: u64,
    /// Whether the controller used Γ̂ for the unknown Γ (ε = 0).
    pub gamma_assumed: bool,
}

/// What the index needs about one game (its A and nominal B_j with Γ = 1, Q_i, R_i).
#[derive(Debug, Clone, Copy)]
pub struct IndexInputs<'a> {
    /// The game with Γ = 1 (B_j unscaled).
    pub game: &'a LqGame,
    /// Player weights c_i of the cost predicted.
    pub weights: &'a [f64],
    /// Nominal gains K_j (applied during the delay).
    pub k_nominal: &'a [DMatrix<f64>],
    /// Accommodated gains K_j^a (designed with Γ̂).
    pub k_accommodated: &'a [DMatrix<f64>],
    /// True effectiveness Γ_j per player (a controller passes Γ̂).
    pub gamma: &'a [[f64; 3]],
    /// Estimates Γ̂_j per player.
    pub gamma_hat: &'a [[f64; 3]],
    /// u^* (three entries, the same for every player).
    pub u_star: [f64; 3],
}

fn scaled(b: &DMatrix<f64>, g: &[f64; 3]) -> DMatrix<f64> {
    let mut out = b.clone();
    for (c, gc) in g.iter().enumerate() {
        if c < out.ncols() {
            out.column_mut(c).scale_mut(*gc);
        }
    }
    out
}

/// The predicted cost from the error E(f) at the fault time with a detection delay of `d` steps.
pub fn predicted_cost(inp: &IndexInputs<'_>, e_f: &DVector<f64>, d: u64) -> Result<PredictedCost, GameError> {
    let g = inp.game;
    let np = g.b.len();
    let n = g.a.nrows();
    let lens = [inp.weights.len(), inp.k_nominal.len(), inp.k_accommodated.len(), inp.gamma.len(), inp.gamma_hat.len()];
    if lens.iter().any(|l| *l != np) || e_f.len() != n {
        return Err(GameError::Dimensions(format!(
            "performance index: {np} players, inputs of lengths {lens:?}, E(f) of length {} for n = {n}",
            e_f.len()
        )));
    }
    let u_star = DVector::from_column_slice(&inp.u_star);
    // Delay: E(t+1) = Φ E(t) + w with nominal gains and the true Γ.
    let mut phi = g.a.clone();
    let mut w = DVector::zeros(n);
    for j in 0..np {
        let bj = scaled(&g.b[j], &inp.gamma[j]);
        phi -= &bj * &inp.k_nominal[j];
        let mismatch = DVector::from_fn(3, |c, _| (inp.gamma[j][c] - 1.0) * u_star[c]);
        w += &g.b[j] * mismatch;
    }
    let stage = |e: &DVector<f64>, k: &[DMatrix<f64>]| -> f64 {
        (0..np)
            .filter(|&i| inp.weights[i] != 0.0)
            .map(|i| {
                let du = &k[i] * e;
                inp.weights[i] * ((e.transpose() * &g.q[i] * e)[(0, 0)] + (du.transpose() * &g.r[i] * &du)[(0, 0)])
            })
            .sum()
    };
    let mut e = e_f.clone();
    let mut delay = 0.0;
    for _ in 0..d {
        delay += stage(&e, inp.k_nominal);
        e = &phi * &e + &w;
    }
    // After accommodation: P^a = Σ c_i P_i^a of the game designed with Γ̂.
    let hat = LqGame {
        a: g.a.clone(),
        b: g.b.iter().zip(inp.gamma_hat).map(|(b, gh)| scaled(b, gh)).collect(),
        q: g.q.clone(),
        r: g.r.clone(),
    };
    let pa = hat.weighted_cost_matrix(inp.weights, inp.k_accommodated)?;
    let phi_a = hat.closed_loop(inp.k_accommodated);
    let mut delta = DMatrix::zeros(n, n);
    for j in 0..np {
        let eps: [f64; 3] = std::array::from_fn(|c| inp.gamma[j][c] - inp.gamma_hat[j][c]);
        delta += scaled(&g.b[j], &eps) * &inp.k_accommodated[j];
    }
    let cross = (&delta * -2.0).transpose() * &pa * &phi_a;
    let cross = (&cross + cross.transpose()) * 0.5;
    let quad = (&delta * 2.0).transpose() * &pa * (&delta * 2.0);
    let nominal = (e.transpose() * &pa * &e)[(0, 0)];
    let estimation_first_order = (e.transpose() * (cross + quad) * &e)[(0, 0)];
    // Exact: the cost of K^a on the true team, Σ c_i P_i(K^a, Γ), minus the designed P^a.
    let truth = LqGame {
        a: g.a.clone(),
        b: g.b.iter().zip(inp.gamma).map(|(b, gt)| scaled(b, gt)).collect(),
        q: g.q.clone(),
        r: g.r.clone(),
    };
    let p_true = truth.weighted_cost_matrix(inp.weights, inp.k_accommodated)?;
    let estimation = (e.transpose() * (p_true - &pa) * &e)[(0, 0)];
    let gamma_assumed = inp.gamma == inp.gamma_hat;
    Ok(PredictedCost {
        delay,
        nominal,
        estimation,
        estimation_first_order,
        total: delay + nominal + estimation,
        delay_steps: d,
        gamma_assumed,
    })
}

/// [`predicted_cost`] of the centralized game on its classes with Γ := Γ̂ (what a running unit predicts,
/// `gamma_assumed`): `game` is the game designed with Γ̂ (which is then also the true Γ), `weights` the player weights c (taken per class,
/// their class means), the gains stacked (3N × 6N). The delay part runs E(t+1) = Φ E(t) + w with Φ and the
/// stage cost applied through the class components (O(N) a step), P^a is one componentwise Lyapunov
/// solve; with Γ = Γ̂ both estimation parts are 0, as in [`predicted_cost`]. None when a gain does not have
/// the game's classes (then [`predicted_cost`] on the whole game is the way).
pub fn predicted_cost_on_classes(
    game: &super::class_game::ClassGame,
    weights: &[f64],
    k_nominal: &DMatrix<f64>,
    k_accommodated: &DMatrix<f64>,
    u_star: [f64; 3],
    e_f: &DVector<f64>,
    d: u64,
) -> Result<Option<PredictedCost>, GameError> {
    let n = game.partition().players();
    if weights.len() != n || e_f.len() != 6 * n {
        return Err(GameError::Dimensions(format!(
            "performance index on classes: {n} players, {} weights, E(f) of length {}",
            weights.len(),
            e_f.len()
        )));
    }
    let (Some(kn), Some(ka)) = (game.gains_of(k_nominal), game.gains_of(k_accommodated)) else {
        return Ok(None);
    };
    let dims = || GameError::Dimensions("performance index on classes".into());
    let part = game.partition();
    let phi = game.closed_loop(&kn).ok_or_else(dims)?;
    let w = game.feed_forward_mismatch(u_star).ok_or_else(dims)?;
    let mut e = e_f.clone();
    let mut delay = 0.0;
    for _ in 0..d {
        delay += game.stage_cost(weights, &kn, &e).ok_or_else(dims)?;
        e = phi.apply(part, &e).ok_or_else(dims)? + &w;
    }
    let pa = game.weighted_cost(&game.class_means(weights), &ka)?;
    let nominal = e.dot(&pa.apply(part, &e).ok_or_else(dims)?);
    Ok(Some(PredictedCost {
        delay,
        nominal,
        estimation: 0.0,
        estimation_first_order: 0.0,
        total: delay + nominal,
        delay_steps: d,
        gamma_assumed: true,
    }))
}

/// Weights c that predict one player's own cost ([4.37], [4.49]: player 0 of a neighbourhood game).
pub fn own_cost_weights(players: usize, player: usize) -> Vec<f64> {
    (0..players).map(|p| if p == player { 1.0 } else { 0.0 }).collect()
}

/// A bounded history of a unit's error vector, to read E(f) back t_d after the fault.
#[derive(Debug, Clone, Default)]
pub struct ErrorHistory {
    entries: std::collections::VecDeque<(u64, DVector<f64>)>,
}

impl ErrorHistory {
    /// Entries kept (256 steps: 51 s at T_s = 0.2 s).
    pub const CAPACITY: usize = 256;

    /// Records the error of step k.
    pub fn push(&mut self, k: u64, e: DVector<f64>) {
        if self.entries.len() == Self::CAPACITY {
            self.entries.pop_front();
        }
        self.entries.push_back((k, e));
    }

    /// The step after the newest entry (the step an estimate delivered now precedes).
    pub fn next_step(&self) -> u64 {
        self.entries.back().map_or(0, |(k, _)| k + 1)
    }

    /// The error of step k, or the oldest one kept if k is older (None if nothing is recorded).
    pub fn at(&self, k: u64) -> Option<&DVector<f64>> {
        self.entries.iter().rev().find(|(s, _)| *s <= k).or(self.entries.front()).map(|(_, e)| e)
    }
}

/// Delay steps of a detection delay `t_d` seconds at sampling time `ts` (0 for a missing or bad value).
pub fn delay_steps(t_d: Option<f64>, ts: f64) -> u64 {
    match t_d {
        Some(t) if t.is_finite() && t > 0.0 && ts > 0.0 => (t / ts).round() as u64,
        _ => 0,
    }
}
