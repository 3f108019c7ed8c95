//! Semi-decentralized MPC, Problem 3.4: each agent solves its own QP over δũ_i, and its neighbours'
//! previous optimal sequences δũ_j(k−1) enter its prediction as known inputs [3.24b]:
//!
//! ```text
//! e_i(h+1|k) = A e_i(h|k) + w_ii B δu_i(h|k) + Σ_{j∈N_i} w_ij B δu_j(h|k−1)
//! ```
//!
//! The neighbour sequence is the plan j shared, shifted by its age (one step when fresh) with its last
//! element repeated; a missing plan counts as zero. Each agent broadcasts its state estimate x̂_i(k) and its
//! N_p-step plan δu_i(k … k+N_p−1) every step.
//!
//! Fault accommodation, Problem 4.4: an agent's FDI reports its own Γ̂_i; it rebuilds its QP once on
//! (A, w_ii B Γ̂_i) with δu_i = u_i − u^*/Γ̂_i [4.2], the shifted bounds δU^f [4.4d] and the DARE terminal cost
//! of the new model, and from then on puts Γ̂_i in `Share::gamma_hat`. A neighbour reads Γ̂_j from the
//! shares it receives and redesigns the part of its prediction that depends on it: the known-input term
//! Σ_j w_ij B Γ̂_j δũ_j(k−1) and the carry-forward of j's stale state (its own QP's hessian and bounds depend
//! on Γ̂_i alone, so no re-factorisation is needed for a neighbour's change).

use super::neighbours::TeamKnowledge;
use super::{
    ErrorModel, MpcQp, NOMINAL, check_design, checked_gamma, faulty_b, feed_forward, formation_qp_faulty, solve_error,
    vehicle_matrices,
};
use crate::controller::{ControlError, ControlUnit, Controller, Decision, Observation, Share};
use crate::design::TeamDesign;
use crate::design_error::DesignError;
use crate::fdi::FaultEstimate;
use crate::stats::UnitStats;
use auv_plant::{Input, VehicleId};
use nalgebra::{DMatrix, DVector};

/// The controller on board vehicle i.
#[derive(Debug)]
pub struct SemiDecentralizedMpc {
    id: VehicleId,
    index: usize,
    neighbours: Vec<usize>,
    closed: Vec<usize>,
    w: DMatrix<f64>,
    b: DMatrix<f64>,
    np: usize,
    knowledge: TeamKnowledge,
    qp: MpcQp,
    report: UnitStats,
    design: TeamDesign,
    /// Γ̂ of every vehicle as this agent knows it: its own from its FDI, its neighbours' from their shares.
    gammas: Vec<[f64; 3]>,
    /// How many times a neighbour's changed Γ̂ was taken into the prediction.
    neighbour_updates: usize,
    /// The coupling c of κ_i = c·w_ii.
    coupling: f64,
    /// The known additive terms d(0 … N_p − 1) of the step in progress (kept to spare N_p allocations a step).
    d: Vec<DVector<f64>>,
}

fn own_model(design: &TeamDesign, w: &DMatrix<f64>, index: usize, gamma: &[f64; 3], coupling: f64) -> ErrorModel {
    let (a, b, _) = vehicle_matrices(design);
    ErrorModel { a, b: faulty_b(&b, gamma) * (w[(index, index)] * coupling), blocks: 1, inputs: 1, kron: None }
}

/// Agent i's unconstrained semi-decentralized law as two gains: its decision U_i(k) (N_c input blocks) is
///
/// ```text
/// U_i(k) = K_e e_i(k) + H Σ_{j∈N_i} w_ij U_j(k−1),      e_i = Σ_j w_ij δx_j   [3.21]
/// ```
///
/// K_e from the QP's minimiser on a unit error, H on a unit neighbour decision whose plan, shifted by one
/// step [3.24b], enters the prediction as B U_j(min(h+1, N_c−1)). Agents with the same w_ii share a QP and
/// so a law.
#[derive(Debug, Clone)]
struct SemiLaw {
    k_e: DMatrix<f64>,
    h: DMatrix<f64>,
}

