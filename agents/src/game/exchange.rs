//! The semi-decentralized gain-exchange protocol (thesis §3.3.2, [3.29]–[3.30]; Problem 4.5, [4.30]–[4.31]).
//!
//! Agent i's gain K_i (on ē_i = [e_i; e_j, j ∈ N_i]) is its best response on the neighbourhood model [3.27]
//! to its neighbours' gains: the DARE of (A_i − Σ_{j∈N_i} B_ij Γ̂_j K̂_j, B_ii Γ̂_i, Q_ii, R_i), where K̂_j is
//! neighbour j's communicated gain re-arranged onto ē_i [3.29]. A fixed point of these local best responses
//! is the local Nash equilibrium of Problem 3.5. Nobody holds the whole team: the fixed point is reached by
//! a message-passing protocol, [`GainExchange`] per agent, one Jacobi round per exchange of [`GainMessage`]s.
//!
//! Start: each agent's own-error LQR gain K_i⁰ = [K_LQR(A, w_ii B Γ̂_i), 0, …]. From zero gains the best
//! response has no solution: the neighbours' unit-circle modes are then undetectable from z_i, which the
//! detectability condition under [3.30] excludes.
//!
//! The same state machine runs at design time (rounds driven by [`run_exchange`] over an abstract delivery,
//! before the mission) and online (one round per control step over the Share links, see [`super::semi`]),
//! so a networked runtime can carry the same messages unchanged.

use super::coupled::{GameError, SolverOptions};
use super::model::{VehicleBlocks, rearrange, sub_game};
use crate::graph::FormationGraph;
use auv_plant::VehicleId;
use nalgebra::DMatrix;
use serde::Serialize;

pub use crate::messages::{GainMessage, HEADER_BYTES};

/// Converged rounds an agent keeps broadcasting before it falls quiet (so its neighbours see it settled).
pub const LINGER_ROUNDS: usize = 2;

#[derive(Debug, Clone, PartialEq)]
struct Heard {
    neighbourhood: Vec<VehicleId>,
    gain: DMatrix<f64>,
    settled: bool,
}

/// One agent's side of the protocol.
#[derive(Debug, Clone, PartialEq)]
pub struct GainExchange {
    members: Vec<VehicleId>,
    blocks: VehicleBlocks,
    w_local: DMatrix<f64>,
    gamma: Vec<[f64; 3]>,
    k: DMatrix<f64>,
    heard: Vec<Option<Heard>>,
    opts: SolverOptions,
    tolerance: f64,
    round: u64,
    change: f64,
    settled: bool,
    calm: usize,
    dare_iterations: usize,
}

impl GainExchange {
    /// Agent `i` of `graph` (team index), starting from its own-error LQR gain with Γ̂_i = `gamma_own`.
    pub fn new(
        graph: &FormationGraph,
        i: usize,
        blocks: VehicleBlocks,
        gamma_own: [f64; 3],
        opts: SolverOptions,
        tolerance: f64,
    ) -> Result<Self, GameError> {
        let idx = graph.closed_neighbourhood(i);
        let w = graph.w();
        let nm = idx.len();
        let w_local = DMatrix::from_fn(nm, nm, |r, c| w[(idx[r], idx[c])]);
        let lqr = blocks
            .own_error_lqr(w_local[(0, 0)], &gamma_own)
            .map_err(|source| GameError::BestResponse { player: 0, source })?;
        let mut k = DMatrix::zeros(3, 6 * nm);
        k.columns_mut(0, 6).copy_from(&lqr.k);
        let mut gamma = vec![[1.0; 3]; nm];
        gamma[0] = gamma_own;
        Ok(Self {
            members: idx.iter().map(|&j| graph.ids()[j]).collect(),
            blocks,
            w_local,
            gamma,
            k,
            heard: vec![None; nm],
            opts,
            tolerance,
            round: 0,
            change: f64::INFINITY,
            settled: false,
            calm: 0,
            dare_iterations: lqr.iterations,
        })
    }

    /// N̄_i (own id first).
    pub fn members(&self) -> &[VehicleId] {
        &self.members
    }

    /// The current gain K_i on ē_i.
    pub fn gain(&self) -> &DMatrix<f64> {
        &self.k
    }

    /// Rounds run.
    pub fn rounds(&self) -> u64 {
        self.round
    }

    /// DARE doubling iterations spent so far (t_Iter).
    pub fn dare_iterations(&self) -> usize {
        self.dare_iterations
    }

    /// Relative gain change of the last round.
    pub fn last_change(&self) -> f64 {
        self.change
    }

    /// Γ̂ of every member as this agent knows it.
    pub fn gamma(&self) -> &[[f64; 3]] {
        &self.gamma
    }

    /// K̂ of every member of N̄_i as this agent holds them: its own gain, then each neighbour's last heard gain
    /// re-arranged onto ē_i [3.29]. `None` until every neighbour has been heard.
    pub fn local_gains(&self) -> Option<Vec<DMatrix<f64>>> {
        let mut k_hat = Vec::with_capacity(self.members.len());
        k_hat.push(self.k.clone());
        for h in &self.heard[1..] {
            let h = h.as_ref()?;
            k_hat.push(rearrange(&h.gain, &h.neighbourhood, &self.members));
        }
        Some(k_hat)
    }

    /// The neighbourhood game on the augmented model [3.27] with effectiveness `gamma` per member.
    pub fn local_game(&self, gamma: &[[f64; 3]]) -> super::coupled::LqGame {
        let all: Vec<usize> = (0..self.members.len()).collect();
        sub_game(&self.blocks, &self.w_local, &all, gamma)
    }

