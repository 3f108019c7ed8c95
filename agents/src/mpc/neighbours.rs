//! What a control unit knows about each vehicle: the freshest state and input plan it has seen, and the
//! state errors δx_j(k) = x_j(k) − x_j^*(k) it infers from them for the formation errors [3.21].
//!
//! Stale-data policy: a state measured at step s < k is carried forward to k on the linear error model
//! δx(t+1) = A δx(t) + B δu(t) with the best known input plan of that vehicle (its shared plan for the
//! semi-decentralized scheme, the unit's own last estimate otherwise; zero where none is known). A vehicle
//! never heard of is assumed to be on its reference (δx = 0) — the thesis's assumption for non-neighbours
//! in [3.31]. Headings are wrapped to (−π, π] before any arithmetic.

use super::wrap;
use crate::controller::{MeasuredState, Received};
use crate::formation::{Formation, VirtualLeader};
use crate::graph::FormationGraph;
use auv_plant::{Discretization, Input, State, VehicleId};
use std::collections::VecDeque;

/// How many past leader states are kept for stale measurements before recomputing from x^*(0).
const LEADER_MEMORY: usize = 256;

/// x^*(k) of the virtual leader with random access to the recent past.
#[derive(Debug, Clone)]
pub struct LeaderHistory {
    leader: VirtualLeader,
    recent: VecDeque<(u64, State)>,
}

impl LeaderHistory {
    /// Wraps a leader.
    pub fn new(leader: VirtualLeader) -> Self {
        Self { leader, recent: VecDeque::with_capacity(LEADER_MEMORY) }
    }

    /// u^*.
    pub fn u_star(&self) -> Input {
        self.leader.u_star()
    }

    /// x^*(k).
    pub fn at(&mut self, k: u64) -> State {
        if let Some((_, x)) = self.recent.iter().find(|(s, _)| *s == k) {
            return *x;
        }
        let newest = self.recent.back().map(|(s, _)| *s);
        if newest.is_some_and(|n| k < n) {
            // Older than the memory: recompute on a copy so the forward cache stays where it is.
            return self.leader.clone().at(k);
        }
        let x = self.leader.at(k);
        if self.recent.len() == LEADER_MEMORY {
            self.recent.pop_front();
        }
        self.recent.push_back((k, x));
        x
    }
}

/// The freshest knowledge of one vehicle.
#[derive(Debug, Clone, Default)]
struct Track {
    state: Option<(u64, State)>,
    plan: Option<(u64, Vec<Input>)>,
    /// The effectiveness Γ̂ this unit believes the vehicle has (None: nominal, Γ = 1).
    gamma_hat: Option<[f64; 3]>,
}

impl Track {
    fn plan_at(&self, t: u64) -> Input {
        match &self.plan {
            Some((start, plan)) if t >= *start && !plan.is_empty() => {
                let idx = usize::try_from(t - start).unwrap_or(usize::MAX).min(plan.len() - 1);
                plan[idx]
            }
            _ => Input::zeros(),
        }
    }
}

/// Tracks of the whole team as one unit sees it.
#[derive(Debug, Clone)]
pub struct TeamKnowledge {
    ids: Vec<VehicleId>,
    tracks: Vec<Track>,
    model: Discretization,
    formation: Formation,
    leader: LeaderHistory,
}

impl TeamKnowledge {
    /// Nothing known yet.
    pub fn new(graph: &FormationGraph, model: Discretization, formation: Formation, leader: VirtualLeader) -> Self {
        Self {
            ids: graph.ids().to_vec(),
            tracks: vec![Track::default(); graph.len()],
            model,
            formation,
            leader: LeaderHistory::new(leader),
        }
    }

    /// u^*.
    pub fn u_star(&self) -> Input {
        self.leader.u_star()
    }

    /// Records a measured state of vehicle index `j` taken at step `step` (kept only if newer).
    pub fn observe_state(&mut self, j: usize, step: u64, x: &State) {
        if x.iter().any(|v| !v.is_finite()) {
            return;
        }
        if let Some(t) = self.tracks.get_mut(j)
            && t.state.is_none_or(|(s, _)| step >= s)
        {
            t.state = Some((step, *x));
        }
    }

    /// Records an input-error plan δu_j(step …) of vehicle index `j` (kept only if newer).
    pub fn observe_plan(&mut self, j: usize, step: u64, plan: Vec<Input>) {
        if plan.iter().any(|u| u.iter().any(|v| !v.is_finite())) {
            return;
        }
        if let Some(t) = self.tracks.get_mut(j)
            && t.plan.as_ref().is_none_or(|(s, _)| step >= *s)
        {
            t.plan = Some((step, plan));
        }
    }