impl SemiLaw {
    fn of(qp: &MpcQp, b: &DMatrix<f64>, np: usize, nc: usize) -> Result<Self, ControlError> {
        let none = || ControlError::Design(DesignError::QpNoMinimiser { scheme: "semi-decentralized MPC" });
        let zeros = vec![DVector::zeros(6); np];
        let mut k_e = DMatrix::zeros(3 * nc, 6);
        for c in 0..6 {
            let u = qp.unconstrained_decision(&DVector::from_fn(6, |r, _| f64::from(u8::from(r == c))), &zeros);
            k_e.set_column(c, &u.ok_or_else(none)?);
        }
        let mut h = DMatrix::zeros(3 * nc, 3 * nc);
        for c in 0..3 * nc {
            let plan = DVector::from_fn(3 * nc, |r, _| f64::from(u8::from(r == c)));
            let d: Vec<DVector<f64>> = (0..np).map(|step| b * plan.rows(3 * (step + 1).min(nc - 1), 3)).collect();
            h.set_column(c, &qp.unconstrained_decision(&DVector::zeros(6), &d).ok_or_else(none)?);
        }
        Ok(Self { k_e, h })
    }
}

/// The team's closed loop under the semi-decentralized law on the linear model with ideal links and no
/// active input bound, every agent's own-input column scaled by `coupling` (1: the thesis's w_ii B).
///
/// The state is s(k) = [δX(k); U_1(k−1); …; U_N(k−1)]: every vehicle's state error and every agent's last
/// decision (its N_c input blocks; the N_p-step plan holds the last block). Agent i's decision is its
/// [`SemiLaw`], and δX moves on δx_i(k+1) = A δx_i + B δu_i(k). The map s(k) → s(k+1) is block-sparse on the
/// graph: vehicle i's rows read only the vehicles j with w_ij ≠ 0, so it is applied in O(N · degree) and
/// assembled densely only for small teams.
#[derive(Debug, Clone)]
pub struct SemiTeamLoop {
    n: usize,
    nc: usize,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    /// Row i: (j, w_ij) for every j with w_ij ≠ 0 (i itself included).
    rows: Vec<Vec<(usize, f64)>>,
    laws: Vec<SemiLaw>,
    /// Agent i's law: `laws[law_of[i]]`.
    law_of: Vec<usize>,
}

impl SemiTeamLoop {
    /// The loop of `design` at `coupling`.
    pub fn new(design: &TeamDesign, coupling: f64) -> Result<Self, ControlError> {
        let graph = &design.graph;
        let n = graph.len();
        let w = graph.w();
        let (np, nc) = (design.control.mpc.np, design.control.mpc.nc);
        let (a, b, _) = vehicle_matrices(design);
        let mut laws = Vec::new();
        let mut seen: Vec<u64> = Vec::new();
        let mut law_of = Vec::with_capacity(n);
        for i in 0..n {
            let key = w[(i, i)].to_bits();
            let at = match seen.iter().position(|k| *k == key) {
                Some(at) => at,
                None => {
                    let qp = formation_qp_faulty(design, &own_model(design, &w, i, &NOMINAL, coupling), &[NOMINAL])?.0;
                    laws.push(SemiLaw::of(&qp, &b, np, nc)?);
                    seen.push(key);
                    laws.len() - 1
                }
            };
            law_of.push(at);
        }
        let rows = (0..n).map(|i| (0..n).filter(|&j| w[(i, j)] != 0.0).map(|j| (j, w[(i, j)])).collect()).collect();
        Ok(Self { n, nc, a, b, rows, laws, law_of })
    }

    /// The dimension of s: 6N + 3 N_c N.
    pub fn dim(&self) -> usize {
        6 * self.n + 3 * self.nc * self.n
    }

    fn u_offset(&self, j: usize) -> usize {
        6 * self.n + 3 * self.nc * j
    }

