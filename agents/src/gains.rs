//! The static feedback gains of the LQR baseline and the game schemes, for inspection from outside
//! (`auvtb gains --json`): every K and P a scheme designs, the state each gain acts on, and the design
//! figures (iterations, spectral radius, bargaining weights α, gain-exchange traffic).
//!
//! Each design is recomputed here with the same functions the controllers use at start-up (or, with
//! estimates Γ̂ ≠ 1, at their online redesign), so what is printed is what a run applies.

use crate::controller::ControlError;
use crate::game::centralized::{self, Mode};
use crate::game::{decentralized, semi};
use crate::lqr;
use crate::scheme::{SchemeKind, TeamDesign};
use nalgebra::DMatrix;
use serde::Serialize;

/// A matrix as rows.
pub type Rows = Vec<Vec<f64>>;

fn rows(m: &DMatrix<f64>) -> Rows {
    (0..m.nrows()).map(|r| m.row(r).iter().copied().collect()).collect()
}

/// One player's gain (u_i = u^*/Γ̂_i − K_i z) and its cost matrix.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlayerGain {
    /// The player's vehicle.
    pub vehicle: u16,
    /// K_i (3 × dim z).
    pub k: Rows,
    /// P_i, the player's cost-to-go matrix (dim z × dim z); absent where the design has one team matrix.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub p: Option<Rows>,
    /// Whether the unit applies this gain (a decentralized agent solves its neighbours' gains too but applies
    /// only its own).
    pub applied: bool,
}

/// The gains of one control unit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UnitGains {
    /// `central`, or the vehicle of the agent.
    pub unit: String,
    /// The state z the gains act on.
    pub state: String,
    /// Vehicles whose error blocks make up z, in order.
    pub members: Vec<u16>,
    /// The players' gains.
    pub players: Vec<PlayerGain>,
    /// The team's weighted cost matrix P̄(α) (cooperative game).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub p_team: Option<Rows>,
    /// Bargaining weights α (cooperative game).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub alpha: Option<Vec<f64>>,
    /// Riccati iterations of the design (t_Iter).
    pub iterations: usize,
    /// Spectral radius of the closed loop the design predicts (the unit's own model).
    pub spectral_radius: Option<f64>,
}

/// Every unit's gains for one scheme.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GainsReport {
    /// The scheme.
    pub scheme: SchemeKind,
    /// Γ̂ per vehicle (team order) the gains were designed with.
    pub gamma_hat: Vec<[f64; 3]>,
    /// The units.
    pub units: Vec<UnitGains>,
    /// Gain-exchange protocol traffic to the fixed point (semi-decentralized game): rounds, messages, bytes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exchange: Option<crate::game::exchange::ExchangeStats>,
    /// Spectral radius of the team closed loop with every applied gain, where the scheme reports it.
    pub team_spectral_radius: Option<f64>,
}

