//! Why a controller design could not be computed: [`DesignError`], carried by
//! [`ControlError::Design`](crate::ControlError::Design).
//!
//! One variant per cause, with the numbers as fields (spectral radius, coupling gain, Γ̂, counts) and the
//! underlying solver error as its `source`. Every message is one line naming the cause and, where there is
//! one, the fix.

use crate::game::coupled::GameError;
use crate::graph::GraphError;
use crate::kind::SchemeKind;
use crate::mpc::qp::QpError;
use crate::mpc::terminal::TerminalError;
use crate::riccati::SolveError;
use auv_plant::VehicleId;
use std::fmt;

/// Why a design failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// Scheme or observer parameters were rejected by their validation (the text names the field).
    #[error("{0}")]
    InvalidParameters(#[from] crate::params::ParamError),
    /// A count of effectiveness estimates Γ̂ does not match what it is for.
    #[error("{got} effectiveness estimates for {expected} {per}")]
    EstimateCount {
        /// Estimates given.
        got: usize,
        /// Estimates needed.
        expected: usize,
        /// What each estimate is for ("vehicles", "input blocks").
        per: &'static str,
    },
    /// An FDI estimate Γ̂ outside [Γ_min, 1] ([`GAMMA_MIN`](crate::fdi::GAMMA_MIN)): no redesign on it.
    #[error("FDI estimate Γ̂ = {gamma:?} outside [{min}, 1]: cannot redesign")]
    EstimateOutOfRange {
        /// The estimate.
        gamma: [f64; 3],
        /// The smallest admissible entry.
        min: f64,
    },
    /// A requested Γ̂ entry is not in (0, 1].
    #[error("Γ̂ of vehicle {vehicle} is {gamma:?}: each entry must lie in (0, 1]")]
    InvalidEffectiveness {
        /// The vehicle's id.
        vehicle: u16,
        /// The estimate.
        gamma: [f64; 3],
    },
    /// The nominal feed-forward u^* lies outside the saturation limits.
    #[error("u* = {u_star:?} lies outside the saturation limits ±{tau_max:?}: no admissible δu")]
    FeedForwardSaturated {
        /// u^*.
        u_star: [f64; 3],
        /// τ_max.
        tau_max: [f64; 3],
    },
    /// The accommodated feed-forward u^*/Γ̂ [4.2] lies outside the saturation limits.
    #[error("u*/Γ̂ with Γ̂ = {gamma:?} lies outside the saturation limits ±{tau_max:?}: no admissible δu")]
    FaultyFeedForwardSaturated {
        /// Γ̂.
        gamma: [f64; 3],
        /// τ_max.
        tau_max: [f64; 3],
    },
    /// An agent index outside the team.
    #[error("agent index {index} outside a team of {team}")]
    AgentIndex {
        /// The index.
        index: usize,
        /// Team size.
        team: usize,
    },
    /// The closed neighbourhood N̄_i of an agent does not list the agent first.
    #[error("closed neighbourhood of agent {index} does not start with it")]
    Neighbourhood {
        /// The agent's index.
        index: usize,
    },
    /// The complete graph of a centralized scheme could not be built.
    #[error("complete graph: {0}")]
    CompleteGraph(#[source] GraphError),
    /// W = L + G is not positive definite: some component of the graph has no pinned vehicle.
    #[error(
        "{scheme}: W = L + G is not positive definite (no pinned vehicle, a disconnected graph, or an isolated \
         unpinned vehicle); set a leader gain > 0 on a vehicle of every component"
    )]
    Unpinned {
        /// The scheme.
        scheme: SchemeKind,
    },
    /// A Riccati equation (DARE) has no stabilising solution.
    #[error("{}{source}{}", .problem.prefix(), .problem.suffix())]
    Riccati {
        /// Which equation.
        problem: RiccatiProblem,
        /// The solver's reason.
        source: SolveError,
    },
    /// The offset-free observer's innovation covariance C P Cᵀ + V has no inverse.
    #[error("offset-free observer: C P Cᵀ + V is singular; raise control.offset_free.measurement_sigma")]
    ObserverInnovationSingular,
    /// The MPC terminal ingredients (Theorem 2.1 or DARE) could not be computed.
    #[error("MPC terminal ingredients ({mode}): {source}")]
    Terminal {
        /// The configured `terminal` mode.
        mode: &'static str,
        /// Why.
        source: TerminalError,
    },
    /// The MPC QP could not be set up.
    #[error("MPC QP: {0}")]
    QpSetup(#[source] QpError),
    /// The QP's Hessian is not positive definite, so it has no unconstrained minimiser.
    #[error("{scheme}: the QP has no unconstrained minimiser")]
    QpNoMinimiser {
        /// The scheme (its long name).
        scheme: &'static str,
    },
    /// A game (coupled Riccati, Nash, bargaining, gain exchange, performance index) could not be solved.
    #[error("{stage}: {source}")]
    Game {
        /// Which solve.
        stage: GameStage,
        /// Why.
        source: GameError,
    },
    /// The gain exchange ended before an agent heard every neighbour's gain.
    #[error("agent {agent}: not every neighbour's gain was heard")]
    GainsNotHeard {
        /// The agent's vehicle id.
        agent: u16,
    },
    /// Semi-decentralized MPC found no coupling c with a stable predicted team loop.
    #[error(
        "semi-decentralized MPC cannot stabilise this team: predicted closed-loop spectral radius {rho:.4} ≥ 1 \
         (coupling c = {c:.3}); pin more vehicles (team.leader_gains), add edges, or use mpc-decentralized"
    )]
    MpcSemiUnstable {
        /// Best predicted spectral radius.
        rho: f64,
        /// Its coupling gain.
        c: f64,
    },
    /// Distributed LQR found no coupling gain c with spectral radius < 1.
    #[error(
        "lqr-distributed: no coupling gain stabilises this team (best spectral radius {rho:.4} at c = {c:.4}); \
         lower control.lqr.q or raise control.lqr.r"
    )]
    NoStabilisingCoupling {
        /// Best spectral radius.
        rho: f64,
        /// Its coupling gain.
        c: f64,
    },
    /// A scheme's design predicts an unstable team loop (spectral radius ≥ 1 or NaN).
    #[error(
        "{scheme}: the design predicts an unstable team loop (spectral radius {rho:.4} ≥ 1) for this graph and \
         these weights; pin more vehicles (team.leader_gains), add edges, or choose another scheme"
    )]
    UnstableTeamLoop {
        /// The scheme.
        scheme: SchemeKind,
        /// The predicted spectral radius.
        rho: f64,
    },
    /// The leader observer needs the leader's velocities from u^* alone.
    #[error(
        "{scheme}: the leader observer needs the model's velocity rows to be independent of the pose and to have \
         one steady state under u^*, and this model's do not; set control.leader_observer.enabled = false (the \
         robust formulation turns it on)"
    )]
    LeaderObserver {
        /// The scheme.
        scheme: SchemeKind,
    },
    /// An MPC scheme has no static gain to print.
    #[error("{scheme} solves a QP every step and has no static gain; gains are printed for lqr and the game schemes")]
    NoStaticGain {
        /// The scheme.
        scheme: SchemeKind,
    },
}