    /// y ← M s.
    pub fn apply(&self, s: &DVector<f64>, y: &mut DVector<f64>) {
        let m = 3 * self.nc;
        let mut e = DVector::zeros(6);
        let mut neighbour = DVector::zeros(m);
        for i in 0..self.n {
            e.fill(0.0);
            neighbour.fill(0.0);
            for &(j, wij) in &self.rows[i] {
                e.axpy(wij, &s.rows(6 * j, 6), 1.0);
                if j != i {
                    neighbour.axpy(wij, &s.rows(self.u_offset(j), m), 1.0);
                }
            }
            let law = &self.laws[self.law_of[i]];
            let mut u = y.rows_mut(self.u_offset(i), m);
            u.gemv(1.0, &law.k_e, &e, 0.0);
            u.gemv(1.0, &law.h, &neighbour, 1.0);
            let first = u.rows(0, 3).into_owned();
            let mut x = y.rows_mut(6 * i, 6);
            x.gemv(1.0, &self.a, &s.rows(6 * i, 6), 0.0);
            x.gemv(1.0, &self.b, &first, 1.0);
        }
    }

    /// M as a dense matrix.
    pub fn to_dense(&self) -> DMatrix<f64> {
        let (dim, m) = (self.dim(), 3 * self.nc);
        let mut out = DMatrix::zeros(dim, dim);
        for i in 0..self.n {
            let law = &self.laws[self.law_of[i]];
            let (ui, xi) = (self.u_offset(i), 6 * i);
            let b_ke = &self.b * law.k_e.rows(0, 3);
            let b_h = &self.b * law.h.rows(0, 3);
            for &(j, wij) in &self.rows[i] {
                out.view_mut((ui, 6 * j), (m, 6)).copy_from(&(&law.k_e * wij));
                out.view_mut((xi, 6 * j), (6, 6)).copy_from(&(&b_ke * wij));
                if j != i {
                    out.view_mut((ui, self.u_offset(j)), (m, m)).copy_from(&(&law.h * wij));
                    out.view_mut((xi, self.u_offset(j)), (6, m)).copy_from(&(&b_h * wij));
                }
            }
            let mut own = out.view_mut((xi, xi), (6, 6));
            own += &self.a;
        }
        out
    }

    /// ρ(M): dense below [`crate::spectral::DENSE_MAX`], Arnoldi on [`Self::apply`] above.
    pub fn spectral_radius(&self) -> f64 {
        crate::spectral::operator_radius(self.dim(), |x, y| self.apply(x, y), || self.to_dense())
    }
}

/// The dense matrix of [`SemiTeamLoop`] (kept for the oracle tests and small-team analysis).
pub fn team_closed_loop(design: &TeamDesign, coupling: f64) -> Result<DMatrix<f64>, ControlError> {
    Ok(SemiTeamLoop::new(design, coupling)?.to_dense())
}

impl SemiDecentralizedMpc {
    /// Designs agent `index` of the design's graph, choosing the coupling as `[control.mpc] coupling` says
    /// (every agent makes the same design-time choice from the shared graph; [`build`] makes it once).
    pub fn new(design: &TeamDesign, index: usize) -> Result<Self, ControlError> {
        let coupling = choose_coupling(design)?;
        Self::with_coupling(design, index, coupling)
    }

    /// Designs agent `index` with a given coupling.
    pub fn with_coupling(design: &TeamDesign, index: usize, coupling: CouplingChoice) -> Result<Self, ControlError> {
        check_design(design)?;
        let graph = &design.graph;
        let id = *graph
            .ids()
            .get(index)
            .ok_or_else(|| ControlError::Design(DesignError::AgentIndex { index, team: graph.len() }))?;
        let w = graph.w();
        let (_, b, _) = vehicle_matrices(design);
        let (qp, iterations) =
            formation_qp_faulty(design, &own_model(design, &w, index, &NOMINAL, coupling.c), &[NOMINAL])?;
        let knowledge = TeamKnowledge::new(
            graph,
            design.model.clone(),
            design.formation.clone(),
            crate::leader::LeaderTrack::for_unit(design, Some(index)),
        )
        .with_closed_loop(crate::lqr::design_gain(design, &[1.0; 3])?.0);
        Ok(Self {
            id,
            index,
            neighbours: graph.neighbours(index),
            closed: graph.closed_neighbourhood(index),
            w,
            b,
            np: design.control.mpc.np,
            d: vec![DVector::zeros(6); design.control.mpc.np],
            knowledge,
            qp,
            report: UnitStats {
                riccati_iterations: iterations as u64,
                predicted_spectral_radius: coupling.spectral_radius,
                ..UnitStats::default()
            },
            coupling: coupling.c,
            design: design.clone(),
            gammas: vec![NOMINAL; graph.len()],
            neighbour_updates: 0,
        })
    }

