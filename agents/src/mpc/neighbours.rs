//! What a control unit knows about each vehicle: the freshest state and input plan it has seen, and the
//! formation errors [3.20] it forms from them.
//!
//! Stale-data policy: a state measured at step s < k is carried forward to k on the linear model
//! x(t+1) = A x(t) + B (u^* + Γ̂ δu(t)) with the best known input plan of that vehicle (its shared plan for
//! the semi-decentralized scheme, the unit's own last estimate otherwise; zero where none is known). This
//! is the error model δx(t+1) = A δx(t) + B Γ̂ δu(t) written on states, so that it needs no x^*.
//!
//! What a unit may know ([`crate::formation::LocalView`]): an agent with g_i = 0 never uses the leader's
//! trajectory x^*; its errors are built from relative states alone, and a vehicle it has not heard from is
//! taken to be in formation relative to it. A pinned agent and the central unit see x^*, and take a
//! vehicle they have not heard from to be on its reference, as the thesis does. Headings are wrapped to (−π, π] before
//! any arithmetic.

use crate::controller::{ControlError, MeasuredState, Observation, Received};
use crate::formation::Formation;
use crate::graph::FormationGraph;
use crate::leader::LeaderTrack;
use auv_plant::{Discretization, Input, State, VehicleId};

/// Steps of believed past inputs kept per vehicle (a stale state older than this is carried forward with
/// zero input deviation over the part before).
const APPLIED_KEEP: usize = 256;

/// The freshest knowledge of one vehicle.
#[derive(Debug, Clone, Default)]
struct Track {
    state: Option<(u64, State)>,
    plan: Option<(u64, Vec<Input>)>,
    /// The inputs believed applied before the current plan's first step, ascending by step: each replaced
    /// plan leaves the elements it covered until its successor began. A central unit's plans are the
    /// commands it sent, so a stale measurement is carried forward with the inputs the vehicle was given
    /// since, not open loop.
    applied: std::collections::VecDeque<(u64, Input)>,
    /// The effectiveness Γ̂ this unit believes the vehicle has (None: nominal, Γ = 1).
    gamma_hat: Option<[f64; 3]>,
}

impl Track {
    /// The input deviation believed for step t: the plan's element, its last one held for one step past
    /// its end (the shift of [3.24b]), then zero: a plan older than the horizon fades to the reference
    /// instead of holding a stale correction indefinitely.
    fn plan_at(&self, t: u64) -> Input {
        self.plan_known(t).unwrap_or_else(Input::zeros)
    }

    /// The input deviation known for step t ([`Track::plan_at`]), `None` where nothing is known.
    fn plan_known(&self, t: u64) -> Option<Input> {
        match &self.plan {
            Some((start, plan)) if t >= *start && !plan.is_empty() => {
                let idx = usize::try_from(t - start).unwrap_or(usize::MAX);
                match idx {
                    i if i < plan.len() => Some(plan[i]),
                    i if i == plan.len() => Some(plan[plan.len() - 1]),
                    _ => None,
                }
            }
            _ => self.applied.binary_search_by_key(&t, |(s, _)| *s).ok().map(|i| self.applied[i].1),
        }
    }

    /// Replaces the plan by one starting at `step` (≥ the current one's start), keeping what the old plan
    /// said for the steps in between.
    fn replace_plan(&mut self, step: u64, plan: Vec<Input>) {
        if let Some((s0, p0)) = &self.plan
            && step > *s0
            && !p0.is_empty()
        {
            let from = (*s0).max(step.saturating_sub(APPLIED_KEEP as u64));
            for t in from..step {
                let idx = usize::try_from(t - s0).unwrap_or(usize::MAX).min(p0.len() - 1);
                self.applied.push_back((t, p0[idx]));
            }
            while self.applied.len() > APPLIED_KEEP {
                self.applied.pop_front();
            }
        }
        self.plan = Some((step, plan));
    }
}

