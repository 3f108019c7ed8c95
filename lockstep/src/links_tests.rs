//! Tests of the link layer ([`super`]): schedules, frames, triggers, the vessel's links.
use super::*;
use crate::link_setup::LinkSetup;
use auv_agents::controller::{MeasuredState, Share};

/// The agents' links of `ids` under `profile` at T_s = 0.2 s, seed 1.
fn layer(profile: LinkProfile, ids: &[VehicleId], schedule: ShareSchedule) -> Result<LinkLayer, LinkError> {
    LinkSetup::new(profile, ids, 1, 0.2, schedule)?.layer()
}

/// The vessel's links of `ids` under `profile` at T_s = 0.2 s, seed 1, sharing every step.
fn vessel(
    profile: LinkProfile,
    ids: &[VehicleId],
    validity: Option<u64>,
    tau_max: [f64; 3],
) -> Result<Option<VesselLink>, LinkError> {
    let mut setup = LinkSetup::new(profile, ids, 1, 0.2, ShareSchedule::Every(1))?;
    setup.command_validity_steps = validity;
    setup.tau_max = tau_max;
    setup.vessel()
}

/// Every vehicle of `ids` (on a line, 1 m apart) offers state `x` at every step of `steps`; returns what
/// reached the first, with the step it arrived by.
fn run_team(l: &mut LinkLayer, ids: &[VehicleId], x: [f64; 6], steps: u64) -> Vec<(Arrival, u64)> {
    let mut got = Vec::new();
    for k in 0..steps {
        l.set_positions(k, ids.iter().map(|v| (*v, (0.0, f64::from(v.get())))));
        for id in ids {
            l.transmit(k, *id, Share { state: Some(x), ..Share::default() }).unwrap();
        }
        got.extend(l.receive(k + 1).into_iter().filter(|a| a.dst == ids[0]).map(|a| (a, k + 1)));
    }
    got
}

/// Event-triggered sharing: a vehicle at rest where its neighbours predict it offers its first share,
/// then nothing until the heartbeat; a 0.15 m jump (threshold 0.1 m), a new Γ̂ or a gain message sends at
/// once. Breaking the prediction (a share on every turn) fails the counts.
#[test]
fn the_trigger_offers_only_what_the_neighbours_cannot_predict() {
    let ids = auv_agents::testing::ids(2);
    let model = auv_plant::zoh(&auv_plant::VehicleParams::default(), &auv_plant::OperatingPoint::default(), 0.2);
    let trigger = Trigger { threshold: 0.1, heartbeat_steps: 25, model, u_star: auv_plant::Input::zeros() };
    let mut l =
        layer(load_profile("ideal").unwrap(), &ids, ShareSchedule::Every(1)).unwrap().with_trigger(Some(trigger));
    let mut sent = Vec::new();
    for k in 0..60u64 {
        l.set_positions(k, ids.iter().map(|v| (*v, (0.0, f64::from(v.get())))));
        let x = if k >= 40 { [0.15, 0.0, 0.0, 0.0, 0.0, 0.0] } else { [0.0; 6] };
        let gamma_hat = (k >= 50).then_some([0.7, 1.0, 1.0]);
        l.transmit(k, ids[0], Share { state: Some(x), gamma_hat, ..Share::default() }).unwrap();
        sent.extend(l.receive(k + 1).into_iter().filter(|a| a.dst == ids[1]).map(|a| a.sent_step));
    }
    // First share, heartbeat at 25, the jump at 40, the new Γ̂ at 50.
    assert_eq!(sent, [0, 25, 40, 50]);
    let r = l.report(None);
    assert_eq!((r.totals.offered, r.held_back), (4, 56));
}

