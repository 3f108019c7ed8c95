//! What an agent may know (issue: formation control on partially pinned teams): in the distributed schemes
//! an agent with g_i = 0 knows its formation offsets, the mission's u^* (the thesis, after [3.2]: "the
//! desired constant control command u^* is assumed to be available to each agent"; it is every agent's
//! feed-forward u^*/Γ̂ [4.2] and the centre of its input penalty ‖u − u^*‖_R [3.12]) and what it receives,
//! and nothing of the virtual leader's trajectory x^*.
//!
//! The test: two copies of each agent, designed with two different virtual leaders x^*(0) — another
//! position, heading *and velocity* (leader 2 starts away from the cruise velocity of u^*, so its velocity
//! differs from leader 1's at every step of the run) — are fed the same observations (own measurement and
//! the shares received) for 60 steps, through two actuator faults and the redesigns their FDI estimates
//! trigger (an unpinned and a pinned vehicle), and must decide exactly the same, bit for bit, at every step:
//! commands, every field of the share, and the fallback flag. A pinned agent (g_i > 0) sees the leader, so
//! its copies must differ: that half shows the comparison can fail. The u^* half is the other way round:
//! since u^* is every agent's knowledge, copies designed with another u^* must differ for every agent, the
//! unpinned ones included (an agent that ignored u^* would lose its feed-forward).

use auv_agents::controller::{Controller, Decision, MeasuredState, Observation, Received};
use auv_agents::fdi::FaultEstimate;
use auv_agents::scheme::ControlConfig;
use auv_agents::testing::TestTeam;
use auv_agents::{SchemeKind, TeamDesign, Topology};
use auv_plant::{Input, State, VehicleId};
use nalgebra::Vector3;

const DISTRIBUTED: [SchemeKind; 5] = [
    SchemeKind::MpcSemi,
    SchemeKind::MpcDecentralized,
    SchemeKind::GameSemi,
    SchemeKind::GameDecentralized,
    SchemeKind::LqrDistributed,
];

/// Steps of each run (T_s = 0.2 s: 12 s).
const STEPS: u64 = 60;

/// The mission's u^* of both copies (the thesis's [170, 0, 0] N).
const U_STAR: [f64; 3] = [170.0, 0.0, 0.0];

/// An actuator fault: vehicle index, the step from which the plant's effectiveness is Γ, the step its FDI
/// estimate Γ̂ reaches that vehicle's agent (an agent's FDI reports its own vehicle only, as in
/// `lockstep::UnitDriver`), Γ and Γ̂.
struct Fault {
    vehicle: usize,
    at: u64,
    reported: u64,
    gamma: [f64; 3],
    gamma_hat: [f64; 3],
}

/// Two faults on the team of `gains`: 40 % loss of effectiveness on the X axis of the last unpinned vehicle
/// (Γ̂ = 0.6 · 1.07, as chapter 4's scenario 3) and 25 % on the yaw axis of the first pinned one.
fn faults(gains: &[f64]) -> Vec<Fault> {
    let unpinned = gains.iter().rposition(|g| *g == 0.0).expect("an unpinned vehicle");
    let pinned = gains.iter().position(|g| *g > 0.0).expect("a pinned vehicle");
    vec![
        Fault { vehicle: unpinned, at: 15, reported: 20, gamma: [0.6, 1.0, 1.0], gamma_hat: [0.642, 1.0, 1.0] },
        Fault { vehicle: pinned, at: 30, reported: 34, gamma: [1.0, 1.0, 0.75], gamma_hat: [1.0, 1.0, 0.78] },
    ]
}

fn design(
    topology: &Topology,
    gains: &[f64],
    leader: State,
    u_star: Input,
    offset_free: bool,
    observer: bool,
) -> TeamDesign {
    let mut control = ControlConfig::default();
    control.offset_free.enabled = Some(offset_free);
    control.leader_observer.enabled = Some(observer);
    TestTeam::thesis(gains.len())
        .topology(topology.clone())
        .pinning(gains)
        .offsets(|i| Vector3::new(-1.5 * i as f64, 3.0 * i as f64, 0.0))
        .leader(leader, u_star)
        .control(control)
        .build()
}

/// Everything a decision says, bit for bit: `{:?}` of an f64 is its shortest round-trip form, so two
/// decisions print alike exactly when every number has the same bits (−0 and 0 included), and every field
/// of the share (state, plan, Γ̂, error, gain message, leader estimate) and the fallback flag take part.
fn same(a: &Decision, b: &Decision) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