    /// Records every measurement at step `k` (by vehicle id; unknown ids are ignored).
    pub fn observe_measurements(&mut self, k: u64, measurements: &[MeasuredState]) {
        for m in measurements {
            if let Some(j) = self.ids.iter().position(|id| *id == m.vehicle) {
                self.observe_state(j, k.saturating_sub(m.age), &m.state);
            }
        }
    }

    /// Records neighbour shares at step `k`: their states, and their plans when `plans` is set.
    pub fn observe_shares(&mut self, k: u64, received: &[Received], plans: bool) {
        self.observe_received(k, received, plans);
    }

    /// As [`TeamKnowledge::observe_shares`], then forgets every vehicle in `neighbours` (indices) without a
    /// share in `received`: it is absent this step (the runtime passes each neighbour's freshest share until
    /// it is older than `links.max_age`), so it is taken on its reference (δx = 0, no plan) instead of being
    /// carried forward open loop, plan held, for as long as it stays silent — with shares every 2 s that
    /// made the semi-decentralized team diverge.
    pub fn observe_neighbours(&mut self, k: u64, received: &[Received], plans: bool, neighbours: &[usize]) {
        self.observe_received(k, received, plans);
        for &j in neighbours {
            let id = self.ids.get(j).copied();
            if !received.iter().any(|r| Some(r.from) == id)
                && let Some(t) = self.tracks.get_mut(j)
            {
                t.state = None;
                t.plan = None;
            }
        }
    }

    fn observe_received(&mut self, k: u64, received: &[Received], plans: bool) {
        for r in received {
            let Some(j) = self.ids.iter().position(|id| *id == r.from) else { continue };
            let sent = k.saturating_sub(r.age);
            if let Some(x) = r.share.state {
                self.observe_state(j, sent, &State::from(x));
            }
            if plans && !r.share.plan.is_empty() {
                self.observe_plan(j, sent, r.share.plan.iter().map(|u| Input::from(*u)).collect());
            }
        }
    }

    /// Records the believed effectiveness Γ̂ of vehicle index `j` (chapter 4); the carry-forward of its stale
    /// states then uses B Γ̂.
    pub fn set_gamma(&mut self, j: usize, gamma_hat: [f64; 3]) {
        if let Some(t) = self.tracks.get_mut(j) {
            t.gamma_hat = Some(gamma_hat);
        }
    }

    /// Whether any state of vehicle index `j` has been seen.
    pub fn has_state(&self, j: usize) -> bool {
        self.tracks.get(j).is_some_and(|t| t.state.is_some())
    }

    /// δx_j(k) = x_j(k) − x_j^*(k), carried forward from the freshest state (zero if none is known).
    pub fn delta_x(&mut self, j: usize, k: u64) -> State {
        let Some(track) = self.tracks.get(j) else { return State::zeros() };
        let Some((s, x)) = track.state else { return State::zeros() };
        let s = s.min(k);
        let reference = self.formation.desired(j, &self.leader.at(s));
        let mut dx = x - reference;
        dx[2] = wrap(dx[2]);
        let track = &self.tracks[j];
        // δx(t+1) = A δx + B Γ̂ δu with δu = u − u^*/Γ̂ [4.2] (Γ̂ = 1 before any estimate).
        let g = Input::from(track.gamma_hat.unwrap_or([1.0; 3]));
        for t in s..k {
            dx = self.model.a * dx + self.model.b * track.plan_at(t).component_mul(&g);
        }
        dx[2] = wrap(dx[2]);
        dx
    }

    /// x̂_j(k) = x_j^*(k) + δx_j(k): the freshest state carried forward to k.
    pub fn state_estimate(&mut self, j: usize, k: u64) -> State {
        let dx = self.delta_x(j, k);
        let mut x = self.formation.desired(j, &self.leader.at(k)) + dx;
        if let Some((s, measured)) = self.tracks.get(j).and_then(|t| t.state)
            && s == k
        {
            x = measured; // fresh: pass the measurement on unchanged (heading unwrapped as measured)
        }
        x
    }

    /// The known plan δu_j(k + h), h = 0 … len − 1 (held at its last element; zero where unknown).
    pub fn plan_from(&self, j: usize, k: u64, len: usize) -> Vec<Input> {
        let track = self.tracks.get(j);
        (0..len as u64).map(|h| track.map_or(Input::zeros(), |t| t.plan_at(k + h))).collect()
    }

