//! What a control unit knows of the virtual leader x^*(k) [3.2]: seen (the central unit, an agent with
//! g_i > 0), not known at all (an agent with g_i = 0, the thesis's formulation), or estimated from what its
//! neighbours share (the leader observer, `[control.leader_observer]`).
//!
//! # The leader observer
//!
//! On a partially pinned team the thesis's structures [3.20]–[3.22] pass the leader's information to an
//! unpinned agent only through the relative errors, i.e. through the *motion* of the vehicles: the slowest
//! mode of the team, whose eigenvalue is λ_min(W), carries it, and on a weakly pinned team (a 20-line with
//! one pin: λ_min ≈ 0.006) that takes longer than a mission (agents/FORMATION_NOTES.md). The virtual leader
//! itself is not a hidden quantity: it follows the known model x^*(k+1) = A x^*(k) + B u^* with the mission's
//! constant u^* [3.2], so its whole trajectory follows from one state. The observer passes that state
//! through the graph as data instead of as motion, the distributed-observer structure of cooperative
//! tracking (Hong, Hu & Gao, Automatica 2006; Su & Huang, IEEE TAC 2012), here in its finite-time form:
//!
//! - a unit that sees the leader shares its pose x^*(k) (position and heading) with hop count 0;
//! - an unpinned agent adopts the estimate of the neighbour with the fewest hops to a pinned vehicle (ties:
//!   the freshest, then the lowest id), carries it forward by the leader's model over the message's age,
//!   and shares it on with one more hop; it keeps an estimate until a better one (fewer hops, or as few and
//!   fresher) arrives;
//! - the leader's velocities are taken to be its cruise velocities, the steady state of u^* on the model's
//!   velocity rows (a mission constant like u^* itself, and what the leader holds in every shipped
//!   scenario); so only the 3 pose numbers go on air.
//!
//! After diameter-many delivered shares every agent knows x^*(k) up to the frame's f32 rounding (1e-5 m at
//! 100 m), and each scheme runs with every vehicle pinned — W = ℒ + G′ with g′_i = the observer's gain for
//! the agents that estimate — which is the all-pinned design every scheme is built for. Until an agent has
//! an estimate it forms its errors as an unpinned agent does. What it uses is only what it received, so the
//! leader-independence property (agents/tests/leader_independence.rs) holds with the observer on.
//! A central unit sees x^* for every vehicle; with the switch on it forms every vehicle's pinning term as well
//! (the same G′), since the weak pinning of its cost on a partially pinned team is the same slow mode
//! (agents/FORMATION_NOTES.md) and nothing it would have to estimate. On in the default `robust`
//! formulation; off in `formulation = "thesis"`, which keeps the thesis's.

pub use crate::controller::LeaderShare;
use crate::controller::Received;
use crate::formation::VirtualLeader;
pub use crate::formation::cruise_velocity;
pub use crate::params::LeaderObserverParams;
use auv_plant::{Discretization, Input, State};
use nalgebra::Vector3;
use std::collections::VecDeque;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Anchor {
    /// The step `state` is x^* of (carried forward every step).
    step: u64,
    state: State,
    hops: u8,
    /// The send step of the share the estimate came from (its freshness).
    heard: u64,
}

#[derive(Debug, Clone, PartialEq)]
enum Source {
    /// x^* known: the central unit or a pinned agent.
    Seen(VirtualLeader),
    /// x^* unknown (g_i = 0, observer off).
    Unknown,
    /// x^* estimated from the neighbours' shares.
    Estimated { model: Discretization, u_star: Input, cruise: Vector3<f64>, anchor: Option<Anchor> },
}

/// x^*(k) as one unit knows it, at the current step and at the (few steps older) send times of neighbour
/// messages: keeps the last [`LeaderTrack::KEEP`] states so that lagged queries do not restart the recursion.
#[derive(Debug, Clone, PartialEq)]
pub struct LeaderTrack {
    source: Source,
    u_star: Input,
    recent: VecDeque<(u64, State)>,
    /// Whether the unit puts its leader knowledge in its shares (some neighbour estimates the leader).
    broadcast: bool,
}

impl LeaderTrack {
    /// States kept for lagged queries.
    pub const KEEP: usize = 256;

    fn with(source: Source, u_star: Input) -> Self {
        Self { source, u_star, recent: VecDeque::with_capacity(Self::KEEP), broadcast: false }
    }

    /// A unit that sees `leader`.
    pub fn seen(leader: VirtualLeader) -> Self {
        let u_star = leader.u_star();
        Self::with(Source::Seen(leader), u_star)
    }

    /// A unit that does not know x^* and never will (g_i = 0, observer off).
    pub fn unknown(u_star: Input) -> Self {
        Self::with(Source::Unknown, u_star)
    }

    /// A unit that estimates x^* from shares; `cruise` from [`cruise_velocity`].
    pub fn estimated(model: Discretization, u_star: Input, cruise: Vector3<f64>) -> Self {
        Self::with(Source::Estimated { model, u_star, cruise, anchor: None }, u_star)
    }