/// game-semi's 73 B share on EvoLogics every 4 s (turns 0.8 s apart, loss off): fitted to the 64 B payload
/// alone its 60 B frames take 0.82 s on air and collide with the next vehicle's; fitted to the turn's 58 B
/// ([`ShareSchedule::turn_payload`]) every frame arrives.
#[test]
fn a_frame_fitted_to_its_turn_does_not_collide() {
    let ids = auv_agents::testing::ids(5);
    let mut profile = load_profile("evologics-s2c-im").unwrap();
    profile.loss = Default::default();
    let schedule = ShareSchedule::Every(20);
    let bound = schedule.turn_payload(&profile, 0.2, ids.len(), 4.0 / profile.sound_speed_mps);
    assert_eq!(bound, Some(58));
    let leader = Some(auv_agents::leader::LeaderShare { pose: [1.0, 2.0, 0.1], hops: 1 });
    let semi =
        Share { state: Some([1.0; 6]), gamma_hat: Some([1.0; 3]), error: Some([0.5; 6]), leader, ..Share::default() };
    let run = |turn: Option<usize>| {
        let mut l = layer(profile.clone(), &ids, schedule).unwrap().with_turn_payload(turn);
        for k in 0..200u64 {
            l.set_positions(k, ids.iter().map(|v| (*v, (0.0, f64::from(v.get())))));
            for id in &ids {
                l.transmit(k, *id, semi.clone()).unwrap();
            }
            l.receive(k + 1);
        }
        l.receive(210);
        let r = l.report(None);
        (r.totals.offered, r.totals.delivered, r.totals.dropped.collision + r.totals.dropped.half_duplex)
    };
    let (offered, delivered, collided) = run(None);
    assert!(offered == 200 && collided > 0, "{offered} {delivered} {collided}");
    assert_eq!(run(bound), (200, 200, 0));
    // The bound is the largest: one byte more would end after the next turn begins.
    let end = |b: usize| profile.airtime.of(b).unwrap() + 4.0 / profile.sound_speed_mps;
    assert!(end(58) <= 0.8 && end(59) > 0.8, "{} {}", end(58), end(59));
}

/// On the M64 (8 B packets, 1 s TDMA slots in team order) with `ShareSchedule::Slots`, each vehicle offers
/// once per 5 s cycle, at the step its slot begins, and the state goes as the 8-byte compact frame: it
/// arrives after the 0.5 s packet, rounded to the frame's 0.05 m. Off slots nothing is offered. A compact
/// frame older than 64 steps would be taken for a newer one (checked on `seen_step`).
#[test]
fn slot_shares_go_fresh_in_the_compact_frame() {
    let ids = auv_agents::testing::ids(5);
    let mut profile = load_profile("wl-m64").unwrap();
    profile.loss = Default::default();
    let mut l = layer(profile, &ids, ShareSchedule::Slots).unwrap();
    let mut seen = Vec::new();
    for (a, at) in run_team(&mut l, &ids, [10.02, -3.0, 0.1, 0.5, 0.0, 0.0], 50) {
        seen.push((a.src.get(), a.sent_step, at));
        let got = a.share.state.unwrap();
        assert!((got[0] - 10.0).abs() < 1e-9 && (got[3] - 0.5).abs() < 0.02, "{got:?}");
    }
    // Vehicle i's slot begins at (i − 1) s of each 5 s cycle: steps 5(i − 1) + 25c; it arrives 0.5 s
    // (and a few metres of propagation) later, 3 steps on.
    let want: Vec<(u16, u64, u64)> = (0..2)
        .flat_map(|c| (2..=5u16).map(move |i| (i, 5 * u64::from(i - 1) + 25 * c, 5 * u64::from(i - 1) + 25 * c + 3)))
        .collect();
    let mut got = seen.clone();
    got.sort_by_key(|s| (s.1, s.0));
    assert_eq!(got, want);
    let r = l.report(None);
    assert_eq!((r.largest_share_bytes, r.too_large), (8, 0));
    assert_eq!(r.totals.offered, 2 * 5 * 4, "one share per vehicle and cycle, 4 receivers each");
    assert_eq!(seen_step(100, 163, true), 100);
    assert_eq!(seen_step(100, 164, true), 164);
    assert_eq!(seen_step(100, 164, false), 100);
    // "slot" on a profile without TDMA is refused.
    assert!(layer(load_profile("evologics-s2c-im").unwrap(), &ids, ShareSchedule::Slots).is_err());
}

/// The default command validity: EvoLogics, five vehicles: a 46 B frame is 0.661 s on air, 0.05 s of
/// processing, 0.667 s across the 1000 m range: 1.378 s, 7 steps.
#[test]
fn a_command_is_valid_while_it_can_still_be_on_its_way() {
    let ids = auv_agents::testing::ids(5);
    let ch = AcousticChannel::new(load_profile("evologics-s2c-im").unwrap(), &ids, 1).unwrap();
    assert_eq!(default_command_validity(&ch, 5, 0.2), 7);
    // The M64's table frame (8 B) is all a packet can be: 0.5 s + 200 m → 4 steps.
    let ch = AcousticChannel::new(load_profile("wl-m64").unwrap(), &ids, 1).unwrap();
    assert_eq!(default_command_validity(&ch, 5, 0.2), 4);
    // Ideal timing with a loss rate: no delay at all, so a command serves the next step, when it arrives.
    let mut lossy = load_profile("ideal").unwrap();
    lossy.loss.bernoulli = 0.3;
    let ch = AcousticChannel::new(lossy, &ids, 1).unwrap();
    assert_eq!(default_command_validity(&ch, 5, 0.2), 1);
}