    /// Formation error e_i = Σ_j w_ij δx_j [3.21] over the vehicles `among` (others count as on reference).
    pub fn formation_error(&mut self, w: &nalgebra::DMatrix<f64>, i: usize, among: &[usize], k: u64) -> State {
        let mut e = State::zeros();
        for &j in among {
            let wij = w[(i, j)];
            if wij != 0.0 {
                e += self.delta_x(j, k) * wij;
            }
        }
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::Share;
    use crate::graph::Topology;
    use auv_plant::{OperatingPoint, VehicleParams, zoh};
    use nalgebra::{Vector3, Vector6};

    fn knowledge() -> TeamKnowledge {
        let ids: Vec<VehicleId> = (1..=5).map(|i| VehicleId::new(i).unwrap()).collect();
        let g = FormationGraph::new(&ids, &Topology::Ring, &[1.0; 5]).unwrap();
        let model = zoh(&VehicleParams::default(), &OperatingPoint::default(), 0.2);
        let f = Formation::from_offsets((0..5).map(|i| Vector3::new(0.0, -(i as f64), 0.0)).collect());
        let l =
            VirtualLeader::new(model.clone(), Vector6::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0), Input::new(170.0, 0.0, 0.0));
        TeamKnowledge::new(&g, model, f, l)
    }

    #[test]
    fn stale_state_is_carried_forward_with_the_plan() {
        let mut kn = knowledge();
        let model = zoh(&VehicleParams::default(), &OperatingPoint::default(), 0.2);
        let mut leader =
            VirtualLeader::new(model.clone(), Vector6::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0), Input::new(170.0, 0.0, 0.0));
        // Vehicle 2 (index 1) shares its state at step 10 and a plan; read at step 12 (age 2).
        let x10 = leader.at(10) + Vector6::new(0.1, -1.0 + 0.2, 0.05, 0.1, 0.0, 0.0);
        let plan = vec![[5.0, -3.0, 1.0], [4.0, 0.0, 0.0]];
        let r = Received {
            from: VehicleId::new(2).unwrap(),
            age: 2,
            share: Share { state: Some(x10.into()), plan: plan.clone(), ..Share::default() },
        };
        kn.observe_shares(12, &[r], true);
        let got = kn.delta_x(1, 12);
        let mut dx = x10 - (leader.at(10) + Vector6::new(0.0, -1.0, 0.0, 0.0, 0.0, 0.0));
        for u in &plan {
            dx = model.a * dx + model.b * Input::from(*u);
        }
        assert!((got - dx).abs().max() < 1e-12);
        // Its plan for steps 12, 13, … is the shared one shifted by the age, last element held.
        assert_eq!(kn.plan_from(1, 11, 3), vec![Input::from(plan[1]); 3]);
        // Unknown vehicles are on reference; an older share does not overwrite a newer one.
        assert_eq!(kn.delta_x(3, 12), State::zeros());
        kn.observe_state(1, 5, &State::zeros());
        assert!((kn.delta_x(1, 12) - dx).abs().max() < 1e-12);
    }

    /// A neighbour without a share this step is absent: its state and plan are dropped (it is taken on its
    /// reference), while a neighbour that did send keeps its track.
    #[test]
    fn silent_neighbours_are_forgotten() {
        let mut kn = knowledge();
        let share = |from: i64| Received {
            from: VehicleId::new(from).unwrap(),
            age: 1,
            share: Share {
                state: Some([0.5, 0.5, 0.0, 0.0, 0.0, 0.0]),
                plan: vec![[1.0, 0.0, 0.0]],
                ..Share::default()
            },
        };
        kn.observe_neighbours(4, &[share(2), share(5)], true, &[1, 4]);
        assert!(kn.has_state(1) && kn.has_state(4));
        kn.observe_neighbours(5, &[share(2)], true, &[1, 4]);
        assert!(kn.has_state(1) && !kn.has_state(4));
        assert_eq!(kn.delta_x(4, 5), State::zeros());
        assert_eq!(kn.plan_from(4, 5, 2), vec![Input::zeros(); 2]);
    }

    #[test]
    fn headings_are_wrapped() {
        let mut kn = knowledge();
        let mut x = Vector6::new(0.0, 0.0, 2.0 * std::f64::consts::PI - 0.1, 1.0, 0.0, 0.0);
        x[1] = 0.0;
        kn.observe_state(0, 0, &x);
        assert!((kn.delta_x(0, 0)[2] + 0.1).abs() < 1e-12);
        assert!((wrap(std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-15);
        assert!((wrap(-std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-15);
    }
}
