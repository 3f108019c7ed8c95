//! Fitting a share to a modem's payload: which parts of an oversized share go on air, and when the leader
//! estimate does ([`fit_to_payload`], used by [`crate::links::LinkLayer::transmit`]).

use auv_agents::controller::Share;
use auv_agents::link::compact;
use auv_agents::link::frame::{self, FrameError};
use auv_plant::VehicleId;

/// Whether a sender's frame this many frames after its leader estimate last changed is a leader turn: the
/// first three (a lost frame or two do not stall the estimate's spread), then every eighth (for a unit that
/// joins late or restarts).
pub fn leader_turn(frames_since_change: u64) -> bool {
    frames_since_change < 3 || frames_since_change % 8 == 0
}

/// Fits a share into a modem payload of `limit` bytes (`size` gives a share's frame size). A share that fits
/// goes whole. One that does not carries the leader estimate only on a leader turn, where it gives way to
/// nothing: the gains, the plan, the error, Γ̂ and at last the state are dropped, in that order, until the
/// frame fits. Off a leader turn the estimate is dropped first (an unpinned agent needs it only until it has
/// adopted it: the leader follows a known model, [`auv_agents::leader`]), then the gains, the plan, the error
/// and Γ̂, never the state. Returns the share and whether anything was dropped; a share that still does not
/// fit, or that would go empty, goes as it is and is rejected as too large.
pub fn fit_to_payload(share: Share, limit: usize, leader_turn: bool, size: impl Fn(&Share) -> usize) -> (Share, bool) {
    if size(&share) <= limit {
        return (share, false);
    }
    let mut s = share.clone();
    if !leader_turn {
        s.leader = None;
    }
    let mut strips: Vec<fn(&mut Share)> =
        vec![|s| s.gains = None, |s| s.plan.clear(), |s| s.error = None, |s| s.gamma_hat = None];
    if s.leader.is_some() {
        strips.push(|s| s.state = None);
    }
    let fits = |s: &Share| size(s) <= limit && *s != Share::default();
    for strip in strips {
        if fits(&s) {
            return (s, true);
        }
        strip(&mut s);
    }
    if fits(&s) { (s, true) } else { (share, false) }
}

/// The frame of `src`'s share at step k on a modem of `limit` bytes: the standard frame
/// ([`frame::quantize`]) when it fits, else the 8-byte compact frame ([`compact::quantize`]) when the share
/// is a state or a leader estimate alone. Returns the bytes, the share as the receiver gets it, and whether
/// the frame is compact (its step is carried mod [`compact::STEP_MOD`]).
pub fn encode_share(
    src: VehicleId,
    k: u64,
    share: &Share,
    limit: Option<usize>,
) -> Result<(Vec<u8>, Share, bool), FrameError> {
    let standard = frame::quantize(src, k, share);
    match (&standard, limit) {
        (Ok((b, _)), Some(l)) if b.len() > l && l >= compact::LEN && compact::Compact::of_share(share).is_some() => {
            compact::quantize(k, share).map(|(b, s)| (b.to_vec(), s, true))
        }
        _ => standard.map(|(b, s)| (b, s, false)),
    }
}

/// The size of the frame [`encode_share`] would send (`usize::MAX` for a share no frame can carry).
pub fn frame_len(src: VehicleId, k: u64, share: &Share, limit: Option<usize>) -> usize {
    encode_share(src, k, share, limit).map_or(usize::MAX, |(b, _, _)| b.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use auv_agents::link::frame;
    use auv_plant::VehicleId;

    /// A share that fits goes whole; one that does not carries the leader estimate on leader turns only,
    /// dropping the other parts in order until it fits (exact frame sizes of docs/wire.md §7), and drops the
    /// estimate otherwise; nothing helps a frame whose state alone is too large.
    #[test]
    fn shares_are_fitted_to_the_payload() {
        let id = VehicleId::new(2).unwrap();
        let size = |s: &Share| frame::encode(id, 7, s).unwrap().len();
        let leader = Some(auv_agents::leader::LeaderShare { pose: [1.0, 2.0, 0.1], hops: 1 });
        // game-semi: state, Γ̂, error and the leader estimate, 73 B.
        let semi = Share {
            state: Some([1.0; 6]),
            gamma_hat: Some([1.0; 3]),
            error: Some([0.5; 6]),
            leader,
            ..Share::default()
        };
        assert_eq!(size(&semi), 73);
        assert_eq!(fit_to_payload(semi.clone(), 80, false, size), (semi.clone(), false));
        let (off, t) = fit_to_payload(semi.clone(), 64, false, size);
        assert!(t && off.leader.is_none() && off.error.is_some() && size(&off) == 60, "{off:?}");
        // At the 58 B of a 0.8 s EvoLogics turn (ShareSchedule::turn_payload) the error goes too.
        let (off58, _) = fit_to_payload(semi.clone(), 58, false, size);
        assert!(off58.error.is_none() && off58.gamma_hat.is_some() && size(&off58) == 36, "{off58:?}");
        let (on, t) = fit_to_payload(semi.clone(), 64, true, size);
        assert!(t && on.leader == leader && on.error.is_none() && on.state.is_some() && size(&on) == 49, "{on:?}");
        // A 32 B WHOI frame: the state (30 B) off a leader turn, the estimate alone (19 B) on one.
        let small = Share { state: Some([1.0; 6]), leader, ..Share::default() };
        assert_eq!(fit_to_payload(small.clone(), 32, false, size).0.leader, None);
        let (only, _) = fit_to_payload(small.clone(), 32, true, size);
        assert!(only.state.is_none() && only.leader == leader && size(&only) == 19, "{only:?}");
        // An 8 B M64 frame: the compact frame carries the state off a leader turn and the estimate on one.
        let size8 = |s: &Share| frame_len(id, 7, s, Some(8));
        let (state, t) = fit_to_payload(small.clone(), 8, false, size8);
        assert!(t && state == Share { state: small.state, ..Share::default() } && size8(&state) == 8, "{state:?}");
        let (est, t) = fit_to_payload(small.clone(), 8, true, size8);
        assert!(t && est == Share { leader, ..Share::default() } && size8(&est) == 8, "{est:?}");
        // game-semi off a leader turn keeps its state and drops Γ̂ and the error for the 8 B frame.
        let (g, t) = fit_to_payload(semi.clone(), 8, false, size8);
        assert!(t && g == Share { state: semi.state, ..Share::default() }, "{g:?}");
        // Nothing goes empty: a share without a state or an estimate is never fitted down to a bare header.
        let plan_only = Share { plan: vec![[1.0; 3]; 4], ..Share::default() };
        assert_eq!(fit_to_payload(plan_only.clone(), 8, false, size8), (plan_only, false));
        // With the standard frame alone nothing fits 8 B, and the share goes as it is (rejected as too large).
        assert_eq!(fit_to_payload(small.clone(), 8, true, size), (small.clone(), false));
        // Leader turns: the first three frames after the estimate changed, then every eighth.
        let turns: Vec<u64> = (0..20).filter(|n| leader_turn(*n)).collect();
        assert_eq!(turns, [0, 1, 2, 8, 16]);
    }
}