/// Leader 1: at the origin, heading 0, at the cruise velocity of u^* (the leader observer's model assumes
/// a leader at cruise, and the estimates are checked against this one).
fn leader_1(d: &TeamDesign) -> State {
    let v = auv_agents::leader::cruise_velocity(&d.model, &d.u_star).expect("the at-rest model has a cruise");
    State::new(0.0, 0.0, 0.0, v[0], v[1], v[2])
}

/// Leader 2: elsewhere, another heading, and another velocity on every axis (away from the cruise, so it
/// keeps changing over the run).
const LEADER_2: [f64; 6] = [37.0, -12.5, 0.4, 0.45, 0.3, -0.05];

/// What the two copies of each unit did.
struct Run {
    /// Per vehicle: whether its two copies ever decided differently.
    differ: Vec<bool>,
    /// Per vehicle, the largest pose error of the leader estimate it shared in the last step against
    /// leader 1 (None: it shared none).
    pose_error: Vec<Option<f64>>,
    /// Per vehicle: whether a share it sent carried a Γ̂ (the redesign reached its neighbours' data).
    shared_gamma: Vec<bool>,
}

/// Runs copies A (design `da`, which also drives the vehicles) and B (design `db`) of every unit on the
/// same observations for `steps` steps, with the faults of `faults(gains)` in the plant and their
/// estimates delivered to both copies of the faulty vehicle's agent.
fn differs(kind: SchemeKind, da: &TeamDesign, db: &TeamDesign, steps: u64) -> Run {
    let gains = da.graph.leader_gains().to_vec();
    let mut a: Vec<Box<dyn Controller>> = kind.build(da).unwrap();
    let mut b: Vec<Box<dyn Controller>> = kind.build(db).unwrap();
    let n = gains.len();
    let ids = da.graph.ids().to_vec();
    let faults = faults(&gains);
    let mut leader = auv_agents::VirtualLeader::new(da.model.clone(), da.leader_initial, da.u_star);
    let mut x: Vec<State> = (0..n)
        .map(|i| da.formation.desired(i, &leader.at(0)) + State::new(0.4, -0.3 * i as f64, 0.1, 0.0, 0.05, 0.0))
        .collect();
    let mut shares: Vec<Option<Received>> = vec![None; n];
    let mut run = Run { differ: vec![false; n], pose_error: vec![None; n], shared_gamma: vec![false; n] };
    for k in 0..steps {
        for f in faults.iter().filter(|f| f.reported == k) {
            let est = FaultEstimate {
                vehicle: ids[f.vehicle],
                gamma_hat: f.gamma_hat,
                delay: Some(0.2 * (f.reported - f.at) as f64),
            };
            a[f.vehicle].on_fault_estimate(&est).unwrap();
            b[f.vehicle].on_fault_estimate(&est).unwrap();
        }
        let mut next = vec![None; n];
        let mut u = vec![Input::zeros(); n];
        for i in 0..n {
            let meas = [MeasuredState { vehicle: ids[i], age: 0, state: x[i] }];
            let received: Vec<Received> =
                da.graph.neighbours(i).into_iter().filter_map(|j| shares[j].clone()).collect();
            let obs = Observation { step: k, measurements: &meas, received: &received };
            let (ra, rb) = (a[i].step(&obs).unwrap(), b[i].step(&obs).unwrap());
            run.differ[i] |= !same(&ra, &rb);
            u[i] = ra.commands[0].1;
            let truth = leader.at(k);
            run.pose_error[i] = ra
                .share
                .as_ref()
                .and_then(|s| s.leader)
                .map(|l| (0..3).map(|r| (l.pose[r] - truth[r]).abs()).fold(0.0, f64::max));
            run.shared_gamma[i] |= ra.share.as_ref().is_some_and(|s| s.gamma_hat.is_some_and(|g| g != [1.0; 3]));
            next[i] = ra.share.map(|share| Received { from: ids[i], age: 1, share });
        }
        shares = next;
        for i in 0..n {
            let mut gamma = Input::new(1.0, 1.0, 1.0);
            for f in faults.iter().filter(|f| f.vehicle == i && k >= f.at) {
                gamma = Input::from(f.gamma);
            }
            x[i] = da.model.a * x[i] + da.model.b * (u[i].component_mul(&gamma) + Input::new(4.0, 4.0, 0.0));
        }
    }
    run
}

