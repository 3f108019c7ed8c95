//! The honest baseline: a distributed LQR on the formation error, δu_i = −(c / w_ii) K e_i, using only what
//! the agent can know (its own measurement, its neighbours' shared states, the leader only when g_i > 0;
//! w_ii = deg_i + g_i is local too).
//!
//! K = (R + BᵀPB)⁻¹BᵀPA is the LQR gain of one vehicle (A, B, CᵀQC, R) with `[control.lqr]`'s weights.
//! With every agent applying it to e_i = Σ_j w_ij δx_j [3.21], the team's error moves on
//!
//! ```text
//! δX(k+1) = (I ⊗ A − c D⁻¹W ⊗ B K) δX(k),      D = diag(w_ii)
//! ```
//!
//! W = ℒ + G is symmetric positive definite for a connected graph with one pinned vehicle, and D⁻¹W is
//! similar to the symmetric D^(−1/2) W D^(−1/2), so its eigenvalues λ_m are real, positive and (Gershgorin:
//! discs centred at 1 of radius ≤ 1) at most 2, whatever the graph. In that eigenbasis the team splits into
//! N vehicle-sized loops A − c λ_m B K. The normalisation by w_ii keeps a star's hub from being driven N
//! times harder than its leaves, so c stays ≥ 1/2 on every graph instead of 1/λ_max(W).
//! The coupling gain c is chosen at design time to minimise the largest of their spectral radii,
//! ρ(c) = max_m ρ(A − c λ_m B K) (the synchronising-region argument for discrete-time consensus), over
//! 0 < c ≤ 1/λ_max: no mode is driven harder than the single-vehicle LQR (c λ_m ≤ 1), whose robustness
//! on the nonlinear plant the `lqr` row shows. Without that bound the ρ-optimal c pushes the fastest mode
//! to the edge of its region: on the thesis's ring it balanced at ρ = 0.943 with c λ_max ≈ 1.4, and the
//! yaw channel chattered between ±τ_max on the nonlinear plant (J_x^s 0.64 instead of 0.02). Since A's
//! only unit-circle modes are integrators, a small enough c always stabilises, so a connected graph with a
//! pinned vehicle always has a stable design; the design is refused (never run) if the minimum is not
//! below 1. c depends only on the graph, which every agent knows from the mission config.

use crate::controller::{ControlError, ControlUnit, Controller, Decision, Observation, Share};
use crate::design::TeamDesign;
use crate::design_error::DesignError;
use crate::fdi::FaultEstimate;
use crate::formation::LocalView;
use crate::game::model::received_states;
use crate::kind::SchemeKind;
use crate::lqr::design_gain;
use crate::riccati::spectral_radius;
use crate::stats::UnitStats;
use auv_plant::{Input, VehicleId};
use nalgebra::{DMatrix, Matrix3x6, Matrix6, SymmetricEigen};

/// The coupling gain and what it predicts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CouplingGain {
    /// c.
    pub c: f64,
    /// max_m ρ(A − c λ_m B K): the team's predicted spectral radius.
    pub spectral_radius: f64,
}

/// ρ(c) = max over the eigenvalues λ_m of D⁻¹W of ρ(A − c λ_m B K).
fn worst_radius(a: &Matrix6<f64>, bk: &Matrix6<f64>, lambdas: &[f64], c: f64) -> f64 {
    lambdas
        .iter()
        .map(|l| {
            let m = a - bk * (c * l);
            spectral_radius(&DMatrix::from_column_slice(6, 6, m.as_slice()))
        })
        .fold(0.0, f64::max)
}

/// The eigenvalues of D⁻¹W (D = diag(w_ii)), from the symmetric D^(−1/2) W D^(−1/2).
pub fn normalised_spectrum(w: &DMatrix<f64>) -> Vec<f64> {
    let n = w.nrows();
    let s = DMatrix::from_fn(n, n, |i, j| w[(i, j)] / (w[(i, i)] * w[(j, j)]).sqrt());
    if s.iter().any(|v| !v.is_finite()) {
        return vec![0.0; n];
    }
    SymmetricEigen::new(s).eigenvalues.iter().copied().collect()
}

