//! The static feedback gains of the LQR baseline and the game schemes, for inspection from outside
//! (`auvtb gains --json`): every K and P a scheme designs, the state each gain acts on, and the design
//! figures (iterations, spectral radius, bargaining weights α, gain-exchange traffic).
//!
//! Each design is recomputed here with the same functions the controllers use at start-up (or, with
//! estimates Γ̂ ≠ 1, at their online redesign), so what is printed is what a run applies.

use crate::controller::ControlError;
use crate::design::TeamDesign;
use crate::design_error::{DesignError, GameStage};
use crate::game::centralized::{self, Mode};
use crate::game::{decentralized, semi};
use crate::kind::SchemeKind;
use crate::lqr;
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
        return Err(ControlError::Design(DesignError::EstimateCount {
            got: gamma.len(),
            expected: ids.len(),
            per: "vehicles",
        }));
    }
    if let Some((i, g)) =
        gamma.iter().enumerate().find(|(_, g)| g.iter().any(|v| !(v.is_finite() && *v > 0.0 && *v <= 1.0)))
    {
        return Err(ControlError::Design(DesignError::InvalidEffectiveness { vehicle: ids[i], gamma: *g }));
    }
    let mut report = GainsReport {
        scheme: kind,
        gamma_hat: gamma.to_vec(),
        units: Vec::new(),
        exchange: None,
        team_spectral_radius: None,
    };
    match kind {
        SchemeKind::Lqr | SchemeKind::LqrDistributed => lqr_gains(&mut report, design, &ids, gamma)?,
        SchemeKind::GameCentralized | SchemeKind::GameCooperative => central_gains(&mut report, design, &ids, gamma)?,
        SchemeKind::GameSemi => semi_gains(&mut report, design, gamma)?,
        SchemeKind::GameDecentralized => decentralized_gains(&mut report, design, &ids, gamma)?,
        SchemeKind::MpcCentralized | SchemeKind::MpcSemi | SchemeKind::MpcDecentralized => {
            return Err(ControlError::Design(DesignError::NoStaticGain { scheme: kind }));
        }
    }
    Ok(report)
}

/// lqr (K_i on the own state error) and lqr-distributed (c·K_i on the formation error, c from the graph).
fn lqr_gains(r: &mut GainsReport, design: &TeamDesign, ids: &[u16], gamma: &[[f64; 3]]) -> Result<(), ControlError> {
    let coupling = match r.scheme {
        SchemeKind::LqrDistributed => {
            let (k0, _) = lqr::design_gain(design, &[1.0; 3])?;
            let coupling = crate::lqr_distributed::coupling_gain(design, &k0)?;
            r.team_spectral_radius = Some(coupling.spectral_radius);
            Some(coupling)
        }
        _ => None,
    };
    for (i, id) in ids.iter().enumerate() {
        let (k, sol) = lqr::design_gain(design, &gamma[i])?;
        let k = DMatrix::from_column_slice(3, 6, k.as_slice()) * coupling.as_ref().map_or(1.0, |c| c.c);
        let state = match coupling {
            None => "δx_i = x_i − x_i^* (own state error)",
            Some(_) => "e_i (formation error [3.20]); the gain is c·K",
        };
        r.units.push(UnitGains {
            unit: id.to_string(),
            state: state.into(),
            members: vec![*id],
            players: vec![PlayerGain { vehicle: *id, k: rows(&k), p: Some(rows(&sol.p)), applied: true }],
            p_team: None,
            alpha: None,
            iterations: sol.iterations,
            spectral_radius: coupling.as_ref().map(|c| c.spectral_radius),
        });
    }
    Ok(())
}