    /// What unit `owner` (None: the central unit) knows of the leader in `design`
    /// ([`crate::design::TeamDesign::estimates_leader`]), sharing its knowledge when some neighbour
    /// estimates the leader.
    pub fn for_unit(design: &crate::design::TeamDesign, owner: Option<usize>) -> Self {
        let leader = VirtualLeader::new(design.model.clone(), design.leader_initial, design.u_star);
        let Some(i) = owner else { return Self::seen(leader) };
        let mut track = if design.estimates_leader(i) {
            match cruise_velocity(&design.model, &design.u_star) {
                Some(v) => Self::estimated(design.model.clone(), design.u_star, v),
                None => Self::unknown(design.u_star),
            }
        } else if design.graph.leader_gains().get(i).is_some_and(|g| *g > 0.0) {
            Self::seen(leader)
        } else {
            Self::unknown(design.u_star)
        };
        track.broadcast = !matches!(track.source, Source::Unknown)
            && design.graph.neighbours(i).into_iter().any(|j| design.estimates_leader(j));
        track
    }

    /// u^*.
    pub fn u_star(&self) -> Input {
        self.u_star
    }

    /// Whether the unit sees x^* itself.
    pub fn sees(&self) -> bool {
        matches!(self.source, Source::Seen(_))
    }

    fn remember(&mut self, k: u64, x: State) {
        if self.recent.back().is_some_and(|(s, _)| *s >= k) {
            return;
        }
        if self.recent.len() == Self::KEEP {
            self.recent.pop_front();
        }
        self.recent.push_back((k, x));
    }

    /// x^*(k) as the unit knows it (None: not known). For an estimating unit, steps before its first estimate
    /// and older than what it keeps are not known.
    pub fn at(&mut self, k: u64) -> Option<State> {
        // Newest first: nearly every query is for this step or a message a few steps old.
        if let Some((_, x)) = self.recent.iter().rev().find(|(s, _)| *s == k) {
            return Some(*x);
        }
        let newest = self.recent.back().map(|(s, _)| *s);
        match &mut self.source {
            Source::Unknown => None,
            Source::Seen(leader) => {
                if newest.is_none_or(|n| k > n) {
                    let x = leader.at(k);
                    self.remember(k, x);
                    Some(x)
                } else {
                    // Older than everything kept: recompute without disturbing the forward cache.
                    Some(leader.clone().at(k))
                }
            }
            Source::Estimated { model, u_star, anchor, .. } => {
                let a = anchor.as_ref()?;
                if k < a.step {
                    return None;
                }
                let mut x = a.state;
                for _ in a.step..k {
                    x = model.a * x + model.b * *u_star;
                }
                Some(x)
            }
        }
    }

    /// Takes in the leader estimates among this step's received shares (an estimating unit only): adopts the
    /// one with the fewest hops, then the freshest, then the lowest sender, if it beats the one held (fewer
    /// hops, or as few and fresher); then carries the held one forward to `k`.
    pub fn hear(&mut self, k: u64, received: &[Received]) {
        let Source::Estimated { model, u_star, cruise, anchor } = &mut self.source else { return };
        let best = received
            .iter()
            .filter(|r| r.age <= k)
            .filter_map(|r| {
                let l = r.share.leader?;
                let finite = l.pose.iter().all(|v| v.is_finite());
                // One more hop must still be sharable (a frame carries hops < 255).
                (finite && l.hops < u8::MAX - 1).then(|| (l.hops + 1, r.age, r.from, l.pose))
            })
            .min_by_key(|(hops, age, from, _)| (*hops, *age, *from));
        if let Some((hops, age, _, pose)) = best {
            let step = k - age;
            let better = anchor.is_none_or(|a| hops < a.hops || (hops == a.hops && step > a.heard));
            if better {
                let mut state = State::zeros();
                state.fixed_rows_mut::<3>(0).copy_from(&Vector3::from(pose));
                state.fixed_rows_mut::<3>(3).copy_from(cruise);
                *anchor = Some(Anchor { step, state, hops, heard: step });
            }
        }
        // Carry the held estimate forward to k, so that later queries cost one step each.
        if let Some(a) = anchor.as_mut() {
            for _ in a.step..k {
                a.state = model.a * a.state + model.b * *u_star;
            }
            a.step = a.step.max(k);
            let x = a.state;
            self.remember(k, x);
        }
    }

    /// What the unit shares of the leader at step k: its pose of x^*(k) and hop count, when some neighbour
    /// estimates the leader and the unit knows it.
    pub fn share(&mut self, k: u64) -> Option<LeaderShare> {
        if !self.broadcast {
            return None;
        }
        let hops = match &self.source {
            Source::Seen(_) => 0,
            Source::Estimated { anchor: Some(a), .. } => a.hops,
            _ => return None,
        };
        let x = self.at(k)?;
        Some(LeaderShare { pose: [x[0], x[1], x[2]], hops })
    }

