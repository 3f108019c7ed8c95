//! The games' error models, built from the vehicle model (A, B), the graph's W = ℒ + G and the weights.
//!
//! * Centralized [3.6], [3.11b]: E(k+1) = Ā E(k) + Σ_j B̄_j δu_j(k), Ā = I_N ⊗ A, B̄_j = (W e_j) ⊗ B, and player
//!   i's output weight C̄ᵀ Q̄_i C̄ = (e_i e_iᵀ) ⊗ CᵀQ_iC [3.10].
//! * Neighbourhood of agent i [3.27], [3.31]: ē_i = [e_i; e_j, j ∈ N_i], A_i = I_{|N̄_i|} ⊗ A,
//!   B_in = [w_in B; w_jn B; …] for n ∈ N̄_i (non-neighbours assumed at steady state), player n's output weight
//!   on its own block (Q_ii of [3.30] for n = i, Q_ij of [3.34] in general).
//!
//! After a fault, B̄_j and B_in are replaced by B̄_j Γ̂_j and B_in Γ̂_n (Problems 4.2, 4.3, 4.5, 4.7).

use super::GameParams;
use super::coupled::LqGame;
use auv_plant::{Discretization, State, model};
use nalgebra::{DMatrix, DVector};

/// The per-vehicle matrices every game model is assembled from.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleBlocks {
    /// A (6 × 6).
    pub a: DMatrix<f64>,
    /// B (6 × 3).
    pub b: DMatrix<f64>,
    /// CᵀQC (6 × 6).
    pub cqc: DMatrix<f64>,
    /// R (3 × 3).
    pub r: DMatrix<f64>,
}

impl VehicleBlocks {
    /// From the prediction model and the game weights.
    pub fn new(model: &Discretization, params: &GameParams) -> Self {
        let c = model::output_matrix();
        let q = nalgebra::Matrix3::from_diagonal(&params.q.into());
        let cqc = c.transpose() * q * c;
        Self {
            a: DMatrix::from_column_slice(6, 6, model.a.as_slice()),
            b: DMatrix::from_column_slice(6, 3, model.b.as_slice()),
            cqc: DMatrix::from_column_slice(6, 6, cqc.as_slice()),
            r: DMatrix::from_diagonal(&DVector::from_column_slice(&params.r)),
        }
    }

    /// B Γ̂ (B · diag(Γ̂), [4.1]).
    pub fn b_gamma(&self, gamma: &[f64; 3]) -> DMatrix<f64> {
        crate::effectiveness::faulty_b(&self.b, gamma)
    }

    /// The own-error LQR gain of a vehicle with W-diagonal w_ii: the DARE of (A, w_ii B Γ̂, CᵀQC, R); the
    /// starting point of the semi-decentralized protocol.
    pub fn own_error_lqr(&self, w_ii: f64, gamma: &[f64; 3]) -> Result<crate::DareSolution, crate::SolveError> {
        crate::riccati::dare(&self.a, &(self.b_gamma(gamma) * w_ii), &self.cqc, &self.r, 1e-12, 200)
    }
}

/// The sub-game on the members `idx` (team indices) of W: state [e_m; m ∈ idx], players `idx`, player p's
/// output weight on block p, B Γ̂_n with Γ̂ given per member. With idx = all vehicles this is the centralized
/// game [3.11]; with idx = N̄_i it is the neighbourhood model [3.27] / [3.31].
pub fn sub_game(blocks: &VehicleBlocks, w: &DMatrix<f64>, idx: &[usize], gamma: &[[f64; 3]]) -> LqGame {
    let nm = idx.len();
    let a = DMatrix::<f64>::identity(nm, nm).kronecker(&blocks.a);
    let mut b = Vec::with_capacity(nm);
    let mut q = Vec::with_capacity(nm);
    for (p, &n) in idx.iter().enumerate() {
        let col = DMatrix::from_fn(nm, 1, |r, _| w[(idx[r], n)]);
        b.push(col.kronecker(&blocks.b_gamma(&gamma[p])));
        let mut sel = DMatrix::zeros(nm, nm);
        sel[(p, p)] = 1.0;
        q.push(sel.kronecker(&blocks.cqc));
    }
    LqGame { a, b, q, r: vec![blocks.r.clone(); nm] }
}

/// Re-arranges a neighbour's gain K_j (columns on ē_j, the blocks of `from`) onto the blocks of `to` [3.29]:
/// blocks of `to` that `from` lacks get zero columns, blocks of `from` outside `to` are dropped (those agents
/// are outside the neighbourhood model and assumed at steady state).
pub fn rearrange<T: PartialEq>(k: &DMatrix<f64>, from: &[T], to: &[T]) -> DMatrix<f64> {
    let mut out = DMatrix::zeros(k.nrows(), 6 * to.len());
    for (p, t) in to.iter().enumerate() {
        if let Some(q) = from.iter().position(|f| f == t) {
            out.columns_mut(6 * p, 6).copy_from(&k.columns(6 * q, 6));
        }
    }
    out
}

