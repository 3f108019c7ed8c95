//! Dynamic-game formation control (thesis §2.5, §3.2.2, §3.2.3, §3.3.2, §3.4.2) with fault accommodation
//! (chapter 4, Problems 4.2, 4.3, 4.5, 4.7).
//!
//! | module | thesis | what |
//! |---|---|---|
//! | [`coupled`] | [2.40]–[2.50], Theorem 2.2 | N-player LQ games, coupled Riccati equations, Nash equilibria |
//! | [`symmetry`] | [2.49] | the players a team game cannot tell apart: one Riccati step a class, permuted onto the rest |
//! | [`equitable`] | — | team matrices unchanged by permuting players inside classes, held by their 6 × 6 / 6m × 6m components |
//! | [`class_game`] | [2.48]–[2.49], [3.11], [3.17]–[3.19] | the centralized team game solved on its classes, O(1) in N |
//! | [`lyapunov`] | [2.49] with fixed gains | costs of fixed strategies |
//! | [`model`] | [3.6], [3.11b], [3.27], [3.31] | team and neighbourhood error models, gain re-arrangement [3.29] |
//! | [`index`] | [4.9]–[4.14], [4.19]–[4.24], [4.37], [4.49] | predicted post-fault cost under FDI delay and error |
//! | [`bargaining`] | [3.15]–[3.19], Algorithm 3.1 | Pareto-efficient control and Nash bargaining |
//! | [`centralized`] | Problems 3.2, 3.3, 4.2, 4.3 | the central unit: non-cooperative Nash or cooperative Pareto |
//! | [`exchange`] | [3.29] | the semi-decentralized gain-exchange protocol (message-passing state machine) |
//! | [`semi`] | Problems 3.5, 4.5 | semi-decentralized agents: local Nash, gains exchanged with neighbours |
//! | [`decentralized`] | Problems 3.7, 4.7 | decentralized agents: |N̄_i| coupled AREs solved alone, states exchanged |
//!
//! Every scheme applies δu_i = −K_i (error) and u_i = u^*/Γ̂_i + δu_i (δu = u − u^*/Γ̂ [4.2]).

pub mod anderson;
pub mod bargaining;
pub mod centralized;
pub mod class_game;
pub mod coupled;
pub mod decentralized;
pub mod equitable;
pub mod error;
pub mod exchange;
pub mod index;
pub mod lyapunov;
pub mod model;
pub mod params;
pub mod semi;
pub mod symmetry;

pub use params::GameParams;

pub use coupled::{
    GameError, LqGame, NashSolution, SolverOptions, solve_nash, solve_nash_best_response, solve_nash_from,
};

pub(crate) use crate::effectiveness::feed_forward;

#[cfg(test)]
pub(crate) mod tests;
