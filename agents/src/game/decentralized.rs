//! Decentralized game agents (thesis §3.4.2, Problem 3.7; accommodated: Problem 4.7, [4.42]–[4.43]).
//!
//! Agent i alone solves the |N̄_i| coupled AREs [3.37]–[3.38] of the game among its closed neighbourhood on
//! the augmented model [3.31] (player j ∈ N̄_i penalising its own block z_j, [3.34]) and applies only its own
//! gain: δu_i = −K_ii ē_i [3.36]. Only states are exchanged (`Share::state`), so agent i forms the blocks of
//! ē_i from the states it holds: e_m ≈ Σ_{l∈N̄_i} w_ml δx_l, the agents outside N̄_i taken at steady state
//! (δx_l = 0) as [3.31] assumes — by an agent that sees the leader; an agent with g_i = 0 takes them in
//! formation relative to itself and never uses x^* ([`LocalView`]). Neighbours' states of age a are carried
//! forward on x(t+1) = A x + B u^* (δx(k) = A^a δx(k − a)). After a fault only its own Γ̂_i enters, B_ii Γ̂_i (Problem 4.7).

use super::coupled::{NashSolution, solve_nash};
use super::feed_forward;
use super::index::{ErrorHistory, IndexInputs, PredictedCost, delay_steps, own_cost_weights, predicted_cost};
use super::model::{VehicleBlocks, received_states, sub_game, team_closed_loop};
use crate::controller::{ControlError, ControlUnit, Controller, Decision, Observation, Share};
use crate::design::TeamDesign;
use crate::design_error::{DesignError, GameStage};
use crate::fdi::FaultEstimate;
use crate::formation::LocalView;
use crate::riccati::spectral_radius;
use crate::stats::UnitStats;
use auv_plant::{Input, VehicleId};
use nalgebra::DVector;

/// Agent i's local game [3.37]–[3.38] with own estimate Γ̂_i (neighbours nominal).
pub fn local_game(design: &TeamDesign, i: usize, gamma_own: [f64; 3]) -> Result<NashSolution, ControlError> {
    let params = &design.control.game;
    let blocks = VehicleBlocks::new(&design.model, params);
    let members = design.graph.closed_neighbourhood(i);
    let mut gamma = vec![[1.0; 3]; members.len()];
    gamma[0] = gamma_own;
    let game = sub_game(&blocks, &design.graph.w(), &members, &gamma);
    Ok(solve_nash(&game, &params.solver())
        .map_err(DesignError::game(GameStage::Decentralized(design.graph.ids()[i])))?)
}

/// One vehicle's controller.
#[derive(Debug, Clone)]
pub struct DecAgent {
    id: VehicleId,
    index: usize,
    members: Vec<usize>,
    design: TeamDesign,
    leader: crate::leader::LeaderTrack,
    solution: NashSolution,
    gamma_own: [f64; 3],
    report: UnitStats,
    /// The breakdown of the last redesign's predicted post-fault index (its total is in `report`).
    predicted: Option<PredictedCost>,
    history: ErrorHistory,
}

impl DecAgent {
    /// The local game solution in use.
    pub fn solution(&self) -> &NashSolution {
        &self.solution
    }

    fn local_gammas(&self, own: [f64; 3]) -> Vec<[f64; 3]> {
        (0..self.members.len()).map(|p| if p == 0 { own } else { [1.0; 3] }).collect()
    }

    /// The predicted post-fault cost [4.49] of agent i (player 0 of its neighbourhood game) when switching
    /// from `nominal` to `accommodated`, with true effectiveness `gamma` and estimates `gamma_hat` per
    /// member of N̄_i, from ē_i(f) with a delay of `d` steps.
    pub fn performance_index(
        &self,
        nominal: &NashSolution,
        accommodated: &NashSolution,
        gamma: &[[f64; 3]],
        gamma_hat: &[[f64; 3]],
        e_f: &DVector<f64>,
        d: u64,
    ) -> Result<PredictedCost, ControlError> {
        let blocks = VehicleBlocks::new(&self.design.model, &self.design.control.game);
        let game = sub_game(&blocks, &self.design.graph.w(), &self.members, &vec![[1.0; 3]; self.members.len()]);
        let weights = own_cost_weights(self.members.len(), 0);
        let inputs = IndexInputs {
            game: &game,
            weights: &weights,
            k_nominal: &nominal.k,
            k_accommodated: &accommodated.k,
            gamma,
            gamma_hat,
            u_star: [self.design.u_star[0], self.design.u_star[1], self.design.u_star[2]],
        };
        Ok(predicted_cost(&inputs, e_f, d).map_err(DesignError::game(GameStage::PerformanceIndex(Some("[4.49]"))))?)
    }
}