    /// The Γ̂ this agent currently believes, per vehicle index.
    pub fn gamma_hat(&self) -> &[[f64; 3]] {
        &self.gammas
    }

    /// How many neighbour Γ̂ changes were taken in.
    pub fn neighbour_updates(&self) -> usize {
        self.neighbour_updates
    }

    /// The QP (its prediction carries w_ii B Γ̂_i after a redesign).
    pub fn qp(&self) -> &MpcQp {
        &self.qp
    }

    /// Takes in the neighbours' shared Γ̂_j (semi-decentralized information: own and neighbours').
    fn observe_neighbour_gammas(&mut self, received: &[crate::controller::Received]) {
        for r in received {
            let Some(g) = r.share.gamma_hat else { continue };
            let Some(j) = self.knowledge_index(r.from) else { continue };
            if j == self.index || !self.neighbours.contains(&j) {
                continue;
            }
            let Ok(g) = checked_gamma(&g) else { continue }; // a malformed share is ignored
            if self.gammas[j] != g {
                self.gammas[j] = g;
                self.knowledge.set_gamma(j, g);
                self.neighbour_updates += 1;
            }
        }
    }

    fn knowledge_index(&self, id: VehicleId) -> Option<usize> {
        self.design.graph.index_of(id)
    }
}

/// One agent per vehicle, all with the coupling chosen once.
pub fn build(design: &TeamDesign) -> Result<Vec<Box<dyn Controller>>, ControlError> {
    let coupling = choose_coupling(design)?;
    (0..design.graph.len())
        .map(|i| SemiDecentralizedMpc::with_coupling(design, i, coupling).map(|c| Box::new(c) as Box<dyn Controller>))
        .collect()
}

/// The design-time coupling: c of κ_i = c·w_ii and the predicted team spectral radius it gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CouplingChoice {
    /// c.
    pub c: f64,
    /// ρ of [`team_closed_loop`] at c (None when the problem has no unconstrained linear law to check).
    pub spectral_radius: Option<f64>,
}

/// The largest coupling searched.
const COUPLING_MAX: f64 = 3.0;

/// Chooses the coupling as `[control.mpc] coupling` asks and refuses a design whose predicted team loop is
/// unstable (ρ ≥ 1): with `graph`, c minimises ρ([`team_closed_loop`]) over [1, 3] (golden section after a
/// coarse scan; c = 1 exactly when ρ does not fall below its value at 1); with `thesis`, c = 1.
pub fn choose_coupling(design: &TeamDesign) -> Result<CouplingChoice, ControlError> {
    check_design(design)?;
    let rho = |c: f64| -> Result<f64, ControlError> { Ok(SemiTeamLoop::new(design, c)?.spectral_radius()) };
    let r1 = match rho(1.0) {
        Ok(r) => r,
        Err(_) => return Ok(CouplingChoice { c: 1.0, spectral_radius: None }),
    };
    let mut best = (1.0, r1);
    if design.control.mpc.coupling == super::Coupling::Graph {
        // Coarse scan, then golden section around the best point.
        let grid: Vec<f64> = (1..=8).map(|i| 1.0 + (COUPLING_MAX - 1.0) * i as f64 / 8.0).collect();
        for c in grid {
            let r = rho(c)?;
            if r < best.1 {
                best = (c, r);
            }
        }
        if best.0 > 1.0 {
            let step = (COUPLING_MAX - 1.0) / 8.0;
            let (mut lo, mut hi) = ((best.0 - step).max(1.0), (best.0 + step).min(COUPLING_MAX));
            let phi = 0.5 * (5f64.sqrt() - 1.0);
            let (mut x1, mut x2) = (hi - phi * (hi - lo), lo + phi * (hi - lo));
            let (mut f1, mut f2) = (rho(x1)?, rho(x2)?);
            for _ in 0..12 {
                if f1 < f2 {
                    hi = x2;
                    (x2, f2) = (x1, f1);
                    x1 = hi - phi * (hi - lo);
                    f1 = rho(x1)?;
                } else {
                    lo = x1;
                    (x1, f1) = (x2, f2);
                    x2 = lo + phi * (hi - lo);
                    f2 = rho(x2)?;
                }
            }
            for (c, r) in [(x1, f1), (x2, f2)] {
                if r < best.1 {
                    best = (c, r);
                }
            }
        }
    }
    if best.1 >= 1.0 {
        return Err(ControlError::Design(DesignError::MpcSemiUnstable { rho: best.1, c: best.0 }));
    }
    Ok(CouplingChoice { c: best.0, spectral_radius: Some(best.1) })
}