/// The team closed loop Ā − (W ⊗ B Γ) K_team when agent i applies δu_i = −K_i ē_i with ē_i the blocks `members[i]`
/// of E; its spectral radius is what a distributed design predicts.
///
/// Assembled block by block on the graph: agent i's input reaches vehicle r's rows with weight w_ri, and
/// its gain reads only its members' blocks, so block (r, m) −= w_ri B Γ_i K_i[m]. The whole team game
/// ([`sub_game`] over every vehicle, N dense 6N × 6N weights) is never formed.
pub fn team_closed_loop(
    blocks: &VehicleBlocks,
    w: &DMatrix<f64>,
    gains: &[(Vec<usize>, DMatrix<f64>)],
    gamma: &[[f64; 3]],
) -> DMatrix<f64> {
    let n = w.nrows();
    let mut acl = DMatrix::zeros(6 * n, 6 * n);
    for r in 0..n {
        acl.view_mut((6 * r, 6 * r), (6, 6)).copy_from(&blocks.a);
    }
    for (i, (members, k)) in gains.iter().enumerate() {
        let bk = blocks.b_gamma(&gamma[i]) * k;
        for r in (0..n).filter(|&r| w[(r, i)] != 0.0) {
            for (p, &m) in members.iter().enumerate().filter(|(_, m)| **m < n) {
                let mut block = acl.view_mut((6 * r, 6 * m), (6, 6));
                block -= bk.columns(6 * p, 6) * w[(r, i)];
            }
        }
    }
    acl
}

pub use crate::formation::{state_error, wrap_angle as wrap};

/// A state error `steps` steps old brought to now by the free error dynamics: δx(k) ≈ A^steps δx(k − steps).
pub fn carry_forward(a: &nalgebra::Matrix6<f64>, mut d: State, steps: u64) -> State {
    for _ in 0..steps {
        d = a * d;
    }
    d
}

/// δx(k) from δx(k − a) through the error dynamics δx(t + 1) = A δx(t) + B v(t) [2.24], `inputs` holding
/// v(k − a) … v(k − 1) (the applied input deviations, B Γ̂ already folded into them by the caller).
pub fn carry_forward_with(model: &auv_plant::Discretization, mut d: State, inputs: &[auv_plant::Input]) -> State {
    for v in inputs {
        d = model.a * d + model.b * v;
    }
    d
}

/// x̂(k) from a state x(k − a) shared a steps ago, carried forward on x(t+1) = A x + B u^*: the free error
/// dynamics δx(k) = A^a δx(k − a) written on states, so that no x^* is needed.
pub fn carry_state_forward(
    model: &auv_plant::Discretization,
    mut x: State,
    steps: u64,
    u_star: &auv_plant::Input,
) -> State {
    let bu = model.b * u_star;
    for _ in 0..steps {
        x = model.a * x + bu;
    }
    x
}

/// x̂_j(k) of the neighbours `members` of agent `own` from the shares in `obs`, each carried forward from
/// its send time by [`carry_state_forward`]; the own entry is the own measurement `x_own`, vehicles not in
/// `members` and neighbours without a (finite) shared state are None. Also whether any neighbour was
/// missing (the step counts as a fallback).
pub fn received_states(
    obs: &crate::controller::Observation<'_>,
    design: &crate::design::TeamDesign,
    own: usize,
    x_own: State,
    members: impl IntoIterator<Item = usize>,
    mut lane: Option<(&nalgebra::Matrix3x6<f64>, &mut crate::leader::LeaderTrack)>,
) -> (Vec<Option<State>>, bool) {
    let graph = &design.graph;
    let mut est: Vec<Option<State>> = vec![None; graph.len()];
    est[own] = Some(x_own);
    let mut missing = false;
    for j in members.into_iter().filter(|j| *j != own) {
        est[j] = obs.from(graph.ids()[j]).and_then(|r| {
            let x = State::from(r.share.state?);
            if !x.iter().all(|v| v.is_finite()) {
                return None;
            }
            Some(match lane.as_mut() {
                Some((gain, leader)) => {
                    carry_in_lane(design, j, x, obs.step.saturating_sub(r.age), obs.step, gain, leader)
                }
                None => carry_state_forward(&design.model, x, r.age, &design.u_star),
            })
        });
        missing |= est[j].is_none();
    }
    (est, missing)
}

