//! The central unit of the centralized game schemes (thesis §3.2.2–§3.2.3, Problems 3.2, 3.3, 4.2, 4.3).
//!
//! It holds every vehicle's measurement, forms E = (W ⊗ I_6) δX over the complete graph [3.5] and applies
//! δu_i = −K̄_i E [3.12] / [3.17], u_i = u^*/Γ̂_i + δu_i. The gains come from
//!
//! * non-cooperative: the N coupled AREs [3.13]–[3.14] (Theorem 2.2), by [`solve_nash`];
//! * cooperative: the Pareto DARE [3.18]–[3.19] at the Nash-bargaining weights of Algorithm 3.1, with the
//!   non-cooperative costs as threat point (Remark 3.4).
//!
//! At t_f + t_d every vehicle's Γ̂ reaches the central unit and the design is recomputed with B̄_j Γ̂_j
//! ([4.7]–[4.8] and [4.17]–[4.18]); bargaining then re-weights α.

use super::bargaining::{Bargain, bargain_with, nash_bargaining};
use super::class_game::{ClassGame, ClassNash};
use super::coupled::{NashSolution, solve_nash_from};
use super::index::{ErrorHistory, IndexInputs, PredictedCost, delay_steps, predicted_cost, predicted_cost_on_classes};
use super::lyapunov::expected_cost;
use super::model::{VehicleBlocks, carry_forward_with, state_error, sub_game};
use super::{GameParams, feed_forward};
use crate::controller::{ControlError, ControlUnit, Controller, Decision, Observation};
use crate::design::TeamDesign;
use crate::design_error::{DesignError, GameStage};
use crate::fdi::FaultEstimate;
use crate::formation::{VirtualLeader, team_formation_error};
use crate::stats::UnitStats;
use auv_plant::{Input, State};
use nalgebra::{DMatrix, DVector};

/// Which centralized game.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Nash equilibrium of the N-player game (Problem 3.2 / 4.2).
    NonCooperative,
    /// Pareto-efficient control at the Nash-bargaining weights (Problem 3.3 / 4.3).
    Cooperative,
}

/// A centralized design.
#[derive(Debug, Clone)]
pub struct CentralDesign {
    /// K̄ = [K̄_1; …; K̄_N] (3N × 6N).
    pub k: DMatrix<f64>,
    /// The non-cooperative solution (also the cooperative game's threat point).
    pub nash: CentralNash,
    /// The bargaining outcome (cooperative only).
    pub bargain: Option<Bargain>,
    /// Riccati iterations (coupled recursion plus, cooperative, every DARE of the bargaining).
    pub iterations: usize,
    /// Spectral radius of the applied closed loop.
    pub spectral_radius: f64,
}

/// The non-cooperative equilibrium of a centralized design: on the classes of players the team game
/// cannot tell apart when it has them ([`ClassGame`]: the complete graph with class-wise pinning and Γ̂,
/// O(1) in N), else every P_i written out.
#[derive(Debug, Clone, PartialEq)]
pub enum CentralNash {
    /// Solved on the game's classes.
    Classes(ClassNash),
    /// Solved on the whole game.
    Dense(NashSolution),
}

impl CentralNash {
    /// Iterations of the coupled recursion (t_Iter).
    pub fn iterations(&self) -> usize {
        match self {
            CentralNash::Classes(c) => c.iterations,
            CentralNash::Dense(d) => d.iterations,
        }
    }

    /// Every player's expected cost tr P_i.
    pub fn costs(&self) -> Vec<f64> {
        match self {
            CentralNash::Classes(c) => c.costs(),
            CentralNash::Dense(d) => d.p.iter().map(expected_cost).collect(),
        }
    }

    /// Every K_i and P_i written out (6N × 6N per player: for reports and checks, not for large teams).
    pub fn to_dense(&self) -> NashSolution {
        match self {
            CentralNash::Classes(c) => c.to_dense(),
            CentralNash::Dense(d) => d.clone(),
        }
    }
}