/// Tracks of the whole team as one unit sees it.
#[derive(Debug, Clone)]
pub struct TeamKnowledge {
    ids: Vec<VehicleId>,
    tracks: Vec<Track>,
    model: Discretization,
    formation: Formation,
    /// What the unit knows of x^* ([`crate::leader`]).
    leader: LeaderTrack,
    /// g_i of every vehicle.
    gains: Vec<f64>,
    /// The lane-tracking gain K with which a vehicle's stale state is carried forward where no input of it
    /// is known ([`TeamKnowledge::with_closed_loop`]).
    closed_loop: Option<nalgebra::Matrix3x6<f64>>,
}

impl TeamKnowledge {
    /// Nothing known yet of the vehicles; `leader` is what the unit knows of x^*
    /// ([`LeaderTrack::for_unit`]).
    pub fn new(graph: &FormationGraph, model: Discretization, formation: Formation, leader: LeaderTrack) -> Self {
        Self {
            ids: graph.ids().to_vec(),
            tracks: vec![Track::default(); graph.len()],
            model,
            formation,
            leader,
            gains: graph.leader_gains().to_vec(),
            closed_loop: None,
        }
    }

    /// Carries a stale state forward, where no input of the vehicle is known (past its plan), as the
    /// vehicle's own correction towards its reference would: δu = −K (x − x_j^*), K the single-vehicle
    /// lane-tracking LQR gain, instead of open loop on u^*. Needs x^*; without it the carry-forward stays
    /// open loop.
    pub fn with_closed_loop(mut self, k: nalgebra::Matrix3x6<f64>) -> Self {
        self.closed_loop = Some(k);
        self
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
            t.replace_plan(step, plan);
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

    /// What the unit shares of the leader at step k ([`LeaderTrack::share`]).
    pub fn leader_share(&mut self, k: u64) -> Option<crate::leader::LeaderShare> {
        self.leader.share(k)
    }

    /// Records neighbour shares at step `k`: their states, their plans when `plans` is set, and their leader
    /// estimates.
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
                t.applied.clear();
            }
        }
    }

    fn observe_received(&mut self, k: u64, received: &[Received], plans: bool) {
        self.leader.hear(k, received);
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

    /// The start of a distributed MPC agent's step k (agent `index` of vehicle `id`): its own measurement,
    /// then what its `neighbours` shared (their plans too when `plans`); refuses the step while the agent
    /// has never measured its own state.
    pub fn observe_step(
        &mut self,
        obs: &Observation<'_>,
        (id, index): (VehicleId, usize),
        plans: bool,
        neighbours: &[usize],
    ) -> Result<(), ControlError> {
        let k = obs.step;
        let own: Vec<_> = obs.measurements.iter().filter(|m| m.vehicle == id).copied().collect();
        self.observe_measurements(k, &own);
        if !self.has_state(index) {
            return Err(ControlError::MissingMeasurement(id, k));
        }
        self.observe_neighbours(k, obs.received, plans, neighbours);
        Ok(())
    }

    /// Whether any state of vehicle index `j` has been seen.
    pub fn has_state(&self, j: usize) -> bool {
        self.tracks.get(j).is_some_and(|t| t.state.is_some())
    }

    /// x̂_j(k): the freshest state of vehicle index `j` carried forward to k (None if none is known); a fresh
    /// measurement is passed on unchanged.
    pub fn estimate(&mut self, j: usize, k: u64) -> Option<State> {
        let track = self.tracks.get(j)?;
        let (s, x) = track.state?;
        let s = s.min(k);
        if s == k {
            return Some(x);
        }
        // x(t+1) = A x + B (u^* + Γ̂ δu) [2.24] with δu = u − u^*/Γ̂ [4.2] (Γ̂ = 1 before any estimate).
        let g = Input::from(track.gamma_hat.unwrap_or([1.0; 3]));
        let u_star = self.leader.u_star();
        let mut x = x;
        for t in s..k {
            let track = &self.tracks[j];
            let du = match (track.plan_known(t), self.closed_loop) {
                (Some(du), _) => du,
                (None, Some(gain)) => {
                    crate::formation::lane_correction(&gain, &self.formation, j, &x, self.leader.at(t))
                }
                (None, None) => Input::zeros(),
            };
            x = self.model.a * x + self.model.b * (u_star + du.component_mul(&g));
        }
        Some(x)
    }

    /// δx_j(k) = x̂_j(k) − x_j^*(k) (zero if nothing is known of j or of x^*). Uses x^*: for the central
    /// unit, pinned agents and tests; the formation errors of an unpinned agent never go through it.
    pub fn delta_x(&mut self, j: usize, k: u64) -> State {
        let Some(x) = self.estimate(j, k) else { return State::zeros() };
        let Some(leader) = self.leader.at(k) else { return State::zeros() };
        let reference = self.formation.desired(j, &leader);
        crate::formation::state_error(&x, &reference)
    }

    /// The known plan δu_j(k + h), h = 0 … len − 1 (held at its last element; zero where unknown).
    pub fn plan_from(&self, j: usize, k: u64, len: usize) -> Vec<Input> {
        let track = self.tracks.get(j);
        (0..len as u64).map(|h| track.map_or(Input::zeros(), |t| t.plan_at(k + h))).collect()
    }

    /// x̂_j(k) for the shares: the freshest state carried forward (for the own vehicle: its measurement); a
    /// vehicle never heard from is taken on its reference, or at the origin by a unit that knows no x^*.
    pub fn state_estimate(&mut self, j: usize, k: u64) -> State {
        match self.estimate(j, k) {
            Some(x) => x,
            None => self.leader.at(k).map_or_else(State::zeros, |l| self.formation.desired(j, &l)),
        }
    }

    /// Formation error e_row [3.20] = Σ_n a_rn (x_row − x_n − x_rn^*) + g_row (x_row − x_row^*) as this unit
    /// can form it. Vehicles outside `among`, or not heard from, are taken on their references by a unit
    /// that sees the leader (the thesis's assumption for non-neighbours in [3.31]) and in formation relative
    /// to this agent by one that does not; the pinning term is formed only by a unit that sees the leader.
    pub fn formation_error(&mut self, w: &nalgebra::DMatrix<f64>, row: usize, among: &[usize], k: u64) -> State {
        let leader = self.leader.at(k);
        let known: Vec<Option<State>> =
            (0..self.tracks.len()).map(|j| if among.contains(&j) { self.estimate(j, k) } else { None }).collect();
        let view =
            crate::formation::LocalView { w, gains: &self.gains, formation: &self.formation, leader: leader.as_ref() };
        view.error(row, |j| known.get(j).copied().flatten().or_else(|| view.absent(j)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::Share;
    use crate::formation::VirtualLeader;
    use crate::formation::wrap_angle as wrap;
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
        TeamKnowledge::new(&g, model, f, crate::leader::LeaderTrack::seen(l))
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
        // Its plan for steps 11, 12, … is the shared one shifted by the age, the last element held one step
        // past its end, then faded to zero.
        assert_eq!(
            kn.plan_from(1, 11, 4),
            vec![Input::from(plan[1]), Input::from(plan[1]), Input::zeros(), Input::zeros()]
        );
        // Unknown vehicles are on reference; an older share does not overwrite a newer one.
        assert_eq!(kn.delta_x(3, 12), State::zeros());
        kn.observe_state(1, 5, &State::zeros());
        assert!((kn.delta_x(1, 12) - dx).abs().max() < 1e-12);
    }

    /// A central unit's stale measurement is carried forward with the commands it sent since (each step's
    /// plan's first element), not only with the newest plan: x(12) from x(9) goes through the plans of steps
    /// 9, 10 and 11.
    #[test]
    fn stale_state_is_carried_forward_with_the_inputs_sent_since() {
        let mut kn = knowledge();
        let model = zoh(&VehicleParams::default(), &OperatingPoint::default(), 0.2);
        let u_star = Input::new(170.0, 0.0, 0.0);
        let x9 = Vector6::new(1.0, -1.0, 0.1, 0.9, 0.05, 0.0);
        kn.observe_state(1, 9, &x9);
        let sent = [Input::new(30.0, -5.0, 1.0), Input::new(-20.0, 4.0, 0.0), Input::new(10.0, 0.0, -2.0)];
        for (h, u) in sent.iter().enumerate() {
            // Each step's plan: the command, then a tail that only the newest plan's steps use.
            kn.observe_plan(1, 9 + h as u64, vec![*u, Input::new(99.0, 99.0, 99.0)]);
        }
        let mut x = x9;
        for u in &sent {
            x = model.a * x + model.b * (u_star + u);
        }
        let got = kn.estimate(1, 12).unwrap();
        assert!((got - x).abs().max() < 1e-9, "{got} vs {x}");
        // Before the first plan nothing is known: zero deviation there.
        assert_eq!(kn.plan_from(1, 5, 1), vec![Input::zeros()]);
        assert_eq!(kn.plan_from(1, 10, 3), vec![sent[1], sent[2], Input::new(99.0, 99.0, 99.0)]);
    }

    /// Past its plan a stale state is carried forward with the vehicle's own lane correction
    /// δu = −K (x − x_j^*) when the unit has K ([`TeamKnowledge::with_closed_loop`]) and sees x^*: the
    /// plan's two elements, the last held one step, then the closed loop, step by step (oracle: the same
    /// recursion written out). Without K the same share is carried open loop on u^*.
    #[test]
    fn past_its_plan_a_stale_state_follows_the_vehicles_closed_loop() {
        let model = zoh(&VehicleParams::default(), &OperatingPoint::default(), 0.2);
        let u_star = Input::new(170.0, 0.0, 0.0);
        let mut leader = VirtualLeader::new(model.clone(), Vector6::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0), u_star);
        let gain = nalgebra::Matrix3x6::from_fn(|r, c| if r == c { 40.0 } else { 0.5 * (r + c) as f64 });
        let x10 = leader.at(10) + Vector6::new(0.4, -1.0 + 0.3, 0.05, 0.1, 0.02, 0.0);
        let plan = vec![[5.0, -3.0, 1.0], [4.0, 0.0, 0.0]];
        let share = Received {
            from: VehicleId::new(2).unwrap(),
            age: 10,
            share: Share { state: Some(x10.into()), plan: plan.clone(), ..Share::default() },
        };
        let offset = Vector6::new(0.0, -1.0, 0.0, 0.0, 0.0, 0.0);
        let mut want = x10;
        for t in 10..20u64 {
            let du = match t - 10 {
                0 => Input::from(plan[0]),
                1 | 2 => Input::from(plan[1]),
                _ => -(gain * crate::formation::state_error(&want, &(leader.at(t) + offset))),
            };
            want = model.a * want + model.b * (u_star + du);
        }
        let mut kn = knowledge().with_closed_loop(gain);
        kn.observe_shares(20, std::slice::from_ref(&share), true);
        let got = kn.estimate(1, 20).unwrap();
        assert!((got - want).abs().max() < 1e-9, "{got} vs {want}");
        let mut open = knowledge();
        open.observe_shares(20, &[share], true);
        let mut x = x10;
        for h in 0..10 {
            let du = if h < 3 { Input::from(plan[h.min(1)]) } else { Input::zeros() };
            x = model.a * x + model.b * (u_star + du);
        }
        assert!((open.estimate(1, 20).unwrap() - x).abs().max() < 1e-9);
        assert!((got - x).abs().max() > 1e-3, "the closed loop changed nothing");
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