/// game-centralized (N coupled AREs) and game-cooperative (Pareto at the bargaining weights α): one unit.
fn central_gains(
    r: &mut GainsReport,
    design: &TeamDesign,
    ids: &[u16],
    gamma: &[[f64; 3]],
) -> Result<(), ControlError> {
    let mode = if r.scheme == SchemeKind::GameCentralized { Mode::NonCooperative } else { Mode::Cooperative };
    let d = centralized::design(design, mode, gamma)?;
    let (players, p_team, alpha) = match &d.bargain {
        None => (
            ids.iter()
                .zip({
                    let nash = d.nash.to_dense();
                    nash.k.into_iter().zip(nash.p)
                })
                .map(|(id, (k, p))| PlayerGain { vehicle: *id, k: rows(&k), p: Some(rows(&p)), applied: true })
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
    r.team_spectral_radius = Some(d.spectral_radius);
    r.units.push(UnitGains {
        unit: "central".into(),
        state: format!("E = [e_1; …; e_{}] (formation errors [3.20], 6 per vehicle)", ids.len()),
        members: ids.to_vec(),
        players,
        p_team,
        alpha,
        iterations: d.iterations,
        spectral_radius: Some(d.spectral_radius),
    });
    Ok(())
}

/// game-semi: each agent's gain at the fixed point of the design-time gain exchange.
fn semi_gains(r: &mut GainsReport, design: &TeamDesign, gamma: &[[f64; 3]]) -> Result<(), ControlError> {
    let ex = semi::design_exchange_with(design, gamma)?;
    r.exchange = Some(ex.stats);
    r.team_spectral_radius = Some(ex.spectral_radius);
    for a in &ex.agents {
        let members: Vec<u16> = a.members().iter().map(|v| v.get()).collect();
        let k_hat =
            a.local_gains().ok_or_else(|| ControlError::Design(DesignError::GainsNotHeard { agent: members[0] }))?;
        let game = a.local_game(a.gamma());
        let p = game.cost_matrix(0, &k_hat).map_err(DesignError::game(GameStage::CostMatrix(members[0])))?;
        let rho = crate::riccati::spectral_radius(&game.closed_loop(&k_hat));
        r.units.push(UnitGains {
            unit: members[0].to_string(),
            state: "ē_i = [e_i; e_j, j ∈ N_i] (augmented model [3.27])".into(),
            players: vec![PlayerGain { vehicle: members[0], k: rows(a.gain()), p: Some(rows(&p)), applied: true }],
            members,
            p_team: None,
            alpha: None,
            iterations: a.dare_iterations(),
            spectral_radius: Some(rho),
        });
    }
    Ok(())
}

/// game-decentralized: each agent's local game over its closed neighbourhood; only its own gain applied.
fn decentralized_gains(
    r: &mut GainsReport,
    design: &TeamDesign,
    ids: &[u16],
    gamma: &[[f64; 3]],
) -> Result<(), ControlError> {
    for (i, id) in ids.iter().enumerate() {
        let members: Vec<u16> = design.graph.closed_neighbourhood(i).iter().map(|&j| ids[j]).collect();
        let sol = decentralized::local_game(design, i, gamma[i])?;
        let players = members
            .iter()
            .zip(sol.k.iter().zip(&sol.p))
            .enumerate()
            .map(|(q, (m, (k, p)))| PlayerGain { vehicle: *m, k: rows(k), p: Some(rows(p)), applied: q == 0 })
            .collect();
        r.units.push(UnitGains {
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
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    fn design() -> TeamDesign {
        crate::testing::TestTeam::thesis(5).build()
    }

    fn from_rows(r: &Rows) -> DMatrix<f64> {
        DMatrix::from_fn(r.len(), r[0].len(), |i, j| r[i][j])
    }

    /// The commands the scheme's controllers give at step 0 for a team displaced by known errors δx_i, fed
    /// as the runner feeds them (own measurement, neighbours' shares of age 0), against the commands the
    /// printed gains give, u_i = u^*/Γ̂_i − K_i z_i, with z_i assembled here from the δx_i as the report's
    /// `state` describes it (own error; E = (W ⊗ I)δX [3.5]; ē_i [3.27]; ē_i [3.31]). The controllers hold
    /// their own gains, so this compares what is printed with what a run applies. With `estimate`, every
    /// unit that may see it (the central unit, the vehicle's own agent) is told first.
    fn check_applied(kind: SchemeKind, d: &TeamDesign, estimate: Option<(usize, [f64; 3])>) {
        use crate::controller::{ControlUnit, MeasuredState, Observation, Received, Share};
        use crate::fdi::FaultEstimate;
        use auv_plant::State;
        let n = d.graph.len();
        let ids = d.graph.ids().to_vec();
        let mut gamma = vec![[1.0; 3]; n];
        if let Some((i, g)) = estimate {
            gamma[i] = g;
        }
        let report = gains(kind, d, &gamma).unwrap();
        let mut units = kind.build(d).unwrap();
        if let Some((i, g)) = estimate {
            let est = FaultEstimate { vehicle: ids[i], gamma_hat: g, delay: None };
            for u in units.iter_mut() {
                if matches!(u.unit(), ControlUnit::Central) || u.unit() == ControlUnit::Agent(ids[i]) {
                    u.on_fault_estimate(&est).unwrap();
                }
            }
        }
        let x_star = crate::formation::VirtualLeader::new(d.model.clone(), d.leader_initial, d.u_star).at(0);
        let dx: Vec<State> = (0..n)
            .map(|i| {
                State::from_fn(|r, _| 0.05 * ((i * 6 + r) as f64 * 0.9 + 0.3).sin() * if r < 3 { 1.0 } else { 0.2 })
            })
            .collect();
        let x: Vec<State> = (0..n).map(|i| d.formation.desired(i, &x_star) + dx[i]).collect();
        let w = d.graph.w();
        // e_j = Σ_l w_jl δx_l over the whole graph (what agent j computes and shares, [3.20]).
        let e: Vec<State> = (0..n).map(|j| (0..n).map(|l| dx[l] * w[(j, l)]).sum()).collect();
        let meas: Vec<MeasuredState> = (0..n).map(|i| MeasuredState { vehicle: ids[i], age: 0, state: x[i] }).collect();
        let share = |j: usize| Share {
            state: Some(x[j].into()),
            gamma_hat: Some(gamma[j]),
            error: Some(e[j].into()),
            ..Share::default()
        };
        let mut applied = vec![None; n];
        for u in units.iter_mut() {
            let dec = match u.unit() {
                ControlUnit::Central => u.step(&Observation { step: 0, measurements: &meas, received: &[] }).unwrap(),
                ControlUnit::Agent(id) => {
                    let i = d.graph.index_of(id).unwrap();
                    let received: Vec<Received> = d
                        .graph
                        .neighbours(i)
                        .into_iter()
                        .map(|j| Received { from: ids[j], age: 0, share: share(j) })
                        .collect();
                    u.step(&Observation { step: 0, measurements: &meas[i..=i], received: &received }).unwrap()
                }
            };
            for (id, cmd) in dec.commands {
                applied[d.graph.index_of(id).unwrap()] = Some(cmd);
            }
        }
        // The printed gains applied by hand.
        let stack =
            |blocks: &[State]| DVector::from_iterator(6 * blocks.len(), blocks.iter().flat_map(|b| b.iter().copied()));
        for unit in &report.units {
            for pl in unit.players.iter().filter(|p| p.applied) {
                let i = ids.iter().position(|v| v.get() == pl.vehicle).unwrap();
                let idx: Vec<usize> =
                    unit.members.iter().map(|m| ids.iter().position(|v| v.get() == *m).unwrap()).collect();
                let z = match kind {
                    SchemeKind::Lqr => stack(&[dx[i]]),
                    // E over the whole team; ē_i = [e_m, m ∈ N̄_i] with e_m formed from N̄_i's states only.
                    SchemeKind::GameCentralized | SchemeKind::GameCooperative => stack(&e),
                    SchemeKind::GameDecentralized => stack(
                        &idx.iter().map(|&m| idx.iter().map(|&l| dx[l] * w[(m, l)]).sum::<State>()).collect::<Vec<_>>(),
                    ),
                    // ē_i = [e_i; e_j, j ∈ N_i], e_i from the states it holds, e_j as shared.
                    SchemeKind::GameSemi => stack(&idx.iter().map(|&m| e[m]).collect::<Vec<_>>()),
                    _ => unreachable!(),
                };
                let k = from_rows(&pl.k);
                let rows = if k.nrows() == 3 * n
                    && matches!(kind, SchemeKind::GameCentralized | SchemeKind::GameCooperative)
                {
                    k.rows(3 * i, 3).into_owned()
                } else {
                    k
                };
                let du = -(rows * z);
                let want: Vec<f64> = (0..3).map(|a| d.u_star[a] / gamma[i][a] + du[a]).collect();
                let got = applied[i].unwrap_or_else(|| panic!("{kind}: no command for vehicle {}", pl.vehicle));
                for a in 0..3 {
                    assert!(
                        (got[a] - want[a]).abs() <= 1e-9 * (1.0 + want[a].abs()),
                        "{kind} vehicle {} axis {a}: controller {} vs printed gains {}",
                        pl.vehicle,
                        got[a],
                        want[a]
                    );
                }
            }
        }
        assert!(applied.iter().all(Option::is_some), "{kind}: every vehicle commanded");
    }

    /// The printed gains are the ones the controllers apply, nominal and after an estimate Γ̂ (the semi
    /// scheme reaches its accommodated fixed point only over several exchange rounds, so nominal only).
    #[test]
    fn printed_gains_are_the_applied_ones() {
        let d = design();
        for kind in [
            SchemeKind::Lqr,
            SchemeKind::GameCentralized,
            SchemeKind::GameCooperative,
            SchemeKind::GameSemi,
            SchemeKind::GameDecentralized,
        ] {
            check_applied(kind, &d, None);
            if kind != SchemeKind::GameSemi {
                check_applied(kind, &d, Some((1, [0.6, 0.9, 1.0])));
            }
        }
        let coop = gains(SchemeKind::GameCooperative, &d, &vec![[1.0; 3]; d.graph.len()]).unwrap();
        let a = coop.units[0].alpha.as_ref().unwrap();
        assert!((a.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        let semi = gains(SchemeKind::GameSemi, &d, &vec![[1.0; 3]; d.graph.len()]).unwrap();
        assert!(semi.exchange.unwrap().rounds > 0);
        assert!(semi.team_spectral_radius.unwrap() < 1.0);
    }

    /// The printed LQR gain against the Riccati difference equation iterated to its fixed point here
    /// (value iteration from P = Q, not the doubling solver the design uses), with B Γ̂.
    #[test]
    fn printed_lqr_gain_matches_value_iteration() {
        let d = design();
        let g = [0.6, 0.9, 1.0];
        let mut gamma = vec![[1.0; 3]; d.graph.len()];
        gamma[1] = g;
        let report = gains(SchemeKind::Lqr, &d, &gamma).unwrap();
        for (i, gi) in gamma.iter().enumerate() {
            let a = DMatrix::from_column_slice(6, 6, d.model.a.as_slice());
            let b = DMatrix::from_column_slice(6, 3, d.model.b.as_slice())
                * DMatrix::from_diagonal(&DVector::from_column_slice(gi));
            let w = d.control.lqr.weights;
            let q = DMatrix::from_fn(6, 6, |r, c| if r == c && r < 3 { w.q[r] } else { 0.0 });
            let r = DMatrix::from_diagonal(&DVector::from_column_slice(&w.r));
            let mut p = q.clone();
            let mut k = DMatrix::zeros(3, 6);
            for it in 0..200_000 {
                let s = &r + b.transpose() * &p * &b;
                k = s.lu().solve(&(b.transpose() * &p * &a)).unwrap();
                let next = &q + a.transpose() * &p * (&a - &b * &k);
                let next = (&next + next.transpose()) * 0.5;
                let change = (&next - &p).abs().max() / next.abs().max();
                p = next;
                if change < 1e-14 {
                    break;
                }
                assert!(it < 199_999, "value iteration did not settle");
            }
            let printed = from_rows(&report.units[i].players[0].k);
            let pp = from_rows(report.units[i].players[0].p.as_ref().unwrap());
            let rel = (&printed - &k).abs().max() / k.abs().max();
            assert!(rel < 1e-6, "vehicle {}: K differs by {rel:e}", i + 1);
            let rel = (&pp - &p).abs().max() / p.abs().max();
            assert!(rel < 1e-6, "vehicle {}: P differs by {rel:e}", i + 1);
        }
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