/// Designs the centralized game on `design.graph` with effectiveness estimates `gamma` (one per vehicle).
pub fn design(design: &TeamDesign, mode: Mode, gamma: &[[f64; 3]]) -> Result<CentralDesign, ControlError> {
    design_from(design, mode, gamma, None)
}

/// As [`design`], the Nash solve warm-started from `previous` (the P_i of the design in use, for a redesign
/// after a fault: Problems 4.2–4.3 change one vehicle's B̄_j Γ̂_j, so the new equilibrium is near the old).
/// The result is the same fixed point to the solver's tolerance; only the iterations it takes differ.
pub fn design_from(
    design: &TeamDesign,
    mode: Mode,
    gamma: &[[f64; 3]],
    previous: Option<&CentralNash>,
) -> Result<CentralDesign, ControlError> {
    let params: &GameParams = &design.control.game;
    let blocks = VehicleBlocks::new(&design.model, params);
    let w = design.graph.w();
    let opts = params.solver();
    let nash_err = DesignError::game(GameStage::CentralizedNash);
    let coop_err = DesignError::game(GameStage::Cooperative);
    let stack = |k: &[DMatrix<f64>]| {
        let mut out = DMatrix::zeros(3 * k.len(), 6 * k.len());
        for (i, ki) in k.iter().enumerate() {
            out.rows_mut(3 * i, 3).copy_from(ki);
        }
        out
    };
    let class_game = ClassGame::of_team(&blocks, &w, gamma);
    let (nash, k, spectral_radius) = if let Some(cg) = &class_game {
        let start = match previous {
            Some(CentralNash::Classes(prev)) => cg.start_from(prev),
            _ => None,
        };
        let nash = cg.solve_nash(start, &opts).map_err(nash_err)?;
        let (k, rho) = (nash.gain_matrix(), nash.spectral_radius);
        (CentralNash::Classes(nash), k, rho)
    } else {
        let all: Vec<usize> = (0..design.graph.len()).collect();
        let game = sub_game(&blocks, &w, &all, gamma);
        let start = match previous {
            Some(prev) => prev.to_dense().p,
            None => game.q.clone(),
        };
        let nash = solve_nash_from(&game, start, &opts).map_err(nash_err)?;
        let (k, rho) = (stack(&nash.k), nash.spectral_radius);
        (CentralNash::Dense(nash), k, rho)
    };
    let iterations = nash.iterations();
    match mode {
        Mode::NonCooperative => Ok(CentralDesign { k, iterations, spectral_radius, nash, bargain: None }),
        Mode::Cooperative => {
            let threat = nash.costs();
            let n = threat.len();
            let bargain = match &class_game {
                Some(cg) => bargain_with(n, &threat, 2000, |alpha| cg.pareto(&cg.class_means(alpha), &opts)),
                None => {
                    let all: Vec<usize> = (0..n).collect();
                    nash_bargaining(&sub_game(&blocks, &w, &all, gamma), &threat, &opts, 2000)
                }
            }
            .map_err(coop_err)?;
            Ok(CentralDesign {
                k: stack(&bargain.solution.k),
                iterations: iterations + bargain.riccati_iterations,
                spectral_radius: bargain.solution.spectral_radius,
                nash,
                bargain: Some(bargain),
            })
        }
    }
}

/// The central unit.
#[derive(Debug, Clone)]
pub struct GameCentral {
    mode: Mode,
    design: TeamDesign,
    leader: crate::leader::LeaderTrack,
    gamma: Vec<[f64; 3]>,
    current: CentralDesign,
    report: UnitStats,
    /// The breakdown of the last redesign's predicted post-fault index (its total is in `report`).
    predicted: Option<PredictedCost>,
    history: ErrorHistory,
    /// The input deviations δu it commanded, per step (stacked 3n), to carry stale measurements forward.
    commanded: ErrorHistory,
}