    /// Hops of the held estimate (0 when seen, None when not known).
    pub fn hops(&self) -> Option<u8> {
        match &self.source {
            Source::Seen(_) => Some(0),
            Source::Estimated { anchor, .. } => anchor.map(|a| a.hops),
            Source::Unknown => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::Share;
    use auv_plant::{OperatingPoint, VehicleId, VehicleParams, zoh};

    fn model() -> Discretization {
        zoh(&VehicleParams::default(), &OperatingPoint::default(), 0.2)
    }

    fn u_star() -> Input {
        Input::new(170.0, 0.0, 0.0)
    }

    fn id(i: usize) -> VehicleId {
        VehicleId::new(i as i64 + 1).unwrap()
    }

    #[test]
    fn cruise_velocity_is_the_fixed_point_of_the_velocity_rows() {
        let m = model();
        let v = cruise_velocity(&m, &u_star()).unwrap();
        let next = m.a.fixed_view::<3, 3>(3, 3) * v + m.b.fixed_view::<3, 3>(3, 0) * u_star();
        assert!((next - v).abs().max() < 1e-12, "{v:?} → {next:?}");
        assert!(v[0] > 0.5 && v[1].abs() < 1e-12 && v[2].abs() < 1e-12, "{v:?}");
        // A model whose velocity rows see the pose: the pose no longer determines x^*.
        let mut coupled = m.clone();
        coupled.a[(4, 2)] = 0.01;
        assert_eq!(cruise_velocity(&coupled, &u_star()), None);
    }

    /// A line 0 – 1 – 2 – 3 – 4 pinned at 0, shares delivered one step late: the estimate crosses one link
    /// per step, arrives with the hop count of the distance, and is then x^* itself.
    #[test]
    fn the_estimate_floods_a_line_in_diameter_steps_and_is_then_exact() {
        let m = model();
        let x0 = State::new(3.0, -2.0, 0.1, 1.0, 0.0, 0.0);
        let v = cruise_velocity(&m, &u_star()).unwrap();
        // The leader starts at cruise, as the observer assumes.
        let x0 = State::new(x0[0], x0[1], x0[2], v[0], v[1], v[2]);
        let mut truth = VirtualLeader::new(m.clone(), x0, u_star());
        let n = 5;
        let mut units: Vec<LeaderTrack> = (0..n)
            .map(|i| {
                let mut t = if i == 0 {
                    LeaderTrack::seen(VirtualLeader::new(m.clone(), x0, u_star()))
                } else {
                    LeaderTrack::estimated(m.clone(), u_star(), v)
                };
                t.broadcast = true;
                t
            })
            .collect();
        let mut last: Vec<Option<LeaderShare>> = vec![None; n];
        for k in 0..12u64 {
            for (i, unit) in units.iter_mut().enumerate() {
                let received: Vec<Received> = [i.wrapping_sub(1), i + 1]
                    .into_iter()
                    .filter(|j| *j < n)
                    .filter_map(|j| {
                        last[j].map(|l| Received {
                            from: id(j),
                            age: 1,
                            share: Share { leader: Some(l), ..Share::default() },
                        })
                    })
                    .collect();
                unit.hear(k, &received);
                if k < i as u64 {
                    assert_eq!(unit.at(k), None, "unit {i} cannot know x^* at step {k}");
                }
            }
            last = units.iter_mut().map(|u| u.share(k)).collect();
        }
        let x = truth.at(11);
        for (i, u) in units.iter_mut().enumerate() {
            assert_eq!(u.hops(), Some(i as u8));
            assert!((u.at(11).unwrap() - x).abs().max() < 1e-9, "unit {i}");
        }
    }

    #[test]
    fn a_held_estimate_is_replaced_only_by_fewer_hops_or_a_fresher_one_as_near() {
        let m = model();
        let v = cruise_velocity(&m, &u_star()).unwrap();
        let mut t = LeaderTrack::estimated(m, u_star(), v);
        let msg = |from: usize, age: u64, x: f64, hops: u8| Received {
            from: id(from),
            age,
            share: Share { leader: Some(LeaderShare { pose: [x, 0.0, 0.0], hops }), ..Share::default() },
        };
        t.hear(10, &[msg(1, 1, 5.0, 3), msg(2, 2, 7.0, 1)]);
        assert_eq!(t.hops(), Some(2), "the fewest hops wins over the freshest");
        t.hear(11, &[msg(1, 1, 100.0, 3)]);
        assert_eq!(t.hops(), Some(2), "more hops never replace the held estimate");
        let before = t.at(11).unwrap();
        t.hear(12, &[msg(3, 1, 50.0, 1)]);
        assert_eq!(t.hops(), Some(2));
        assert!((t.at(12).unwrap()[0] - 50.0 - v[0] * 0.2).abs() < 0.05, "as near and fresher: adopted");
        assert!((before[0] - 50.0).abs() > 1.0);
        // Non-finite or out-of-range estimates are ignored; an unknown unit never knows; a seen one always.
        t.hear(13, &[msg(4, 1, f64::NAN, 0), msg(4, 1, 1.0, u8::MAX)]);
        assert_eq!(t.hops(), Some(2));
        let mut blind = LeaderTrack::unknown(u_star());
        blind.hear(3, &[msg(1, 1, 1.0, 0)]);
        assert_eq!((blind.at(3), blind.share(3), blind.hops()), (None, None, None));
    }
}