/// One agent per vehicle; the predicted spectral radius is that of the team closed loop with every own gain.
pub fn build(design: &TeamDesign) -> Result<Vec<Box<dyn Controller>>, ControlError> {
    let n = design.graph.len();
    let sols = (0..n).map(|i| local_game(design, i, [1.0; 3])).collect::<Result<Vec<_>, _>>()?;
    let blocks = VehicleBlocks::new(&design.model, &design.control.game);
    let gains: Vec<_> =
        sols.iter().enumerate().map(|(i, s)| (design.graph.closed_neighbourhood(i), s.k[0].clone())).collect();
    let rho = spectral_radius(&team_closed_loop(&blocks, &design.graph.w(), &gains, &vec![[1.0; 3]; n]));
    Ok(sols
        .into_iter()
        .enumerate()
        .map(|(index, solution)| {
            Box::new(DecAgent {
                id: design.graph.ids()[index],
                index,
                members: design.graph.closed_neighbourhood(index),
                design: design.clone(),
                leader: crate::leader::LeaderTrack::for_unit(design, Some(index)),
                predicted: None,
                report: UnitStats {
                    riccati_iterations: solution.iterations as u64,
                    predicted_spectral_radius: Some(rho),
                    ..UnitStats::default()
                },
                solution,
                gamma_own: [1.0; 3],
                history: ErrorHistory::default(),
            }) as Box<dyn Controller>
        })
        .collect())
}

impl Controller for DecAgent {
    fn unit(&self) -> ControlUnit {
        ControlUnit::Agent(self.id)
    }

    fn step(&mut self, obs: &Observation<'_>) -> Result<Decision, ControlError> {
        let m = obs.own(self.id)?;
        // x̂_l for l ∈ N̄_i: own measured, neighbours' shared states carried forward to k.
        let (est, fallback) =
            received_states(obs, &self.design, self.index, m.state, self.members.iter().copied(), None);
        // The blocks e_m of ē_i [3.31] as this agent can form them (LocalView: no x^* unless g_i > 0).
        self.leader.hear(obs.step, obs.received);
        let leader = self.leader.at(obs.step);
        let w = self.design.graph.w();
        let view = LocalView {
            w: &w,
            gains: self.design.graph.leader_gains(),
            formation: &self.design.formation,
            leader: leader.as_ref(),
        };
        let mut e_bar = DVector::zeros(6 * self.members.len());
        for (p, &mrow) in self.members.iter().enumerate() {
            let e = view.error(mrow, |l| est[l].or_else(|| view.absent(l)));
            e_bar.rows_mut(6 * p, 6).copy_from(&e);
        }
        let du = -(&self.solution.k[0] * &e_bar);
        self.history.push(obs.step, e_bar);
        let u = feed_forward(self.design.u_star, &self.gamma_own) + Input::new(du[0], du[1], du[2]);
        let share = Share { state: Some(m.state.into()), leader: self.leader.share(obs.step), ..Share::default() };
        Ok(Decision { commands: vec![(self.id, u)], share: Some(share), fallback })
    }

    fn design_report(&self) -> UnitStats {
        self.report.clone()
    }

    fn predicted_cost(&self) -> Option<PredictedCost> {
        self.predicted.clone()
    }

    fn on_fault_estimate(&mut self, estimate: &FaultEstimate) -> Result<(), ControlError> {
        if estimate.vehicle != self.id || estimate.gamma_hat == self.gamma_own {
            return Ok(()); // decentralized information: only its own FDI
        }
        let solution = local_game(&self.design, self.index, estimate.gamma_hat)?;
        // [4.49] at the moment the estimate arrives, with Γ := Γ̂ (the true Γ is unknown here).
        let d = delay_steps(estimate.delay, self.design.model.ts);
        let now = self.history.next_step();
        if let Some(e_f) = self.history.at(now.saturating_sub(d)).cloned() {
            let g = self.local_gammas(estimate.gamma_hat);
            let p = self.performance_index(&self.solution, &solution, &g, &g, &e_f, d)?;
            self.report.predicted_cost = Some(p.total);
            self.predicted = Some(p);
        }
        self.report.riccati_iterations += solution.iterations as u64;
        self.report.redesigns += 1;
        self.report.redesign_iterations += solution.iterations as u64;
        self.solution = solution;
        self.gamma_own = estimate.gamma_hat;
        Ok(())
    }
}