/// Chooses c: a log-spaced scan of c λ_max over [10⁻³, 1], then golden section around the best point.
pub fn coupling_gain(design: &TeamDesign, k: &Matrix3x6<f64>) -> Result<CouplingGain, ControlError> {
    let lambdas = normalised_spectrum(&design.graph.w());
    let lmax = lambdas.iter().copied().fold(0.0, f64::max);
    if !(lambdas.iter().all(|l| *l > 0.0) && lmax.is_finite()) {
        return Err(ControlError::Design(DesignError::Unpinned { scheme: SchemeKind::LqrDistributed }));
    }
    let a = design.model.a;
    let bk = design.model.b * k;
    let f = |c: f64| worst_radius(&a, &bk, &lambdas, c);
    let grid: Vec<f64> = (0..=120).map(|i| 1e-3 * (1e3f64).powf(i as f64 / 120.0) / lmax).collect();
    let (mut best_i, mut best) = (0, f64::INFINITY);
    for (i, c) in grid.iter().enumerate() {
        let r = f(*c);
        if r < best {
            (best_i, best) = (i, r);
        }
    }
    let (mut lo, mut hi) = (grid[best_i.saturating_sub(1)], grid[(best_i + 1).min(grid.len() - 1)]);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (hi - phi * (hi - lo), lo + phi * (hi - lo));
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..30 {
        if f1 < f2 {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - phi * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + phi * (hi - lo);
            f2 = f(x2);
        }
    }
    let mut choice = CouplingGain { c: grid[best_i], spectral_radius: best };
    for (c, r) in [(x1, f1), (x2, f2)] {
        if r < choice.spectral_radius {
            choice = CouplingGain { c, spectral_radius: r };
        }
    }
    if choice.spectral_radius.is_nan() || choice.spectral_radius >= 1.0 {
        return Err(ControlError::Design(DesignError::NoStabilisingCoupling {
            rho: choice.spectral_radius,
            c: choice.c,
        }));
    }
    Ok(choice)
}

/// The controller on board vehicle i.
#[derive(Debug, Clone)]
pub struct DistributedLqr {
    id: VehicleId,
    index: usize,
    k: Matrix3x6<f64>,
    /// c / w_ii.
    c: f64,
    leader: crate::leader::LeaderTrack,
    design: TeamDesign,
    w: DMatrix<f64>,
    gamma_hat: [f64; 3],
    report: UnitStats,
}

/// One agent per vehicle, with the coupling gain chosen once.
pub fn build(design: &TeamDesign) -> Result<Vec<Box<dyn Controller>>, ControlError> {
    let (k, sol) = design_gain(design, &[1.0; 3])?;
    let coupling = coupling_gain(design, &k)?;
    let report = UnitStats {
        riccati_iterations: sol.iterations as u64,
        predicted_spectral_radius: Some(coupling.spectral_radius),
        ..UnitStats::default()
    };
    Ok(design
        .graph
        .ids()
        .iter()
        .enumerate()
        .map(|(index, id)| {
            Box::new(DistributedLqr {
                id: *id,
                index,
                k,
                c: coupling.c / design.graph.w()[(index, index)],
                leader: crate::leader::LeaderTrack::for_unit(design, Some(index)),
                design: design.clone(),
                w: design.graph.w(),
                gamma_hat: [1.0; 3],
                report: report.clone(),
            }) as Box<dyn Controller>
        })
        .collect())
}

impl Controller for DistributedLqr {
    fn unit(&self) -> ControlUnit {
        ControlUnit::Agent(self.id)
    }

