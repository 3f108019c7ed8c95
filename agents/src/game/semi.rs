//! Semi-decentralized game agents (thesis §3.3.2, Problem 3.5; accommodated: Problem 4.5, [4.30]–[4.31]).
//!
//! Agent i applies δu_i = −K_i ē_i [3.28], ē_i = [e_i; e_j, j ∈ N_i], u_i = u^*/Γ̂_i + δu_i. It measures its
//! own state; from each neighbour's [`Share`] (one step old on an ideal link) it takes the state x_j (for e_i
//! [3.20]), the formation error e_j the neighbour computed (for ē_i), the estimate Γ̂_j and, while the
//! neighbour's protocol is active, its gain message. Messages of age a are brought to step k by the free
//! error dynamics (δx(k) ≈ A^a δx(k − a)); a missing neighbour block is taken as 0 and the step is counted
//! as a fallback (step 0, before the first shares arrive). An agent with g_i = 0 forms e_i from relative
//! states alone and takes a silent neighbour in formation relative to itself; it never uses x^*
//! ([`LocalView`]).
//!
//! Gains: designed before the mission by running the [`GainExchange`] protocol to its fixed point over the
//! graph's links ([`design_exchange`]); online, every agent keeps its protocol state and, whenever it is
//! active, runs one Jacobi round per control step on the gain messages carried in `Share::gains`. A fault
//! estimate (own FDI, or a neighbour's changed `Share::gamma_hat`) changes the agent's model B_in Γ̂_n and
//! re-activates it; the new local Nash equilibrium [4.30]–[4.31] is then reached over the following steps,
//! with each agent applying its latest best response meanwhile. Once settled (and its neighbours too) an
//! agent stops sending gains.
//!
//! Performance index [4.37]: when its own estimate arrives the agent predicts its post-fault cost on the
//! neighbourhood game, from ē_i(f) (t_d back in its own history), the gains it holds (nominal) and, for the
//! accommodated gains, the Nash point of the neighbourhood game with Γ̂ reached from those gains by best
//! responses ([4.30]–[4.31] solved locally: the gains the exchange is heading for, which the agent cannot
//! know before its neighbours have answered). Γ := Γ̂ (the true Γ is unknown to the agent).

use super::coupled::GameError;
use super::coupled::solve_nash_best_response;
use super::exchange::{ExchangeStats, GainExchange, GainMessage, neighbour_delivery, run_exchange};
use super::feed_forward;
use super::index::{ErrorHistory, IndexInputs, PredictedCost, delay_steps, own_cost_weights, predicted_cost};
use super::model::{VehicleBlocks, carry_forward, received_states, team_closed_loop};
use crate::controller::{ControlError, ControlUnit, Controller, Decision, Observation, Share};
use crate::design::TeamDesign;
use crate::design_error::{DesignError, GameStage};
use crate::fdi::FaultEstimate;
use crate::formation::LocalView;
use crate::riccati::spectral_radius;
use crate::stats::UnitStats;
use auv_plant::{Input, State, VehicleId};
use nalgebra::{DMatrix, DVector};

/// The design-time result of the protocol.
#[derive(Debug, Clone)]
pub struct ExchangeDesign {
    /// Every agent's protocol state at the fixed point (team order).
    pub agents: Vec<GainExchange>,
    /// Rounds, messages, bytes.
    pub stats: ExchangeStats,
    /// Spectral radius of the team closed loop with every agent's gain (fresh errors).
    pub spectral_radius: f64,
    /// The gain scale c every agent applies, and the spectral radius of the delayed loop with it
    /// ([`choose_gain_scale`]).
    pub gain_scale: (f64, f64),
}

/// Runs the gain-exchange protocol over the graph's ideal links from the own-error LQR gains.
pub fn design_exchange(design: &TeamDesign) -> Result<ExchangeDesign, ControlError> {
    design_exchange_with(design, &vec![[1.0; 3]; design.graph.len()])
}

