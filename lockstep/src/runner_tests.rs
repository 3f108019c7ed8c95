//! The lockstep runner's own tests (the module is `runner::tests`).

use super::*;
use crate::config::{DEFAULT_SCENARIO, Scenario};
use auv_agents::controller::Decision;

/// A 3-hour survey at 1 m/s ends 10.8 km from the origin, beyond `divergence_limit` = 1e4: divergence is
/// judged on the tracking error, so the mission completes and stays in formation.
#[test]
fn a_three_hour_mission_completes_in_formation() {
    let secs = 3.0 * 3600.0;
    let text = DEFAULT_SCENARIO
        .replace("duration = 40.0", &format!("duration = {secs:?}"))
        .replace("window = [0.0, 40.0]", &format!("window = [{:?}, {secs:?}]", secs - 60.0));
    let r = Scenario::parse(&text).unwrap().resolve(None).unwrap();
    let out = run(&r).unwrap();
    assert!(out.failure.is_none(), "{:?}", out.failure);
    assert_eq!(out.stats.steps, 54_000);
    let last = out.recording.samples.last().unwrap();
    assert!(last.truth.iter().all(|x| x[0] > 1.07e4), "{:?}", last.truth[0]);
    for (x, d) in last.truth.iter().zip(&last.reference) {
        assert!(((x[0] - d[0]).powi(2) + (x[1] - d[1]).powi(2)).sqrt() < 0.5, "{x} vs {d}");
    }
    let m = out.metrics.unwrap();
    assert!(m.j_x.is_finite() && m.j_x < 1.0, "{m:?}");
}

/// The chapter-3 scenario cut to `duration` seconds with `extra` TOML appended, for `scheme`.
fn resolved(extra: &str, duration: f64, scheme: SchemeKind) -> Resolved {
    let text = DEFAULT_SCENARIO
        .replace("duration = 40.0", &format!("duration = {duration:?}"))
        .replace("window = [0.0, 40.0]", &format!("window = [0.0, {duration:?}]"))
        + extra;
    Scenario::parse(&text).unwrap().resolve(Some(scheme)).unwrap()
}

/// A 40 % LOE on AUV 2's x axis at 1 s, reported by the emulated FDI 1 s later without error.
const FAULT: &str = "\n[[faults]]\nvehicle = 2\naxis = \"x\"\nt_f = 1.0\nkind = \"loe\"\nloss = 0.4\n\n[fdi]\naccommodate = true\ndelay = 1.0\nerror = 0.0\n";

fn run_to_end(ls: &mut Lockstep<'_>) {
    while ls.running() {
        ls.step();
    }
}

/// The plant starts from the scenario's initial states, holds a vehicle's previous command when its
/// fresh one is missing (u^* before any), counts each hold, and stops after the scenario's steps.
#[test]
fn the_plant_loop_holds_and_counts_missing_commands() {
    let r = resolved("", 0.4, SchemeKind::MpcSemi);
    let mut p = PlantLoop::new(&r).unwrap();
    assert_eq!(p.truth(), &r.initial[..]);
    assert!(p.running());
    let u = Input::new(10.0, -3.0, 1.0);
    p.apply(&[None, Some(u), None, None, None]);
    assert_eq!(p.stats.held_commands, 4);
    // The commands step 0 ran on (what the ROS 2 bridge publishes as the wrench in effect): u where it came,
    // u^* held (no command before) elsewhere.
    let star = r.design.u_star;
    assert_eq!(p.held(), &[star, u, star, star, star][..]);
    assert_ne!(p.truth(), &r.initial[..], "the plant moved");
    p.apply(&[Some(u); 5]);
    assert_eq!(p.held(), &[u; 5][..]);
    assert_eq!(p.stats.held_commands, 4, "no hold on the second step");
    assert_eq!((p.step_index(), p.stats.steps), (2, 2));
    assert!(!p.running(), "0.4 s is two steps");
}

/// The emulated FDI reaches the faulty vehicle's agent — and no other — at the step of t_f + t_d,
/// with the lost effectiveness, and is counted; every agent shares a plan every step and reports its
/// design figures; with the emulated FDI turned off nothing is delivered.
#[test]
fn the_emulated_fdi_reaches_the_faulty_vehicles_agent_at_its_step() {
    let r = resolved(FAULT, 3.0, SchemeKind::MpcSemi);
    let mut ls = Lockstep::new(&r).unwrap();
    run_to_end(&mut ls);
    for (i, u) in ls.units().iter().enumerate() {
        let s = u.stats();
        if i == 1 {
            let e = u.fdi_events();
            assert_eq!(e.len(), 1, "{e:?}");
            assert_eq!((e[0].vehicle, e[0].step), (2, 10), "{e:?}: t = 2 s is step 10");
            assert!((e[0].gamma_hat[0] - 0.6).abs() < 1e-12 && e[0].gamma_hat[1] == 1.0, "{e:?}");
            assert_eq!(s.fdi_deliveries, 1);
            assert_eq!(s.redesigns, 1);
        } else {
            assert!(u.fdi_events().is_empty(), "agent {i}: {:?}", u.fdi_events());
            assert_eq!(s.fdi_deliveries, 0);
        }
        assert_eq!(s.messages_offered, 15, "agent {i}: a plan every one of the 15 steps");
        assert!(s.riccati_iterations > 0, "agent {i}: the design's figures are in the stats");
    }
    let mut off = Lockstep::new(&r).unwrap();
    off.units_mut().iter_mut().for_each(UnitDriver::disable_emulated_fdi);
    run_to_end(&mut off);
    assert!(off.units().iter().all(|u| u.fdi_events().is_empty() && u.stats().fdi_deliveries == 0));
}

