//! When a vehicle offers its share: the share schedule (a period in steps, or once per own TDMA slot) and
//! event-triggered sharing ([`Trigger`]), used by [`crate::links::LinkLayer`] and
//! [`crate::links::VesselLink`].

use auv_agents::controller::Share;
use auv_agents::link::{AcousticChannel, Airtime, CollisionModel, LinkProfile};
use auv_plant::VehicleId;
use serde::{Deserialize, Serialize};

/// When a vehicle offers its share (resolved from `links.share_period` or the profile's documented period).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ShareSchedule {
    /// Every n ≥ 1 steps; node i of N offers at the steps ≡ i·n/N (mod n), so that half-duplex modems are
    /// not all transmitting (and deaf) at the same moment.
    Every(u64),
    /// Once per own TDMA slot, at the step in which the slot begins: the share goes on air at most one
    /// sampling time old, whatever the length of the TDMA cycle.
    Slots,
}

impl ShareSchedule {
    /// The shortest gap [steps] between two nodes' turns of `Every(n)` among `nodes` (the wrap-around gap
    /// included); `None` for slots, a single node, or nodes sharing a step.
    fn shortest_gap(self, nodes: usize) -> Option<u64> {
        let Self::Every(n) = self else { return None };
        let (n, m) = (n.max(1), nodes as u64);
        if m < 2 {
            return None;
        }
        let offset = |i: u64| i * n / m;
        let gap =
            (0..m).map(|i| if i + 1 < m { offset(i + 1) - offset(i) } else { n + offset(0) - offset(i) }).min()?;
        (gap > 0).then_some(gap)
    }

    /// The largest share frame [bytes] that is off the air everywhere before the next node's turn begins,
    /// when that is tighter than the profile's payload limit; `None` when the schedule needs no bound (slots,
    /// whose length the profile sets; a channel where overlaps are harmless) or when no frame could fit.
    ///
    /// A frame of airtime a sent by A at t and B's turn at t + s: B is deaf while it transmits (half duplex)
    /// and two arrivals overlapping at a receiver R are lost (destructive), so A's frame must have reached B,
    /// and ended at every R, by t + s: s ≥ a + max(d_AB, d_AR − d_BR)/c = a + `guard_s`, the propagation
    /// delay across the team. Without this bound game-semi's 60 B frames (0.82 s at 720 bit/s) overran the
    /// 0.8 s turn gap of EvoLogics at 4 s and two in three were lost; the frame is fitted instead
    /// ([`crate::payload::fit_to_payload`]).
    pub fn turn_payload(self, profile: &LinkProfile, ts: f64, nodes: usize, guard_s: f64) -> Option<usize> {
        if !profile.half_duplex && profile.collisions == CollisionModel::None {
            return None;
        }
        let budget = self.shortest_gap(nodes)? as f64 * ts - guard_s.max(0.0);
        let fits = |b: usize| profile.airtime.of(b).is_some_and(|a| a <= budget + 1e-9);
        let limit = profile.payload_limit();
        let largest = match (limit, &profile.airtime) {
            (Some(l), _) => (1..=l).rev().find(|&b| fits(b))?,
            (None, Airtime { table: None, bitrate_bps: Some(r), preamble_s }) if budget >= *preamble_s => {
                ((budget - preamble_s) * r / 8.0 + 1e-9).floor() as usize
            }
            _ => return None,
        };
        (largest >= 1 && limit.is_none_or(|l| largest < l)).then_some(largest)
    }

    /// Whether node `idx` of `nodes` (`node` on `channel`) offers at step k.
    pub(crate) fn turn(
        self,
        channel: &AcousticChannel,
        ts: f64,
        k: u64,
        node: VehicleId,
        idx: usize,
        nodes: usize,
    ) -> bool {
        match self {
            Self::Every(n) => {
                let n = n.max(1);
                k % n == idx as u64 * n / nodes.max(1) as u64
            }
            Self::Slots => channel.slot_begins_in(node, k as f64 * ts, (k + 1) as f64 * ts).unwrap_or(false),
        }
    }
}

/// Event-triggered sharing ([links.trigger]): on its turns a vehicle offers its share only when the share
/// carries something its neighbours lack (a gain message, a new Γ̂ or leader hop count), when `heartbeat_steps`
/// have passed since its last offer, or when its position x_j(k) lies more than `threshold` from where its
/// neighbours predict it: its last offered state carried forward with the model and its shared plan, as
/// [`auv_agents::mpc::neighbours::TeamKnowledge::estimate`] does, x(t+1) = A x + B (u^* + δu(t)).
#[derive(Debug, Clone, PartialEq)]
pub struct Trigger {
    /// Position deviation [m] that triggers a share.
    pub threshold: f64,
    /// Longest gap between two offers [steps].
    pub heartbeat_steps: u64,
    /// The prediction model (A, B).
    pub model: auv_plant::Discretization,
    /// The mission's feed-forward u^*.
    pub u_star: auv_plant::Input,
}

/// What a sender last offered under a trigger.
#[derive(Debug, Clone)]
pub(crate) struct LastOffer {
    pub(crate) step: u64,
    pub(crate) share: Share,
}

impl Trigger {
    /// Where the neighbours put the sender at step k, from its last offer.
    fn predicted(&self, last: &LastOffer, k: u64) -> Option<auv_plant::State> {
        let mut x = auv_plant::State::from(last.share.state?);
        for t in last.step..k {
            let h = usize::try_from(t - last.step).unwrap_or(usize::MAX);
            let plan = &last.share.plan;
            let du = match plan.len() {
                0 => [0.0; 3],
                n if h <= n => plan[h.min(n - 1)],
                _ => [0.0; 3],
            };
            let g = auv_plant::Input::from(last.share.gamma_hat.unwrap_or([1.0; 3]));
            x = self.model.a * x + self.model.b * (self.u_star + auv_plant::Input::from(du).component_mul(&g));
        }
        Some(x)
    }

    /// Whether `share` at step k is worth offering, given the last offer.
    pub(crate) fn fires(&self, last: Option<&LastOffer>, k: u64, share: &Share) -> bool {
        let Some(last) = last else { return true };
        if k.saturating_sub(last.step) >= self.heartbeat_steps
            || share.gains.is_some()
            || share.gamma_hat != last.share.gamma_hat
            || share.leader.map(|l| l.hops) != last.share.leader.map(|l| l.hops)
        {
            return true;
        }
        match (share.state, self.predicted(last, k)) {
            (Some(x), Some(p)) => (x[0] - p[0]).hypot(x[1] - p[1]) > self.threshold,
            _ => true,
        }
    }
}