/// Row blocks K̄_i of a stacked gain.
fn split_gain(k: &DMatrix<f64>) -> Vec<DMatrix<f64>> {
    (0..k.nrows() / 3).map(|i| k.rows(3 * i, 3).into_owned()).collect()
}

impl GameCentral {
    /// Designs the nominal controller.
    pub fn new(design: &TeamDesign, mode: Mode) -> Result<Self, ControlError> {
        let gamma = vec![[1.0; 3]; design.graph.len()];
        let current = self::design(design, mode, &gamma)?;
        let report = UnitStats {
            riccati_iterations: current.iterations as u64,
            predicted_spectral_radius: Some(current.spectral_radius),
            alpha: current.bargain.as_ref().map(|b| b.alpha.clone()),
            ..UnitStats::default()
        };
        Ok(Self {
            mode,
            design: design.clone(),
            leader: crate::leader::LeaderTrack::seen(VirtualLeader::new(
                design.model.clone(),
                design.leader_initial,
                design.u_star,
            )),
            gamma,
            current,
            report,
            predicted: None,
            history: ErrorHistory::default(),
            commanded: ErrorHistory::default(),
        })
    }

    /// The predicted post-fault cost [4.14] (summed over the agents; non-cooperative) or [4.24] (the
    /// team's α^*-weighted cost; cooperative) of switching from `nominal` to `accommodated` with the
    /// estimates `gamma_hat`, true effectiveness `gamma`, from E(f) with a delay of `d` steps.
    pub fn performance_index(
        &self,
        nominal: &CentralDesign,
        accommodated: &CentralDesign,
        gamma: &[[f64; 3]],
        gamma_hat: &[[f64; 3]],
        e_f: &DVector<f64>,
        d: u64,
    ) -> Result<PredictedCost, ControlError> {
        let blocks = VehicleBlocks::new(&self.design.model, &self.design.control.game);
        let all: Vec<usize> = (0..self.design.graph.len()).collect();
        let w = self.design.graph.w();
        let weights = match &accommodated.bargain {
            Some(b) => b.alpha.clone(),
            None => vec![1.0; all.len()],
        };
        let u_star = [self.design.u_star[0], self.design.u_star[1], self.design.u_star[2]];
        let stage = DesignError::game(GameStage::PerformanceIndex(None));
        // With Γ := Γ̂ and a team with classes, on the classes (O(N) in memory: the whole game's N weights
        // of 6N × 6N are 0.9 GB at 100 vehicles).
        let classes = if gamma == gamma_hat { ClassGame::of_team(&blocks, &w, gamma_hat) } else { None };
        if let Some(cg) = classes {
            let on_classes = predicted_cost_on_classes(&cg, &weights, &nominal.k, &accommodated.k, u_star, e_f, d);
            if let Some(p) = on_classes.map_err(stage)? {
                return Ok(p);
            }
        }
        let game = sub_game(&blocks, &w, &all, &vec![[1.0; 3]; all.len()]);
        let (kn, ka) = (split_gain(&nominal.k), split_gain(&accommodated.k));
        let inputs = IndexInputs {
            game: &game,
            weights: &weights,
            k_nominal: &kn,
            k_accommodated: &ka,
            gamma,
            gamma_hat,
            u_star,
        };
        Ok(predicted_cost(&inputs, e_f, d).map_err(stage)?)
    }

    /// The design in use.
    pub fn current(&self) -> &CentralDesign {
        &self.current
    }

    /// The bargaining weights α in use (cooperative only).
    pub fn alpha(&self) -> Option<&[f64]> {
        self.current.bargain.as_ref().map(|b| b.alpha.as_slice())
    }

    /// The Γ̂ the design uses.
    pub fn gamma_hat(&self) -> &[[f64; 3]] {
        &self.gamma
    }
}