/// As [`design_exchange`], with effectiveness estimates Γ̂ per vehicle (team order) known to every agent of
/// each neighbourhood (the accommodated fixed point [4.30]–[4.31]).
pub fn design_exchange_with(design: &TeamDesign, gamma: &[[f64; 3]]) -> Result<ExchangeDesign, ControlError> {
    let params = &design.control.game;
    let blocks = VehicleBlocks::new(&design.model, params);
    let graph = &design.graph;
    if gamma.len() != graph.len() {
        return Err(ControlError::Design(DesignError::EstimateCount {
            got: gamma.len(),
            expected: graph.len(),
            per: "vehicles",
        }));
    }
    let mut agents = (0..graph.len())
        .map(|i| {
            let mut a =
                GainExchange::new(graph, i, blocks.clone(), gamma[i], params.solver(), params.exchange_tolerance)?;
            for j in graph.closed_neighbourhood(i).into_iter().skip(1) {
                a.set_gamma(graph.ids()[j], gamma[j]);
            }
            Ok(a)
        })
        .collect::<Result<Vec<_>, GameError>>()
        .map_err(DesignError::game(GameStage::SemiStartGains))?;
    let stats = run_exchange(&mut agents, neighbour_delivery(graph), params.exchange_max_rounds)
        .map_err(DesignError::game(GameStage::SemiExchange))?;
    let gains: Vec<_> = agents
        .iter()
        .map(|a| (a.members().iter().filter_map(|m| graph.index_of(*m)).collect::<Vec<_>>(), a.gain().clone()))
        .collect();
    let rho = spectral_radius(&team_closed_loop(&blocks, &graph.w(), &gains, gamma));
    let gain_scale = choose_gain_scale(&blocks, &graph.w(), &gains, gamma);
    Ok(ExchangeDesign { agents, stats, spectral_radius: rho, gain_scale })
}

/// The team closed loop in state errors δX when agent i applies δu_i = −c K_i ē_i as it does at run time
/// on ideal links: its own e_i [3.20] from its fresh state and its neighbours' states of the last step carried
/// forward (δx̂_n(k) = A δx_n(k − 1)), and the neighbours' blocks of ē_i from their shared errors of the last
/// step, themselves formed that way, carried forward by A [3.27]. State [δX(k); δX(k − 1); δX(k − 2)].
/// With `delayed = false` every quantity is taken fresh, and the loop is similar to [`team_closed_loop`]'s
/// (the test pins that).
pub fn delayed_team_closed_loop(
    blocks: &VehicleBlocks,
    w: &DMatrix<f64>,
    gains: &[(Vec<usize>, DMatrix<f64>)],
    gamma: &[[f64; 3]],
    c: f64,
    delayed: bool,
) -> DMatrix<f64> {
    let n = w.nrows();
    let s = 6 * n;
    let a = &blocks.a;
    let mut m = DMatrix::zeros(3 * s, 3 * s);
    // δx_i(k + 1) = A δx_i(k) + B Γ_i δu_i; the history shifts down.
    for i in 0..n {
        m.view_mut((6 * i, 6 * i), (6, 6)).copy_from(a);
    }
    m.view_mut((s, 0), (s, s)).fill_with_identity();
    m.view_mut((2 * s, s), (s, s)).fill_with_identity();
    let eye = DMatrix::<f64>::identity(6, 6);
    // e_r formed `lag` steps ago from vehicle r's state then and the others' one step older carried by A
    // (fresh: all at `lag`), mapped through `k · carry` into `row` (3 × 3s).
    let add_error = |row: &mut DMatrix<f64>, k: &DMatrix<f64>, r: usize, lag: usize, carry: &DMatrix<f64>| {
        for col in 0..n {
            let wv = w[(r, col)];
            if wv == 0.0 {
                continue;
            }
            let (at, by) = if col == r || !delayed { (lag, &eye) } else { (lag + 1, a) };
            let mut v = row.view_mut((0, s * at + 6 * col), (3, 6));
            v += k * carry * by * wv;
        }
    };
    for (i, (members, k)) in gains.iter().enumerate() {
        let mut du = DMatrix::zeros(3, 3 * s);
        for (p, &j) in members.iter().enumerate() {
            let kp = k.columns(6 * p, 6).into_owned();
            if p == 0 {
                add_error(&mut du, &kp, i, 0, &eye);
            } else if delayed {
                add_error(&mut du, &kp, j, 1, a);
            } else {
                add_error(&mut du, &kp, j, 0, &eye);
            }
        }
        let bg = &blocks.b * DMatrix::from_diagonal(&DVector::from_row_slice(&gamma[i]));
        let mut rows = m.view_mut((6 * i, 0), (6, 3 * s));
        rows -= bg * du * c;
    }
    m
}