/// Which Riccati equation of a design failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RiccatiProblem {
    /// The LQR gain's DARE (lqr, lqr-distributed, on (A, BΓ̂)).
    Lqr,
    /// The offset-free observer's filter DARE (by duality on (Aᵀ, Cᵀ, W, V)).
    OffsetFreeObserver,
}

impl RiccatiProblem {
    fn prefix(self) -> &'static str {
        match self {
            Self::Lqr => "LQR DARE: ",
            Self::OffsetFreeObserver => {
                "offset-free observer: the filter Riccati equation has no stabilising solution ("
            }
        }
    }

    fn suffix(self) -> &'static str {
        match self {
            Self::Lqr => "; check control.lqr.q, control.lqr.r and the vehicle model",
            Self::OffsetFreeObserver => "); check [control.offset_free] and the vehicle model",
        }
    }
}

/// Which game solve of a design failed (each names its equation of the thesis).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GameStage {
    /// The centralized non-cooperative Nash game [3.13]–[3.14].
    CentralizedNash,
    /// The cooperative game's bargaining, Algorithm 3.1.
    Cooperative,
    /// The decentralized local game of a vehicle [3.37]–[3.38].
    Decentralized(VehicleId),
    /// The semi-decentralized game's start gains.
    SemiStartGains,
    /// The semi-decentralized gain exchange [3.29].
    SemiExchange,
    /// The semi-decentralized accommodated gain [4.30].
    SemiAccommodated,
    /// A predicted post-fault performance index, with its equation (e.g. "[4.37]"), if any.
    PerformanceIndex(Option<&'static str>),
    /// The cost matrix P_i of a vehicle (`auvtb gains`).
    CostMatrix(u16),
}