/// What an agent takes from the shares that reached it: its neighbours' only, those no older than
/// `links.max_age`; absent neighbours are counted from step 1 on, and only once the agent itself shares.
#[test]
fn an_agent_takes_its_neighbours_fresh_enough_shares_and_counts_the_absent() {
    let r = resolved("", 1.0, SchemeKind::MpcSemi);
    let mut ls = Lockstep::new(&r).unwrap();
    let graph = r.design.graph.clone();
    let ids = graph.ids().to_vec();
    let max_age = r.links.max_age_steps;
    let k = 10 + max_age;
    let mut shares = BTreeMap::new();
    // Agent 0's neighbours on the ring are vehicles 2 and 5; vehicle 3 is not one.
    shares.insert(ids[1], (k - max_age, Share::default()));
    shares.insert(ids[4], (k - max_age - 1, Share::default()));
    shares.insert(ids[2], (k, Share::default()));
    let measured: Vec<MeasuredState> =
        ids.iter().map(|&v| MeasuredState { vehicle: v, age: 0, state: auv_plant::State::zeros() }).collect();
    let unit = &mut ls.units_mut()[0];
    let (own, received) = unit.inputs(&graph, k, &measured, &shares);
    assert_eq!(own.len(), 1);
    assert_eq!(own[0].vehicle, ids[0]);
    assert_eq!(received.len(), 1, "only vehicle 2's share is a neighbour's and fresh enough");
    assert_eq!((received[0].from, received[0].age), (ids[1], max_age));
    assert_eq!(unit.counted.absent_neighbour_steps, 0, "the agent has shared nothing yet");
    assert_eq!(ls.step_index(), 0);
    ls.step();
    assert_eq!(ls.step_index(), 1);
    let unit = &mut ls.units_mut()[0];
    assert_eq!(unit.counted.messages_offered, 1);
    unit.inputs(&graph, 0, &measured, &BTreeMap::new());
    assert_eq!(unit.counted.absent_neighbour_steps, 0, "step 0 has no shares to miss");
    unit.inputs(&graph, k, &measured, &shares);
    assert_eq!(unit.counted.absent_neighbour_steps, 1, "vehicle 5's share is too old");
}

/// The estimated FDI watches each agent's own vehicle and learns from its fresh measurements; the
/// commands a unit is told were applied (`applied`) are the ones its regression uses.
#[test]
fn the_estimated_fdi_learns_from_fresh_measurements_and_the_applied_commands() {
    let extra = "\n[fdi]\naccommodate = true\nmode = \"estimated\"\n";
    let r = resolved(extra, 2.0, SchemeKind::MpcSemi);
    let mut ls = Lockstep::new(&r).unwrap();
    run_to_end(&mut ls);
    for (i, u) in ls.units().iter().enumerate() {
        let own = r.ids[i];
        let watched: Vec<VehicleId> = u.estimated_fdi().keys().copied().collect();
        assert_eq!(watched, vec![own], "agent {i}");
        assert!(u.estimated_fdi()[&own].estimator().updates() >= 9, "agent {i}: one update a fresh step");
    }
    let r = resolved(extra, 2.0, SchemeKind::MpcCentralized);
    let (mut a, mut b) = (Lockstep::new(&r).unwrap(), Lockstep::new(&r).unwrap());
    a.step();
    b.step();
    b.units_mut()[0].applied(0, &[(r.ids[0], Input::new(300.0, 40.0, 5.0))]);
    a.step();
    b.step();
    let gamma = |l: &Lockstep<'_>| l.units()[0].estimated_fdi()[&r.ids[0]].estimator().gamma_raw();
    assert_ne!(gamma(&a), gamma(&b), "the regression of step 0 used the applied command");
    let other = |l: &Lockstep<'_>| l.units()[0].estimated_fdi()[&r.ids[1]].estimator().gamma_raw();
    assert_eq!(other(&a), other(&b), "the other vehicles' regressions are untouched");
}

/// A controller that falls back on odd steps and fails at step 3: the unit's bookkeeping of a step.
#[derive(Debug)]
struct Scripted(VehicleId);

impl Controller for Scripted {
    fn unit(&self) -> ControlUnit {
        ControlUnit::Agent(self.0)
    }

    fn step(&mut self, obs: &Observation<'_>) -> Result<Decision, auv_agents::ControlError> {
        if obs.step == 3 {
            return Err(auv_agents::ControlError::MissingMeasurement(self.0, 3));
        }
        Ok(Decision {
            commands: vec![(self.0, Input::zeros())],
            share: Some(Share::default()),
            fallback: obs.step % 2 == 1,
        })
    }
}