/// The gain scale c ∈ (0, 1] every agent applies (δu_i = −c K_i ē_i), and the predicted spectral radius of
/// the delayed team loop ([`delayed_team_closed_loop`]) with it. c = 1 (the thesis's gains) whenever that loop
/// is stable with them; otherwise the c of a scan over (0, 1] that minimises the radius: a fully connected
/// neighbourhood sums many one-step-old errors, and the full gains then drive a delay-induced oscillation
/// that the fresh-error prediction does not see (agents/FORMATION_NOTES.md, game-semi).
pub fn choose_gain_scale(
    blocks: &VehicleBlocks,
    w: &DMatrix<f64>,
    gains: &[(Vec<usize>, DMatrix<f64>)],
    gamma: &[[f64; 3]],
) -> (f64, f64) {
    let rho = |c: f64| spectral_radius(&delayed_team_closed_loop(blocks, w, gains, gamma, c, true));
    let at_one = rho(1.0);
    if at_one < 1.0 {
        return (1.0, at_one);
    }
    (1..20)
        .map(|k| 1.0 - 0.05 * k as f64)
        .map(|c| (c, rho(c)))
        .fold((1.0, at_one), |b, x| if x.1 < b.1 { x } else { b })
}

/// One vehicle's controller.
#[derive(Debug, Clone)]
pub struct SemiAgent {
    id: VehicleId,
    index: usize,
    design: TeamDesign,
    leader: crate::leader::LeaderTrack,
    exchange: GainExchange,
    gamma_own: [f64; 3],
    /// c of δu_i = −c K_i ē_i ([`choose_gain_scale`]; 1 unless the delayed loop needs less).
    gain_scale: f64,
    report: UnitStats,
    /// The breakdown of the last redesign's predicted post-fault index (its total is in `report`).
    predicted: Option<PredictedCost>,
    history: ErrorHistory,
}

impl SemiAgent {
    /// The agent's protocol state.
    pub fn exchange(&self) -> &GainExchange {
        &self.exchange
    }

    /// The predicted post-fault cost [4.37] of this agent (player 0 of its neighbourhood game) when its
    /// estimates switch from nominal to the current Γ̂ of the members, with the members' gains `k_nominal`
    /// applied during the detection delay; `None` before any error has been recorded.
    pub fn performance_index(
        &self,
        k_nominal: &[nalgebra::DMatrix<f64>],
        t_d: Option<f64>,
    ) -> Result<Option<super::index::PredictedCost>, ControlError> {
        let d = delay_steps(t_d, self.design.model.ts);
        let now = self.history.next_step();
        let Some(e_f) = self.history.at(now.saturating_sub(d)) else { return Ok(None) };
        let gamma_hat = self.exchange.gamma().to_vec();
        let nm = gamma_hat.len();
        let err = DesignError::game(GameStage::PerformanceIndex(Some("[4.37]")));
        let hat = self.exchange.local_game(&gamma_hat);
        let accommodated =
            solve_nash_best_response(&hat, k_nominal.to_vec(), self.exchange.solver_options()).map_err(err)?;
        let nominal_game = self.exchange.local_game(&vec![[1.0; 3]; nm]);
        let weights = own_cost_weights(nm, 0);
        let inputs = IndexInputs {
            game: &nominal_game,
            weights: &weights,
            k_nominal,
            k_accommodated: &accommodated.k,
            gamma: &gamma_hat,
            gamma_hat: &gamma_hat,
            u_star: [self.design.u_star[0], self.design.u_star[1], self.design.u_star[2]],
        };
        Ok(predicted_cost(&inputs, e_f, d).map(Some).map_err(err)?)
    }
}

/// One agent per vehicle, with the gains of the design-time protocol.
pub fn build(design: &TeamDesign) -> Result<Vec<Box<dyn Controller>>, ControlError> {
    let ex = design_exchange(design)?;
    // The fresh-error radius while the delayed loop is stable with the full gains; otherwise the delayed radius
    // with the chosen scale (also when no scale below 1 helps),
    // so that a team no scale can stabilise is refused (SchemeKind::build).
    let (gain_scale, rho_delayed) = ex.gain_scale;
    let rho = if gain_scale < 1.0 || rho_delayed >= 1.0 { rho_delayed } else { ex.spectral_radius };
    Ok(ex
        .agents
        .into_iter()
        .enumerate()
        .map(|(index, exchange)| {
            Box::new(SemiAgent {
                id: design.graph.ids()[index],
                index,
                design: design.clone(),
                leader: crate::leader::LeaderTrack::for_unit(design, Some(index)),
                predicted: None,
                report: UnitStats {
                    riccati_iterations: exchange.dare_iterations() as u64,
                    predicted_spectral_radius: Some(rho),
                    ..UnitStats::default()
                },
                exchange,
                gamma_own: [1.0; 3],
                gain_scale,
                history: ErrorHistory::default(),
            }) as Box<dyn Controller>
        })
        .collect())
}