impl fmt::Display for GameStage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::CentralizedNash => f.write_str("centralized Nash game [3.13]–[3.14]"),
            Self::Cooperative => f.write_str("cooperative game, Algorithm 3.1"),
            Self::Decentralized(id) => write!(f, "decentralized game of vehicle {id}"),
            Self::SemiStartGains => f.write_str("semi-decentralized game, start gains"),
            Self::SemiExchange => f.write_str("semi-decentralized gain exchange [3.29]"),
            Self::SemiAccommodated => f.write_str("accommodated gain [4.30]"),
            Self::PerformanceIndex(None) => f.write_str("performance index"),
            Self::PerformanceIndex(Some(eq)) => write!(f, "performance index {eq}"),
            Self::CostMatrix(id) => write!(f, "P_{id}"),
        }
    }
}

impl DesignError {
    /// A game solve error at `stage`.
    pub fn game(stage: GameStage) -> impl Fn(GameError) -> Self + Copy {
        move |source| Self::Game { stage, source }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_keep_their_numbers_and_fixes() {
        let e = DesignError::MpcSemiUnstable { rho: 1.02371, c: 0.5 };
        assert_eq!(
            e.to_string(),
            "semi-decentralized MPC cannot stabilise this team: predicted closed-loop spectral radius 1.0237 ≥ 1 \
             (coupling c = 0.500); pin more vehicles (team.leader_gains), add edges, or use mpc-decentralized"
        );
        let e = DesignError::Riccati { problem: RiccatiProblem::OffsetFreeObserver, source: SolveError::Singular(3) };
        assert_eq!(
            e.to_string(),
            "offset-free observer: the filter Riccati equation has no stabilising solution (singular matrix in \
             iteration 3); check [control.offset_free] and the vehicle model"
        );
        let e = DesignError::Riccati { problem: RiccatiProblem::Lqr, source: SolveError::RNotPositiveDefinite };
        assert_eq!(
            e.to_string(),
            "LQR DARE: R is not positive definite; check control.lqr.q, control.lqr.r and the vehicle model"
        );
        let e = DesignError::EstimateCount { got: 2, expected: 3, per: "vehicles" };
        assert_eq!(e.to_string(), "2 effectiveness estimates for 3 vehicles");
        let e = DesignError::FeedForwardSaturated { u_star: [1.0, 0.0, 2.5], tau_max: [1.0, 1.0, 1.0] };
        assert_eq!(
            e.to_string(),
            "u* = [1.0, 0.0, 2.5] lies outside the saturation limits ±[1.0, 1.0, 1.0]: no admissible δu"
        );
        let e = DesignError::NoStaticGain { scheme: SchemeKind::MpcSemi };
        assert!(e.to_string().starts_with("mpc-semi solves a QP every step"), "{e}");
        let e = DesignError::game(GameStage::PerformanceIndex(Some("[4.37]")))(GameError::Singular(2));
        assert_eq!(e.to_string(), "performance index [4.37]: the gain equations [2.48] are singular at iteration 2");
        assert!(std::error::Error::source(&e).is_some());
    }
}
