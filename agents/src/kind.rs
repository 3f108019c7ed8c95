//! The schemes by name: [`SchemeKind`], what each is and where it runs. Building one is the registry's
//! ([`crate::scheme`]); this module is at the bottom of the crate so that errors and designs can name a scheme.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The available schemes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SchemeKind {
    /// Each vehicle an infinite-horizon LQR on its own tracking error x_i − x_i^*: an oracle lane tracker
    /// (it needs x^* on every vehicle, which an unpinned vehicle cannot know; no communication).
    Lqr,
    /// The honest baseline: a distributed LQR on the formation error, δu_i = −c K e_i, states shared.
    LqrDistributed,
    /// Centralized MPC, Problem 3.1: one QP for the whole team over the complete graph.
    MpcCentralized,
    /// Semi-decentralized MPC, Problem 3.4: own QP, neighbours' previous plans in the prediction.
    MpcSemi,
    /// Decentralized MPC, Problem 3.6: own QP over the closed neighbourhood's inputs, states exchanged.
    MpcDecentralized,
    /// Centralized non-cooperative Nash game over the complete graph [3.10]–[3.14] / Problem 4.2.
    GameCentralized,
    /// Centralized cooperative game: Pareto control with Nash bargaining, Algorithm 3.1 / Problem 4.3.
    GameCooperative,
    /// Semi-decentralized local Nash game, gains exchanged with neighbours [3.25]–[3.30] / Problem 4.5.
    GameSemi,
    /// Decentralized game: |N̄_i| local coupled AREs, states exchanged [3.34]–[3.38] / Problem 4.7.
    GameDecentralized,
}

impl SchemeKind {
    /// Every scheme, in the order `auvtb schemes` lists them.
    pub const ALL: &'static [SchemeKind] = &[
        SchemeKind::Lqr,
        SchemeKind::LqrDistributed,
        SchemeKind::MpcCentralized,
        SchemeKind::MpcSemi,
        SchemeKind::MpcDecentralized,
        SchemeKind::GameCentralized,
        SchemeKind::GameCooperative,
        SchemeKind::GameSemi,
        SchemeKind::GameDecentralized,
    ];

    /// Command-line and config name.
    pub fn name(self) -> &'static str {
        match self {
            SchemeKind::Lqr => "lqr",
            SchemeKind::LqrDistributed => "lqr-distributed",
            SchemeKind::MpcCentralized => "mpc-centralized",
            SchemeKind::MpcSemi => "mpc-semi",
            SchemeKind::MpcDecentralized => "mpc-decentralized",
            SchemeKind::GameCentralized => "game-centralized",
            SchemeKind::GameCooperative => "game-cooperative",
            SchemeKind::GameSemi => "game-semi",
            SchemeKind::GameDecentralized => "game-decentralized",
        }
    }

    /// One line on what it is.
    pub fn description(self) -> &'static str {
        match self {
            SchemeKind::Lqr => {
                "oracle lane tracker: each vehicle an LQR on its own tracking error x_i − x_i^*; needs x^* on every vehicle (no communication)"
            }
            SchemeKind::LqrDistributed => {
                "baseline: distributed LQR on the formation error, δu_i = −c K e_i, c chosen from the graph; states shared"
            }
            SchemeKind::MpcCentralized => {
                "centralized MPC (Problem 3.1): one QP for the whole team over the complete graph, on a central unit"
            }
            SchemeKind::MpcSemi => {
                "semi-decentralized MPC (Problem 3.4): own QP per agent; neighbours' states and previous plans shared"
            }
            SchemeKind::MpcDecentralized => {
                "decentralized MPC (Problem 3.6): own QP over the closed neighbourhood's inputs; only states shared"
            }
            SchemeKind::GameCentralized => {
                "centralized non-cooperative Nash game: N coupled AREs on the team error over the complete graph [3.13]–[3.14]"
            }
            SchemeKind::GameCooperative => {
                "centralized cooperative game: Pareto-efficient control at Nash-bargaining weights α (Algorithm 3.1)"
            }
            SchemeKind::GameSemi => {
                "semi-decentralized local Nash game: gains exchanged with neighbours to a fixed point [3.29]–[3.30]"
            }
            SchemeKind::GameDecentralized => {
                "decentralized game: |N̄_i| local coupled AREs solved alone, only states exchanged [3.36]–[3.38]"
            }
        }
    }

    /// Whether it runs on a central unit (and so over the complete graph).
    pub fn is_centralized(self) -> bool {
        matches!(self, SchemeKind::MpcCentralized | SchemeKind::GameCentralized | SchemeKind::GameCooperative)
    }

    /// Whether its agents run on the vehicles and exchange data with their neighbours (not the oracle lqr,
    /// not a centralized scheme).
    pub fn is_distributed(self) -> bool {
        !self.is_centralized() && self != SchemeKind::Lqr
    }
}

impl fmt::Display for SchemeKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown scheme name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown scheme \"{0}\": choose one of {list} (see `auvtb schemes`)", list = SchemeKind::ALL.iter().map(|s| s.name()).collect::<Vec<_>>().join(", "))]
pub struct UnknownScheme(pub String);

impl FromStr for SchemeKind {
    type Err = UnknownScheme;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        SchemeKind::ALL.iter().copied().find(|k| k.name() == s).ok_or_else(|| UnknownScheme(s.to_string()))
    }
}