/// Designs `kind` on `design` with estimates `gamma` (one per vehicle, team order). MPC schemes have no
/// static gain (a QP is solved every step) and give a [`ControlError::Design`] saying so.
pub fn gains(kind: SchemeKind, design: &TeamDesign, gamma: &[[f64; 3]]) -> Result<GainsReport, ControlError> {
    let ids: Vec<u16> = design.graph.ids().iter().map(|v| v.get()).collect();
    if gamma.len() != ids.len() {
        return Err(ControlError::Design(format!(
            "{} effectiveness estimates for {} vehicles",
            gamma.len(),
            ids.len()
        )));
    }
    if let Some((i, g)) =
        gamma.iter().enumerate().find(|(_, g)| g.iter().any(|v| !(v.is_finite() && *v > 0.0 && *v <= 1.0)))
    {
        return Err(ControlError::Design(format!("Γ̂ of vehicle {} is {g:?}: each entry must lie in (0, 1]", ids[i])));
    }
    let team_state = format!("E = [e_1; …; e_{}] (formation errors [3.20], 6 per vehicle)", ids.len());
    let mut report = GainsReport {
        scheme: kind,
        gamma_hat: gamma.to_vec(),
        units: Vec::new(),
        exchange: None,
        team_spectral_radius: None,
    };
    match kind {
        SchemeKind::Lqr => {
            for (i, id) in ids.iter().enumerate() {
                let (k, sol) = lqr::design_gain(design, &gamma[i])?;
                let k = DMatrix::from_column_slice(3, 6, k.as_slice());
                report.units.push(UnitGains {
                    unit: id.to_string(),
                    state: "δx_i = x_i − x_i^* (own state error)".into(),
                    members: vec![*id],
                    players: vec![PlayerGain { vehicle: *id, k: rows(&k), p: Some(rows(&sol.p)), applied: true }],
                    p_team: None,
                    alpha: None,
                    iterations: sol.iterations,
                    spectral_radius: None,
                });
            }
        }
        SchemeKind::GameCentralized | SchemeKind::GameCooperative => {
            let mode = if kind == SchemeKind::GameCentralized { Mode::NonCooperative } else { Mode::Cooperative };
            let d = centralized::design(design, mode, gamma)?;
            let (players, p_team, alpha) = match &d.bargain {
                None => (
                    ids.iter()
                        .zip(d.nash.k.iter().zip(&d.nash.p))
                        .map(|(id, (k, p))| PlayerGain { vehicle: *id, k: rows(k), p: Some(rows(p)), applied: true })
                        .collect(),
                    None,
                    None,
                ),
                Some(b) => (
                    ids.iter()
                        .zip(&b.solution.k)
                        .map(|(id, k)| PlayerGain { vehicle: *id, k: rows(k), p: None, applied: true })
                        .collect(),
                    Some(rows(&b.solution.p)),
                    Some(b.alpha.clone()),
                ),
            };
            report.team_spectral_radius = Some(d.spectral_radius);
            report.units.push(UnitGains {
                unit: "central".into(),
                state: team_state,
                members: ids.clone(),
                players,
                p_team,
                alpha,
                iterations: d.iterations,
                spectral_radius: Some(d.spectral_radius),
            });
        }
        SchemeKind::GameSemi => {
            let ex = semi::design_exchange_with(design, gamma)?;
            report.exchange = Some(ex.stats);
            report.team_spectral_radius = Some(ex.spectral_radius);
            for a in &ex.agents {
                let members: Vec<u16> = a.members().iter().map(|v| v.get()).collect();
                let k_hat = a.local_gains().ok_or_else(|| {
                    ControlError::Design(format!("agent {}: not every neighbour's gain was heard", members[0]))
                })?;
                let game = a.local_game(a.gamma());
                let p =
                    game.cost_matrix(0, &k_hat).map_err(|e| ControlError::Design(format!("P_{}: {e}", members[0])))?;
                let rho = crate::riccati::spectral_radius(&game.closed_loop(&k_hat));
                report.units.push(UnitGains {
                    unit: members[0].to_string(),
                    state: "ē_i = [e_i; e_j, j ∈ N_i] (augmented model [3.27])".into(),
                    players: vec![PlayerGain {
                        vehicle: members[0],
                        k: rows(a.gain()),
                        p: Some(rows(&p)),
                        applied: true,
                    }],
                    members,
                    p_team: None,
                    alpha: None,
                    iterations: a.dare_iterations(),
                    spectral_radius: Some(rho),
                });
            }
        }
        SchemeKind::GameDecentralized => {
            for (i, id) in ids.iter().enumerate() {
                let members: Vec<u16> = design.graph.closed_neighbourhood(i).iter().map(|&j| ids[j]).collect();
                let sol = decentralized::local_game(design, i, gamma[i])?;
                let players = members
                    .iter()
                    .zip(sol.k.iter().zip(&sol.p))
                    .enumerate()
                    .map(|(q, (m, (k, p)))| PlayerGain { vehicle: *m, k: rows(k), p: Some(rows(p)), applied: q == 0 })
                    .collect();
                report.units.push(UnitGains {
                    unit: id.to_string(),
                    state: "ē_i = [e_m, m ∈ N̄_i] (stacked model [3.31])".into(),
                    members,
                    players,
                    p_team: None,
                    alpha: None,
                    iterations: sol.iterations,
                    spectral_radius: Some(sol.spectral_radius),
                });
            }
        }
        SchemeKind::MpcCentralized | SchemeKind::MpcSemi | SchemeKind::MpcDecentralized => {
            return Err(ControlError::Design(format!(
                "{} solves a QP every step and has no static gain; gains are printed for lqr and the game schemes",
                kind.name()
            )));
        }
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn design() -> TeamDesign {
        crate::game::tests::thesis_design(5, &crate::graph::Topology::Ring)
    }

    /// The printed gains are the ones a controller applies: the decentralized agent's own gain equals the
    /// controller's, and every cooperative α sums to one.
    #[test]
    fn gains_match_the_controllers() {
        let d = design();
        let n = d.graph.len();
        let ones = vec![[1.0; 3]; n];
        let dec = gains(SchemeKind::GameDecentralized, &d, &ones).unwrap();
        let agents = decentralized::build(&d).unwrap();
        assert_eq!(agents.len(), dec.units.len());
        let sol = decentralized::local_game(&d, 2, [1.0; 3]).unwrap();
        assert_eq!(dec.units[2].players[0].k, rows(&sol.k[0]));
        assert!(dec.units.iter().all(|u| u.players.iter().filter(|p| p.applied).count() == 1));
        let coop = gains(SchemeKind::GameCooperative, &d, &ones).unwrap();
        let a = coop.units[0].alpha.as_ref().unwrap();
        assert!((a.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        let semi = gains(SchemeKind::GameSemi, &d, &ones).unwrap();
        assert!(semi.exchange.unwrap().rounds > 0);
        assert!(semi.team_spectral_radius.unwrap() < 1.0);
    }

    /// An estimate Γ̂ < 1 changes the gains (accommodation) and bad estimates are refused.
    #[test]
    fn estimates_change_gains_and_are_validated() {
        let d = design();
        let n = d.graph.len();
        let mut g = vec![[1.0; 3]; n];
        let nominal = gains(SchemeKind::Lqr, &d, &g).unwrap();
        g[1] = [0.6; 3];
        let faulty = gains(SchemeKind::Lqr, &d, &g).unwrap();
        assert_eq!(nominal.units[0], faulty.units[0]);
        assert_ne!(nominal.units[1].players[0].k, faulty.units[1].players[0].k);
        g[1] = [0.0; 3];
        assert!(gains(SchemeKind::Lqr, &d, &g).is_err());
        assert!(gains(SchemeKind::MpcSemi, &d, &vec![[1.0; 3]; n]).is_err());
        assert!(gains(SchemeKind::Lqr, &d, &[[1.0; 3]]).is_err());
    }
}