impl Controller for SemiAgent {
    fn unit(&self) -> ControlUnit {
        ControlUnit::Agent(self.id)
    }

    fn step(&mut self, obs: &Observation<'_>) -> Result<Decision, ControlError> {
        let m = obs.own(self.id)?;

        // The protocol: neighbours' estimates and gain messages, one round while active.
        for r in obs.received {
            if let Some(g) = r.share.gamma_hat {
                self.exchange.set_gamma(r.from, g);
            }
        }
        let msgs: Vec<GainMessage> = obs.received.iter().filter_map(|r| r.share.gains.clone()).collect();
        if !msgs.is_empty() || !self.exchange.is_quiet() {
            let before = self.exchange.dare_iterations();
            self.exchange
                .receive(&msgs)
                .map_err(|e| ControlError::Solve { step: obs.step, reason: format!("gain exchange round: {e}") })?;
            let used = self.exchange.dare_iterations() - before;
            self.report.riccati_iterations += used as u64;
            self.report.redesign_iterations += used as u64; // online rounds only run after a fault estimate
        }

        // e_i [3.20] from own and neighbours' states (LocalView: no x^* unless g_i > 0); ē_i from the
        // neighbours' shared errors.
        let w = self.design.graph.w();
        let members = self.exchange.members().to_vec();
        let member_index: Vec<usize> = members.iter().filter_map(|id| self.design.graph.index_of(*id)).collect();
        let (est, mut fallback) = received_states(obs, &self.design, self.index, m.state, member_index, None);
        let mut e_bar = DVector::zeros(6 * members.len());
        for (p, id) in members.iter().enumerate().skip(1) {
            let r = obs.from(*id).cloned();
            match r.as_ref().and_then(|r| r.share.error.map(|e| (r.age, State::from(e)))) {
                Some((age, e)) => {
                    e_bar.rows_mut(6 * p, 6).copy_from(&carry_forward(&self.design.model.a, e, age));
                }
                None => fallback = true,
            }
        }
        self.leader.hear(obs.step, obs.received);
        let leader = self.leader.at(obs.step);
        let view = LocalView {
            w: &w,
            gains: self.design.graph.leader_gains(),
            formation: &self.design.formation,
            leader: leader.as_ref(),
        };
        let e_own = view.error(self.index, |l| est[l].or_else(|| view.absent(l)));
        e_bar.rows_mut(0, 6).copy_from(&e_own);
        let du = -(self.exchange.gain() * &e_bar) * self.gain_scale;
        self.history.push(obs.step, e_bar);
        let u = feed_forward(self.design.u_star, &self.gamma_own) + Input::new(du[0], du[1], du[2]);
        let share = Share {
            state: Some(m.state.into()),
            gamma_hat: Some(self.gamma_own),
            error: Some(e_own.into()),
            gains: (!self.exchange.is_quiet()).then(|| self.exchange.outgoing()),
            leader: self.leader.share(obs.step),
            ..Share::default()
        };
        Ok(Decision { commands: vec![(self.id, u)], share: Some(share), fallback })
    }

    fn design_report(&self) -> UnitStats {
        self.report.clone()
    }

    fn predicted_cost(&self) -> Option<PredictedCost> {
        self.predicted.clone()
    }

    fn on_fault_estimate(&mut self, estimate: &FaultEstimate) -> Result<(), ControlError> {
        if estimate.vehicle != self.id {
            return Ok(()); // neighbours' estimates arrive through Share::gamma_hat
        }
        self.gamma_own = estimate.gamma_hat;
        let k_nominal = self.exchange.local_gains();
        if self.exchange.set_gamma(self.id, estimate.gamma_hat) {
            if let Some(k_nominal) = k_nominal {
                self.predicted = self.performance_index(&k_nominal, estimate.delay)?;
                self.report.predicted_cost = self.predicted.as_ref().map(|p| p.total);
            }
            // Own best response to the gains last heard, at once; the neighbours follow over the links.
            let before = self.exchange.dare_iterations();
            self.exchange.receive(&[]).map_err(DesignError::game(GameStage::SemiAccommodated))?;
            let used = self.exchange.dare_iterations() - before;
            self.report.riccati_iterations += used as u64;
            self.report.redesigns += 1;
            self.report.redesign_iterations += used as u64;
        }
        Ok(())
    }
}