impl Controller for SemiDecentralizedMpc {
    fn unit(&self) -> ControlUnit {
        ControlUnit::Agent(self.id)
    }

    fn step(&mut self, obs: &Observation<'_>) -> Result<Decision, ControlError> {
        let k = obs.step;
        self.knowledge.observe_step(obs, (self.id, self.index), true, &self.neighbours)?;
        self.observe_neighbour_gammas(obs.received);
        let e0 = self.knowledge.formation_error(&self.w, self.index, &self.closed, k);
        // Σ_{j∈N_i} w_ij B δũ_j(k+h | k−1), h = 0 … N_p − 1 [3.24b].
        let d = &mut self.d;
        d.iter_mut().for_each(|v| v.fill(0.0));
        for &j in &self.neighbours {
            let wij = self.w[(self.index, j)];
            let bj = faulty_b(&self.b, &self.gammas[j]);
            for (h, u) in self.knowledge.plan_from(j, k, self.np).into_iter().enumerate() {
                d[h].gemv(wij, &bj, &u, 1.0);
            }
        }
        let e0 = DVector::from_column_slice(e0.as_slice());
        let sol = self.qp.solve(&e0, &self.d).map_err(|e| solve_error(k, e))?;
        sol.count_in(&mut self.report);
        let plan: Vec<Input> = sol.sequence.iter().map(|v| Input::new(v[0], v[1], v[2])).collect();
        let own_gamma = self.gammas[self.index];
        let u = feed_forward(self.knowledge.u_star(), &own_gamma) + plan.first().copied().unwrap_or_default();
        let state = self.knowledge.state_estimate(self.index, k);
        let share = Share {
            state: Some(state.into()),
            plan: plan.iter().map(|u| [u[0], u[1], u[2]]).collect(),
            gamma_hat: (own_gamma != NOMINAL).then_some(own_gamma),
            leader: self.knowledge.leader_share(k),
            ..Share::default()
        };
        self.knowledge.observe_plan(self.index, k, plan);
        Ok(Decision { commands: vec![(self.id, u)], share: Some(share), fallback: sol.fallback })
    }

    fn design_report(&self) -> UnitStats {
        self.report.clone()
    }