impl Controller for GameCentral {
    fn unit(&self) -> ControlUnit {
        ControlUnit::Central
    }

    fn step(&mut self, obs: &Observation<'_>) -> Result<Decision, ControlError> {
        let ids = self.design.graph.ids().to_vec();
        let mut dx: Vec<State> = Vec::with_capacity(ids.len());
        for (i, id) in ids.iter().enumerate() {
            let m = obs.own(*id)?;
            // A measurement `age` steps old is compared with the reference of its own time and carried
            // forward by the error dynamics with the inputs this unit commanded since:
            // δx(t + 1) = A δx(t) + B Γ̂ δu(t) [2.24], [4.2].
            let sent = obs.step.saturating_sub(m.age);
            // The central unit sees the leader: `at` is always Some.
            let reference = self.design.formation.desired(i, &self.leader.at(sent).unwrap_or_else(State::zeros));
            let g = Input::from(self.gamma[i]);
            let inputs: Vec<Input> = (sent..obs.step)
                .map(|t| match self.commanded.at(t).filter(|_| t < self.commanded.next_step()) {
                    Some(du) => Input::new(du[3 * i], du[3 * i + 1], du[3 * i + 2]).component_mul(&g),
                    None => Input::zeros(),
                })
                .collect();
            dx.push(carry_forward_with(&self.design.model, state_error(&m.state, &reference), &inputs));
        }
        let e = team_formation_error(&self.design.graph, &dx);
        let du = -(&self.current.k * &e);
        self.history.push(obs.step, e);
        self.commanded.push(obs.step, du.clone());
        let commands = ids
            .iter()
            .enumerate()
            .map(|(i, id)| {
                let ff = feed_forward(self.design.u_star, &self.gamma[i]);
                (*id, ff + Input::new(du[3 * i], du[3 * i + 1], du[3 * i + 2]))
            })
            .collect();
        Ok(Decision { commands, share: None, fallback: false })
    }

    fn design_report(&self) -> UnitStats {
        self.report.clone()
    }

    fn predicted_cost(&self) -> Option<PredictedCost> {
        self.predicted.clone()
    }

    fn on_fault_estimate(&mut self, estimate: &FaultEstimate) -> Result<(), ControlError> {
        let Some(i) = self.design.graph.index_of(estimate.vehicle) else {
            return Ok(());
        };
        if self.gamma[i] == estimate.gamma_hat {
            return Ok(());
        }
        let mut gamma = self.gamma.clone();
        gamma[i] = estimate.gamma_hat;
        // Problems 4.2 / 4.3: the whole design with B̄_j Γ̂_j (bargaining re-weights α).
        let current = design_from(&self.design, self.mode, &gamma, Some(&self.current.nash))?;
        // [4.14]/[4.24] at the moment the estimate arrives, with Γ := Γ̂ (the true Γ is unknown here).
        let d = delay_steps(estimate.delay, self.design.model.ts);
        let now = self.history.next_step();
        let e_f = self.history.at(now.saturating_sub(d)).cloned();
        if let Some(e_f) = e_f {
            let p = self.performance_index(&self.current, &current, &gamma, &gamma, &e_f, d)?;
            self.report.predicted_cost = Some(p.total);
            self.predicted = Some(p);
        }
        self.report.riccati_iterations += current.iterations as u64;
        self.report.redesigns += 1;
        self.report.redesign_iterations += current.iterations as u64;
        self.report.predicted_spectral_radius = Some(current.spectral_radius);
        self.report.alpha = current.bargain.as_ref().map(|b| b.alpha.clone());
        self.current = current;
        self.gamma = gamma;
        Ok(())
    }
}

/// The scheme's one control unit.
pub fn build(design: &TeamDesign, mode: Mode) -> Result<Vec<Box<dyn Controller>>, ControlError> {
    Ok(vec![Box::new(GameCentral::new(design, mode)?)])
}
