//! Why a coupled-Riccati game could not be solved.

use crate::riccati::SolveError;

/// Why a game could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GameError {
    /// Matrices of incompatible sizes.
    #[error("game dimension mismatch: {0}")]
    Dimensions(String),
    /// A player's R_i is not positive definite.
    #[error("R of player {0} is not positive definite")]
    RNotPositiveDefinite(usize),
    /// The linear gain equations [2.48] are singular.
    #[error("the gain equations [2.48] are singular at iteration {0}")]
    Singular(usize),
    /// No fixed point within the iteration budget (or the iterates blew up).
    #[error(
        "coupled Riccati iteration did not converge in {iterations} iterations (relative change {change:.3e}); raise control.game.max_iter or check stabilisability/detectability"
    )]
    NotConverged {
        /// Iterations run.
        iterations: usize,
        /// Last relative change.
        change: f64,
    },
    /// The fixed point does not stabilise the closed loop.
    #[error("the game solution is not stabilising: spectral radius of A − Σ B_j K_j is {0}")]
    NotStabilising(f64),
    /// A player's best-response DARE failed.
    #[error("best response of player {player}: {source}")]
    BestResponse {
        /// Player index.
        player: usize,
        /// The DARE's failure.
        source: SolveError,
    },
    /// The cooperative game's DARE [3.19] failed.
    #[error("Pareto DARE [3.19]: {0}")]
    Pareto(SolveError),
    /// Algorithm 3.1 did not terminate.
    #[error("Nash bargaining (Algorithm 3.1) did not terminate in {0} iterations")]
    Bargaining(usize),
}