/// Fallbacks, failed steps and offered shares are counted step by step, the first error is kept with its
/// step, and a failed step offers nothing.
#[test]
fn a_units_step_counts_fallbacks_failures_and_shares() {
    let r = resolved("", 2.0, SchemeKind::MpcSemi);
    let mut u = UnitDriver::new(Box::new(Scripted(r.ids[0])), &r);
    let mut failed = Vec::new();
    for k in 0..6 {
        let step = u.step(k, &[], &[]);
        assert_eq!(step.share.is_some(), k != 3, "step {k}");
        if step.error.is_some() {
            failed.push(k);
        }
    }
    assert_eq!(failed, vec![3]);
    let s = u.stats();
    assert_eq!((s.fallbacks, s.failed_steps, s.messages_offered), (2, 1, 5), "fallbacks at 1 and 5, failure at 3");
    assert!(u.first_error.as_deref().is_some_and(|e| e.starts_with("step 3: ")), "{:?}", u.first_error);
}

/// The divergence check compares step k+1's states with the formation's reference at k+1. On the
/// noiseless linear plant a team that starts 0.09 m ahead of its places at the leader's 0.09 m/s and
/// applies u^* stays exactly 0.09 m ahead, inside a limit of 0.1 m; against the reference of step k
/// (0.018 m further behind) it would be 0.108 m off and refused. (The limit also bounds the velocities,
/// hence the slow leader.)
#[test]
fn the_divergence_check_uses_the_reference_of_the_step_reached() {
    let text = DEFAULT_SCENARIO
        .replace("model = \"nonlinear\"", "model = \"linear\"")
        .replace("current_mean = [4.0, 4.0, 0.0]", "current_mean = [0.0, 0.0, 0.0]")
        .replace("current_sigma = [5e-3, 5e-3, 0.0]", "current_sigma = [0.0, 0.0, 0.0]")
        .replace("noise_sigma = [5e-3, 5e-3, 5e-3, 0.0, 0.0, 0.0]", "noise_sigma = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]")
        .replace("divergence_limit = 1e4", "divergence_limit = 0.1")
        .replace("initial = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]", "initial = [0.0, 0.0, 0.0, 0.09, 0.0, 0.0]")
        .replace("u_star = [170.0, 0.0, 0.0]", "u_star = [15.3, 0.0, 0.0]");
    let mut r = Scenario::parse(&text).unwrap().resolve(Some(SchemeKind::MpcSemi)).unwrap();
    let mut leader = VirtualLeader::new(r.design.model.clone(), r.design.leader_initial, r.design.u_star);
    let start = leader.at(0);
    r.initial = (0..r.ids.len())
        .map(|i| r.design.formation.desired(i, &start) + auv_plant::State::new(0.09, 0.0, 0.0, 0.0, 0.0, 0.0))
        .collect();
    let mut p = PlantLoop::new(&r).unwrap();
    for _ in 0..5 {
        p.apply(&vec![Some(r.design.u_star); r.ids.len()]);
    }
    assert!(p.failure.is_none(), "{:?}", p.failure);
    assert_eq!(p.stats.steps, 5);
}

/// A centralized scheme over an acoustic profile: every step's commands go through the vessel's
/// downlink, so the vehicles apply what is in effect there (the safe law until the central unit's first
/// command arrives) and hold nothing, although the central unit itself has no measurement at step 0.
#[test]
fn a_central_unit_over_acoustic_links_commands_through_the_vessel() {
    let r = resolved("\n[links]\nprofile = \"evologics-s2c-im\"\n", 3.0, SchemeKind::MpcCentralized);
    let mut ls = Lockstep::new(&r).unwrap();
    assert!(ls.vessel.is_some());
    run_to_end(&mut ls);
    let failed = ls.units()[0].stats().failed_steps;
    let out = ls.finish().unwrap();
    assert!(failed >= 1, "the central unit has nothing to decide on at step 0");
    assert_eq!(out.stats.held_commands, 0, "the vessel's commands are in effect every step");
}

/// An inbox keeps each sender's newest share: an older one arriving late is dropped, one sent at the
/// same step replaces the kept one.
#[test]
fn an_inbox_keeps_each_senders_newest_share() {
    let (a, b) = (VehicleId::new(2).unwrap(), VehicleId::new(3).unwrap());
    let share = |x: f64| Share { plan: vec![[x, 0.0, 0.0]], ..Share::default() };
    let mut slot = BTreeMap::new();
    file_arrival(&mut slot, a, 5, share(5.0));
    file_arrival(&mut slot, a, 3, share(3.0));
    assert_eq!(slot[&a].0, 5, "the late, older share is dropped");
    file_arrival(&mut slot, b, 1, share(1.0));
    file_arrival(&mut slot, a, 7, share(7.0));
    file_arrival(&mut slot, a, 7, share(7.5));
    assert_eq!((slot[&a].0, slot[&a].1.plan[0][0]), (7, 7.5), "a share of the same step replaces the kept one");
    assert_eq!(slot[&b].0, 1);
}