/// With `ShareSchedule::Every(5)` each of 5 agents offers one share per 5 steps, each on a step of its own (the
/// half-duplex modems take turns); what arrives is the share as its frame carries it (f32).
#[test]
fn agents_take_turns_and_receive_the_framed_share() {
    let ids = auv_agents::testing::ids(5);
    let mut l = layer(load_profile("ideal").unwrap(), &ids, ShareSchedule::Every(5)).unwrap();
    let mut sent_at = vec![Vec::new(); 5];
    for (a, _) in run_team(&mut l, &ids, [0.1, 0.2, 0.3, 1.0 / 3.0, 0.0, 0.0], 20) {
        sent_at[ids.iter().position(|v| *v == a.src).unwrap()].push(a.sent_step);
        assert_eq!(a.share.state.unwrap()[3], f64::from((1.0f64 / 3.0) as f32));
    }
    assert!(sent_at[0].is_empty(), "no self-delivery");
    for (i, steps) in sent_at.iter().enumerate().skip(1) {
        let want: Vec<u64> = (0..4).map(|c| c * 5 + i as u64).collect();
        assert_eq!(steps, &want, "agent {} sends at its own phase", i + 1);
    }
    let r = l.report(None);
    assert_eq!(r.totals.offered, 4 * 5 * 4, "4 shares per agent, 4 receivers each");
    assert_eq!(r.largest_share_bytes, 30);
}

/// The vessel's links: none on the ideal profile; otherwise measurements arrive with their age, commands
/// take effect when their frame has reached the vehicle (u^* before), saturated to the vehicle limits.
#[test]
fn vessel_links_delay_measurements_and_commands() {
    let ids = auv_agents::testing::ids(2);
    assert!(vessel(load_profile("ideal").unwrap(), &ids, Some(2), [400.0; 3]).unwrap().is_none());
    let slow = LinkProfile::from_toml_str(
        "name = \"slow\"\nmax_payload = 64\nairtime = { preamble_s = 0.3 }\npropagation = { model = \"fixed\", delay_s = 0.0 }\n\
         half_duplex = false\ncollisions = \"none\"\n",
    )
    .unwrap();
    let mut v = vessel(slow.clone(), &ids, Some(5), [400.0; 3]).unwrap().unwrap();
    let xy: Vec<_> = ids.iter().map(|i| (*i, (0.0, f64::from(i.get())))).collect();
    let meas = |k: u64| -> Vec<MeasuredState> {
        ids.iter().map(|i| MeasuredState { vehicle: *i, age: 0, state: auv_plant::State::repeat(k as f64) }).collect()
    };
    let u_star = auv_plant::Input::new(170.0, 0.0, 0.0);
    assert!(v.uplink(0, &xy, &meas(0), 10).is_empty(), "0.3 s on air: nothing at t = 0");
    assert_eq!(v.commands_in_effect(0, &[], u_star), vec![(ids[0], u_star), (ids[1], u_star)]);
    v.downlink(0, &[(ids[0], auv_plant::Input::new(900.0, 1.0, 2.0)), (ids[1], auv_plant::Input::new(1.0, 1.0, 1.0))]);
    let _ = v.uplink(1, &xy, &meas(1), 10);
    let known = v.uplink(2, &xy, &meas(2), 10);
    assert_eq!(known.len(), 2);
    // Step 0 arrived at 0.3 s; step 1 waits for the modem (busy until 0.3 s) and arrives at 0.6 s.
    assert!(known.iter().all(|m| m.age == 2 && m.state[0] == 0.0), "{known:?}");
    assert!(v.uplink(3, &xy, &meas(3), 10).iter().all(|m| m.age == 2 && m.state[0] == 1.0));
    let now = v.commands_in_effect(3, &[], u_star);
    assert_eq!(now[0].1, auv_plant::Input::new(400.0, 1.0, 2.0), "saturated to the vehicle's 400 N");
    assert_eq!(now[1].1, auv_plant::Input::new(1.0, 1.0, 1.0));
    // The step-0 command is valid for 5 steps after it: applied up to step 5, the safe law u^* from step 6.
    assert_eq!(v.commands_in_effect(5, &[], u_star)[1].1, auv_plant::Input::new(1.0, 1.0, 1.0));
    assert_eq!(v.commands_in_effect(6, &[], u_star), vec![(ids[0], u_star), (ids[1], u_star)]);
    let reserved = [VehicleId::new(999).unwrap()];
    assert!(vessel(slow, &reserved, Some(5), [400.0; 3]).is_err());
}