    /// The solver options of the best responses.
    pub fn solver_options(&self) -> &SolverOptions {
        &self.opts
    }

    /// Settled, all neighbours reported settled, for at least [`LINGER_ROUNDS`] rounds: nothing to send.
    pub fn is_quiet(&self) -> bool {
        self.calm > LINGER_ROUNDS
    }

    /// The round loop has detected global convergence (every agent converged in the same round): the agent
    /// falls quiet at once instead of lingering.
    pub fn conclude(&mut self) {
        self.calm = self.calm.max(LINGER_ROUNDS + 1);
    }

    /// The message of this round.
    pub fn outgoing(&self) -> GainMessage {
        GainMessage {
            from: self.members[0],
            round: self.round,
            neighbourhood: self.members.clone(),
            gain: self.k.as_slice().to_vec(),
            gamma_hat: self.gamma[0],
            settled: self.settled,
        }
    }

    /// A member's Γ̂ changed (own FDI, or a neighbour's shared estimate): the model changes and the agent is
    /// unsettled until its gain has re-converged. Returns whether anything changed.
    pub fn set_gamma(&mut self, member: VehicleId, gamma_hat: [f64; 3]) -> bool {
        match self.members.iter().position(|m| *m == member) {
            Some(p) if self.gamma[p] != gamma_hat => {
                self.gamma[p] = gamma_hat;
                self.settled = false;
                self.calm = 0;
                true
            }
            _ => false,
        }
    }

    /// Takes in the neighbours' messages (the freshest of each; others are ignored) and runs one Jacobi round:
    /// the best response [3.29]–[3.30] to the latest gains heard. Returns whether the agent has converged:
    /// its own gain changed by less than the tolerance and every neighbour reported settled.
    pub fn receive(&mut self, msgs: &[GainMessage]) -> Result<bool, GameError> {
        for m in msgs {
            let Some(p) = self.members.iter().position(|x| *x == m.from).filter(|p| *p > 0) else {
                continue;
            };
            let cols = 6 * m.neighbourhood.len();
            if m.gain.len() != 3 * cols || m.gain.iter().any(|v| !v.is_finite()) {
                return Err(GameError::Dimensions(format!(
                    "gain message from {} has {} entries for a {}-vehicle neighbourhood",
                    m.from,
                    m.gain.len(),
                    m.neighbourhood.len()
                )));
            }
            self.set_gamma(m.from, m.gamma_hat);
            self.heard[p] = Some(Heard {
                neighbourhood: m.neighbourhood.clone(),
                gain: DMatrix::from_column_slice(3, cols, &m.gain),
                settled: m.settled,
            });
        }
        let Some(k_hat) = self.local_gains() else {
            return Ok(false); // not every neighbour heard yet
        };
        let game = self.local_game(&self.gamma);
        let sol = game.best_response(0, &k_hat, &self.opts)?;
        self.dare_iterations += sol.iterations;
        self.change = (&sol.k - &self.k).abs().max() / sol.k.abs().max().max(f64::MIN_POSITIVE);
        self.k = sol.k;
        self.round += 1;
        self.settled = self.change <= self.tolerance;
        let converged = self.settled && self.heard[1..].iter().all(|h| h.as_ref().is_some_and(|h| h.settled));
        self.calm = if converged { self.calm + 1 } else { 0 };
        Ok(converged)
    }
}

/// What a protocol run cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct ExchangeStats {
    /// Rounds until every agent converged.
    pub rounds: usize,
    /// Messages delivered.
    pub messages: usize,
    /// Bytes delivered (by [`GainMessage::encoded_size`]).
    pub bytes: usize,
}

/// Runs rounds until every agent has converged: each round every agent's [`GainExchange::outgoing`] goes to
/// `deliver`, which returns each agent's inbox (agents in `agents` order), and every agent receives its inbox.
pub fn run_exchange<D>(
    agents: &mut [GainExchange],
    mut deliver: D,
    max_rounds: usize,
) -> Result<ExchangeStats, GameError>
where
    D: FnMut(&[GainMessage]) -> Vec<Vec<GainMessage>>,
{
    let mut stats = ExchangeStats::default();
    for round in 1..=max_rounds {
        let out: Vec<GainMessage> = agents.iter().map(GainExchange::outgoing).collect();
        let inboxes = deliver(&out);
        let mut all = true;
        for (agent, inbox) in agents.iter_mut().zip(inboxes.iter().chain(std::iter::repeat(&Vec::new()))) {
            stats.messages += inbox.len();
            stats.bytes += inbox.iter().map(GainMessage::encoded_size).sum::<usize>();
            all &= agent.receive(inbox)?;
        }
        stats.rounds = round;
        if all {
            agents.iter_mut().for_each(GainExchange::conclude);
            return Ok(stats);
        }
    }
    let change = agents.iter().map(GainExchange::last_change).fold(0.0, f64::max);
    Err(GameError::NotConverged { iterations: max_rounds, change })
}

/// Ideal links along `graph`: every message reaches each of the sender's neighbours.
pub fn neighbour_delivery(graph: &FormationGraph) -> impl FnMut(&[GainMessage]) -> Vec<Vec<GainMessage>> + '_ {
    move |out| {
        (0..graph.len())
            .map(|i| {
                let nb: Vec<VehicleId> = graph.neighbours(i).into_iter().map(|j| graph.ids()[j]).collect();
                out.iter().filter(|m| nb.contains(&m.from)).cloned().collect()
            })
            .collect()
    }
}