/// Runs `kind` on the team twice with designs that differ only in the leader (leader 1 drives the plant).
fn two_leaders(
    kind: SchemeKind,
    topology: &Topology,
    gains: &[f64],
    offset_free: bool,
    observer: bool,
    steps: u64,
) -> Run {
    let u_star = Input::from(U_STAR);
    let probe = design(topology, gains, State::zeros(), u_star, offset_free, observer);
    let da = design(topology, gains, leader_1(&probe), u_star, offset_free, observer);
    let db = design(topology, gains, State::from(LEADER_2), u_star, offset_free, observer);
    differs(kind, &da, &db, steps)
}

fn teams() -> [(Topology, Vec<f64>); 3] {
    [
        (Topology::Ring, vec![1.0, 0.0, 0.0, 0.0, 0.0]),
        (
            Topology::Edges((1..6).map(|i| [VehicleId::new(i).unwrap(), VehicleId::new(i + 1).unwrap()]).collect()),
            vec![0.0, 0.0, 2.0, 0.0, 0.0, 0.0],
        ),
        (Topology::Complete, vec![0.0, 0.5, 0.0, 1.0]),
    ]
}

#[test]
fn unpinned_agents_decide_without_the_leader_trajectory() {
    for kind in DISTRIBUTED {
        for (topology, gains) in &teams() {
            // Offset-free tracking on the first team only (it adds nothing the leader could leak through).
            for offset_free in [false, true].into_iter().take(if gains.len() == 5 { 2 } else { 1 }) {
                let run = two_leaders(kind, topology, gains, offset_free, false, STEPS);
                for (i, g) in gains.iter().enumerate() {
                    if *g == 0.0 {
                        assert!(!run.differ[i], "{kind} ({topology:?}, g = {gains:?}): unpinned agent {i} used x^*");
                    } else {
                        assert!(
                            run.differ[i],
                            "{kind} ({topology:?}, g = {gains:?}): pinned agent {i} ignored the leader"
                        );
                    }
                }
                // The redesigns happened and reached the data: the agents that share Γ̂ (the MPC schemes
                // and the semi-decentralized game) shared the faulty vehicles' estimates.
                if matches!(kind, SchemeKind::MpcSemi | SchemeKind::GameSemi) {
                    for f in faults(gains) {
                        assert!(run.shared_gamma[f.vehicle], "{kind}: vehicle {} never shared its Γ̂", f.vehicle);
                    }
                }
            }
        }
    }
}

/// With the leader observer on, an unpinned agent knows x^* only from what it receives: its copies still
/// decide alike (they receive the same estimates), and after the team's diameter in steps every agent next
/// to an unpinned one shares the leader's pose itself. With the observer off nobody shares an estimate.
#[test]
fn the_leader_observer_passes_x_star_only_through_the_shares() {
    for kind in DISTRIBUTED {
        for (topology, gains) in &teams() {
            let run = two_leaders(kind, topology, gains, true, true, STEPS);
            for (i, g) in gains.iter().enumerate() {
                if *g == 0.0 {
                    assert!(
                        !run.differ[i],
                        "{kind} ({topology:?}, g = {gains:?}): unpinned agent {i} used x^* with the observer"
                    );
                    let e =
                        run.pose_error[i].unwrap_or_else(|| panic!("{kind}: unpinned agent {i} shares no estimate"));
                    assert!(e < 1e-9, "{kind} ({topology:?}): agent {i}'s estimate is {e} m off x^*");
                } else {
                    assert!(run.differ[i], "{kind} ({topology:?}, g = {gains:?}): pinned agent {i} ignored the leader");
                }
            }
            let off = two_leaders(kind, topology, gains, true, false, 3);
            assert!(off.pose_error.iter().all(Option::is_none), "{kind}: an estimate was shared with the observer off");
        }
    }
}

/// u^* is every agent's knowledge (the thesis, after [3.2]), not the leader's secret: copies designed with
/// the same leader and another u^* (150 N instead of 170 N of surge) differ for every agent, unpinned ones
/// included. An agent that dropped u^* (no feed-forward u^*/Γ̂, an input penalty centred elsewhere) fails
/// here; so would a comparison that could not see a change of u^* at all.
#[test]
fn every_agent_uses_the_missions_u_star() {
    for kind in DISTRIBUTED {
        for (topology, gains) in &teams() {
            let probe = design(topology, gains, State::zeros(), Input::from(U_STAR), false, false);
            let l1 = leader_1(&probe);
            let da = design(topology, gains, l1, Input::from(U_STAR), false, false);
            let db = design(topology, gains, l1, Input::new(150.0, 0.0, 0.0), false, false);
            let run = differs(kind, &da, &db, 5);
            for i in 0..gains.len() {
                assert!(
                    run.differ[i],
                    "{kind} ({topology:?}, g = {gains:?}): agent {i} decided alike under another u^*"
                );
            }
        }
    }
}