    fn on_fault_estimate(&mut self, estimate: &FaultEstimate) -> Result<(), ControlError> {
        if estimate.vehicle != self.id {
            return Ok(()); // neighbours' Γ̂ arrive through their shares
        }
        let g = checked_gamma(&estimate.gamma_hat)?;
        if self.gammas[self.index] == g {
            return Ok(());
        }
        let model = own_model(&self.design, &self.w, self.index, &g, self.coupling);
        let (qp, iterations) = formation_qp_faulty(&self.design, &model, &[g])?;
        self.qp = qp;
        self.gammas[self.index] = g;
        self.knowledge.set_gamma(self.index, g);
        self.report.riccati_iterations += iterations as u64;
        self.report.redesigns += 1;
        self.report.redesign_iterations += iterations as u64;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::{MeasuredState, Received};
    use crate::mpc::{Coupling, MpcParams};
    use crate::testing::TestTeam;
    use auv_plant::State;

    fn design(g: &[f64], coupling: Coupling) -> TeamDesign {
        design_nc(g, coupling, 1)
    }

    fn design_nc(g: &[f64], coupling: Coupling, nc: usize) -> TeamDesign {
        TestTeam::thesis(g.len()).pinning(g).mpc(MpcParams { coupling, nc, ..MpcParams::default() }).build()
    }

    /// Independent oracle for [`team_closed_loop`]: the agents themselves (Clarabel QPs, shares carried as the
    /// runtime carries them) on the linear model, from a small error that keeps every bound inactive, follow
    /// s(k+1) = M s(k) step by step.
    #[test]
    fn team_closed_loop_matches_the_agents_on_the_linear_model() {
        for nc in [1, 3] {
            closed_loop_matches(nc);
        }
    }

    fn closed_loop_matches(nc: usize) {
        let d = design_nc(&[1.0, 0.0, 0.0, 0.0, 0.0], Coupling::Thesis, nc);
        let m = team_closed_loop(&d, 1.3).unwrap();
        let choice = CouplingChoice { c: 1.3, spectral_radius: None };
        let mut agents: Vec<_> = (0..5).map(|i| SemiDecentralizedMpc::with_coupling(&d, i, choice).unwrap()).collect();
        let mut leader = crate::formation::VirtualLeader::new(d.model.clone(), d.leader_initial, d.u_star);
        let dx0: Vec<State> = (0..5).map(|i| State::from_fn(|r, _| 0.01 * ((i * 6 + r) as f64 * 0.7).sin())).collect();
        let mut x: Vec<State> = (0..5).map(|i| d.formation.desired(i, &leader.at(0)) + dx0[i]).collect();
        let dim = m.nrows();
        let mut s = DVector::zeros(dim);
        let mut shares: Vec<Received> = Vec::new();
        // Step 0 has no shares yet (every neighbour is absent), so the oracle starts from the state after it.
        for k in 0..14u64 {
            let mut next_shares = Vec::new();
            let mut inputs = Vec::new();
            for (i, a) in agents.iter_mut().enumerate() {
                let meas = [MeasuredState { vehicle: d.graph.ids()[i], age: 0, state: x[i] }];
                let received: Vec<Received> = shares
                    .iter()
                    .filter(|r| d.graph.neighbours(i).contains(&d.graph.index_of(r.from).unwrap()))
                    .cloned()
                    .collect();
                let dec = a.step(&Observation { step: k, measurements: &meas, received: &received }).unwrap();
                inputs.push(dec.commands[0].1);
                next_shares.push(Received { from: d.graph.ids()[i], age: 1, share: dec.share.unwrap() });
            }
            for (xi, ui) in x.iter_mut().zip(&inputs) {
                *xi = d.model.a * *xi + d.model.b * ui;
            }
            if k > 0 {
                s = &m * &s;
                for (i, xi) in x.iter().enumerate() {
                    let dx = xi - d.formation.desired(i, &leader.at(k + 1));
                    let predicted = State::from_column_slice(s.rows(6 * i, 6).as_slice());
                    assert!(
                        (dx - predicted).abs().max() < 1e-7,
                        "nc {nc}, step {k}, vehicle {i}: {dx:?} vs {predicted:?}"
                    );
                }
            } else {
                for i in 0..5 {
                    s.rows_mut(6 * i, 6).copy_from(&(x[i] - d.formation.desired(i, &leader.at(1))));
                    let nc = d.control.mpc.nc;
                    for (h, u) in next_shares[i].share.plan.iter().take(nc).enumerate() {
                        s.rows_mut(30 + 3 * (nc * i + h), 3).copy_from_slice(u);
                    }
                }
            }
            shares = next_shares;
        }
        assert!(dx0.iter().all(|v| v.amax() > 0.0));
    }

    /// The single-leader ring: the thesis's coupling leaves the loop close to the unit circle (ρ ≈ 0.976, the
    /// margin the nonlinear plant's model error eats, see MPC_NOTES.md); the graph coupling finds c > 1 with a
    /// smaller ρ. On the all-pinned ring ρ rises with c, so the graph coupling keeps the thesis's c = 1 exactly.
    #[test]
    fn graph_coupling_moves_the_single_leader_ring_away_from_the_unit_circle() {
        let thesis = choose_coupling(&design(&[1.0, 0.0, 0.0, 0.0, 0.0], Coupling::Thesis)).unwrap();
        let graph = choose_coupling(&design(&[1.0, 0.0, 0.0, 0.0, 0.0], Coupling::Graph)).unwrap();
        let r_thesis = thesis.spectral_radius.unwrap();
        let r_graph = graph.spectral_radius.unwrap();
        assert_eq!(thesis.c, 1.0);
        assert!((r_thesis - 0.9758).abs() < 1e-3, "ρ(1) = {r_thesis}");
        assert!(graph.c > 1.05 && graph.c < 1.5, "c = {}", graph.c);
        assert!(r_graph < r_thesis - 0.02, "ρ(c) = {r_graph}");
        let pinned = choose_coupling(&design(&[1.0; 5], Coupling::Graph)).unwrap();
        assert_eq!(pinned.c, 1.0);
        assert!((pinned.spectral_radius.unwrap() - 0.8851).abs() < 1e-3);
    }

    /// The block-sparse loop's ρ on a ring of 100, every vehicle pinned, against an independent oracle: all
    /// agents then share one law and M = I ⊗ P₀ + W ⊗ G₀, so ρ(M) = max over W's eigenvalues
    /// λ_k = 3 − 2cos(2πk/N) of ρ(P₀ + λ_k G₀), a 9 × 9 problem each. The ring's slowest modes are a few
    /// 10⁻⁴ apart, so the plain Arnoldi pass does not converge and the powered one decides.
    #[test]
    fn a_long_rings_spectral_radius_matches_its_kronecker_decomposition() {
        let n = 100;
        let d = TestTeam::thesis(n).offsets(|i| nalgebra::Vector3::new(0.0, 2.0 * i as f64, 0.0)).build();
        let l = SemiTeamLoop::new(&d, 1.0).unwrap();
        assert_eq!(l.laws.len(), 1, "one law: every w_ii is 3");
        let (law, w) = (&l.laws[0], 3.0);
        let (b_ke, b_h) = (&l.b * law.k_e.rows(0, 3), &l.b * law.h.rows(0, 3));
        let mut p0 = DMatrix::zeros(9, 9);
        p0.view_mut((0, 0), (6, 6)).copy_from(&l.a);
        p0.view_mut((0, 6), (6, 3)).copy_from(&(&b_h * -w));
        p0.view_mut((6, 6), (3, 3)).copy_from(&(&law.h * -w));
        let mut g0 = DMatrix::zeros(9, 9);
        g0.view_mut((0, 0), (6, 6)).copy_from(&b_ke);
        g0.view_mut((0, 6), (6, 3)).copy_from(&b_h);
        g0.view_mut((6, 0), (3, 6)).copy_from(&law.k_e);
        g0.view_mut((6, 6), (3, 3)).copy_from(&law.h);
        let oracle = (0..n)
            .map(|k| 3.0 - 2.0 * (2.0 * std::f64::consts::PI * k as f64 / n as f64).cos())
            .map(|lambda| crate::spectral::dense_radius(&(&p0 + &g0 * lambda)))
            .fold(0.0, f64::max);
        let got = l.spectral_radius();
        assert!((got - oracle).abs() < 1e-10, "{got} vs {oracle}");
        assert!(oracle > 0.88 && oracle < 0.89, "{oracle}");
        assert_eq!(crate::spectral::arnoldi(l.dim(), |x, y| l.apply(x, y), crate::spectral::TOL), None);
        // The dense matrix gives the same products as the sparse apply.
        let m = l.to_dense();
        let x = DVector::from_fn(l.dim(), |r, _| (r as f64 * 0.61).sin());
        let mut y = DVector::zeros(l.dim());
        l.apply(&x, &mut y);
        assert!((&m * &x - &y).amax() < 1e-12 * y.amax());
    }
}