/// x_j carried from step `from` to `to` as vehicle j's own lane correction would move it:
/// x(t+1) = A x + B (u^* − K (x − x_j^*(t))), K the single-vehicle LQR gain; open loop
/// ([`carry_state_forward`]) at the steps where the unit does not know x^*.
pub fn carry_in_lane(
    design: &crate::design::TeamDesign,
    j: usize,
    mut x: State,
    from: u64,
    to: u64,
    gain: &nalgebra::Matrix3x6<f64>,
    leader: &mut crate::leader::LeaderTrack,
) -> State {
    for t in from..to {
        let du = crate::formation::lane_correction(gain, &design.formation, j, &x, leader.at(t));
        x = design.model.a * x + design.model.b * (design.u_star + du);
    }
    x
}

#[cfg(test)]
mod tests {
    use auv_plant::State;
    /// A stale neighbour state carried in its lane ([`super::carry_in_lane`], lqr-distributed): the
    /// recursion x(t+1) = A x + B (u^* − K (x − x_j^*(t))) written out, and its meaning: with the lane LQR
    /// gain a neighbour 1 m and 0.2 m/s off its lane is carried back towards it over 8 s (40 steps), where the
    /// open-loop carry ([`super::carry_state_forward`]) keeps the metre and adds the velocity error.
    #[test]
    fn a_stale_neighbour_is_carried_back_to_its_lane() {
        let d = crate::testing::TestTeam::thesis(5).build();
        let (gain, _) = crate::lqr::design_gain(&d, &[1.0; 3]).unwrap();
        let mut leader = crate::leader::LeaderTrack::for_unit(&d, Some(0));
        let mut reference = crate::formation::VirtualLeader::new(d.model.clone(), d.leader_initial, d.u_star);
        let lane = |t: u64, l: &mut crate::formation::VirtualLeader| d.formation.desired(2, &l.at(t));
        let x0 = lane(10, &mut reference) + nalgebra::Vector6::new(1.0, 0.0, 0.0, 0.2, 0.0, 0.0);
        let got = super::carry_in_lane(&d, 2, x0, 10, 50, &gain, &mut leader);
        let mut want = x0;
        for t in 10..50 {
            let e = crate::formation::state_error(&want, &lane(t, &mut reference));
            want = d.model.a * want + d.model.b * (d.u_star - gain * e);
        }
        assert!((got - want).abs().max() < 1e-9, "{got} vs {want}");
        let off = |x: &State, r: &mut crate::formation::VirtualLeader| {
            let e = crate::formation::state_error(x, &lane(50, r));
            e[0].hypot(e[1])
        };
        let open = super::carry_state_forward(&d.model, x0, 40, &d.u_star);
        let (closed_off, open_off) = (off(&got, &mut reference), off(&open, &mut reference));
        assert!(closed_off < 0.05 && open_off > 1.0, "closed {closed_off} m, open {open_off} m off the lane");
    }

    /// The block-by-block team loop against its definition: the team game over every vehicle
    /// ([`super::sub_game`]) closed by the gains re-arranged onto all blocks, on a ring and a partially pinned
    /// complete graph with neighbourhood gains of varied members and a faulty vehicle.
    #[test]
    fn team_closed_loop_is_the_team_games_closed_loop() {
        use crate::Topology;
        use nalgebra::DMatrix;
        for (topology, pinning) in
            [(Topology::Ring, vec![1.0, 0.0, 1.0, 0.0, 0.0]), (Topology::Complete, vec![0.0, 2.0, 0.0, 1.0, 0.0])]
        {
            let d = crate::testing::TestTeam::thesis(5).topology(topology.clone()).pinning(&pinning).build();
            let blocks = super::VehicleBlocks::new(&d.model, &d.control.game);
            let w = d.graph.w();
            let mut gamma = [[1.0; 3]; 5];
            gamma[3] = [0.6, 0.9, 1.0];
            let gains: Vec<(Vec<usize>, DMatrix<f64>)> = (0..5)
                .map(|i| {
                    let members = d.graph.closed_neighbourhood(i);
                    let k = DMatrix::from_fn(3, 6 * members.len(), |r, c| ((i * 7 + r * 3 + c) as f64 * 0.37).sin());
                    (members, k)
                })
                .collect();
            let all: Vec<usize> = (0..5).collect();
            let game = super::sub_game(&blocks, &w, &all, &gamma);
            let k: Vec<DMatrix<f64>> = gains.iter().map(|(m, k)| super::rearrange(k, m, &all)).collect();
            let want = game.closed_loop(&k);
            let got = super::team_closed_loop(&blocks, &w, &gains, &gamma);
            assert!((&got - &want).abs().max() < 1e-12 * want.abs().max(), "{topology:?}");
        }
    }
}