    fn step(&mut self, obs: &Observation<'_>) -> Result<Decision, ControlError> {
        let m = obs.own(self.id)?;
        let graph = &self.design.graph;
        self.leader.hear(obs.step, obs.received);
        let lane = Some((&self.k, &mut self.leader));
        let (est, fallback) =
            received_states(obs, &self.design, self.index, m.state, graph.neighbours(self.index), lane);
        let leader = self.leader.at(obs.step);
        let view = LocalView {
            w: &self.w,
            gains: graph.leader_gains(),
            formation: &self.design.formation,
            leader: leader.as_ref(),
        };
        let e = view.error(self.index, |j| est[j].or_else(|| view.absent(j)));
        // δu = u − u^*/Γ̂ [4.2].
        let ff = crate::effectiveness::feed_forward(self.design.u_star, &self.gamma_hat);
        let u: Input = ff - self.k * e * self.c;
        let share = Share { state: Some(m.state.into()), leader: self.leader.share(obs.step), ..Share::default() };
        Ok(Decision { commands: vec![(self.id, u)], share: Some(share), fallback })
    }

    fn design_report(&self) -> UnitStats {
        self.report.clone()
    }

    fn on_fault_estimate(&mut self, estimate: &FaultEstimate) -> Result<(), ControlError> {
        crate::lqr::redesign_own(&self.design, self.id, estimate, &mut self.k, &mut self.gamma_hat, &mut self.report)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::Topology;
    use crate::testing::TestTeam;

    fn design(topology: &Topology, g: &[f64]) -> TeamDesign {
        TestTeam::thesis(g.len()).topology(topology.clone()).pinning(g).build()
    }

    /// Independent oracle for the modal argument: the spectral radius of the assembled team matrix
    /// I ⊗ A − c D⁻¹W ⊗ B K equals the predicted max_m ρ(A − c λ_m B K), and it is below 1 on graphs whose
    /// λ_min spans two orders of magnitude (a 12-vehicle line pinned at one end, a star, a ring).
    #[test]
    fn the_chosen_gain_stabilises_the_assembled_team() {
        let n = 12;
        let ids = crate::testing::ids(n);
        let line = Topology::Edges((0..n - 1).map(|i| [ids[i], ids[i + 1]]).collect());
        let star = Topology::Edges((1..n).map(|i| [ids[0], ids[i]]).collect());
        let mut g = vec![0.0; n];
        g[0] = 1.0;
        for topology in [line, star, Topology::Ring] {
            let d = design(&topology, &g);
            let (k, _) = design_gain(&d, &[1.0; 3]).unwrap();
            let choice = coupling_gain(&d, &k).unwrap();
            let w = d.graph.w();
            let a = DMatrix::from_column_slice(6, 6, d.model.a.as_slice());
            let bk = DMatrix::from_column_slice(6, 6, (d.model.b * k).as_slice());
            let mut team = DMatrix::zeros(6 * n, 6 * n);
            for i in 0..n {
                for j in 0..n {
                    let mut blk = &bk * (-choice.c * w[(i, j)] / w[(i, i)]);
                    if i == j {
                        blk += &a;
                    }
                    team.view_mut((6 * i, 6 * j), (6, 6)).copy_from(&blk);
                }
            }
            let rho = spectral_radius(&team);
            assert!((rho - choice.spectral_radius).abs() < 1e-6, "{topology:?}: {rho} vs {}", choice.spectral_radius);
            assert!(rho < 1.0, "{topology:?}: ρ = {rho}");
            // No mode is driven harder than the single-vehicle LQR, and half the gain is no better.
            let lambdas = normalised_spectrum(&w);
            let lmax = lambdas.iter().copied().fold(0.0, f64::max);
            assert!(lmax <= 2.0 + 1e-9 && choice.c >= 0.5 - 1e-9, "{topology:?}: λ_max {lmax}, c {}", choice.c);
            assert!(choice.c * lmax <= 1.0 + 1e-9, "{topology:?}: c λ_max = {}", choice.c * lmax);
            let half = worst_radius(&d.model.a, &(d.model.b * k), &lambdas, 0.5 * choice.c);
            assert!(half >= rho - 1e-12, "{topology:?}: c/2 gives {half}, chosen c = {} gives {rho}", choice.c);
        }
    }
}
