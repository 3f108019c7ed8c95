//! What an agent may know (issue: formation control on partially pinned teams): in the distributed schemes
//! an agent with g_i = 0 knows its formation offsets and what it receives, and nothing of the virtual
//! leader's trajectory x^*. The one-step test: two copies of each agent, designed with two different x^*
//! (another start position and heading of the leader), are fed the same observations — own measurement
//! and the shares received — and must decide exactly the same, bit for bit, at every step. A pinned agent
//! (g_i > 0) sees the leader, so its copies must differ: that half shows the test can fail.

use auv_agents::controller::{Controller, Decision, MeasuredState, Observation, Received};
use auv_agents::scheme::ControlConfig;
use auv_agents::{Formation, FormationGraph, SchemeKind, TeamDesign, Topology};
use auv_plant::{Input, OperatingPoint, State, VehicleId, VehicleParams, zoh};
use nalgebra::Vector3;

const DISTRIBUTED: [SchemeKind; 5] = [
    SchemeKind::MpcSemi,
    SchemeKind::MpcDecentralized,
    SchemeKind::GameSemi,
    SchemeKind::GameDecentralized,
    SchemeKind::LqrDistributed,
];

fn design(topology: &Topology, gains: &[f64], leader: State, offset_free: bool, observer: bool) -> TeamDesign {
    let n = gains.len();
    let ids: Vec<VehicleId> = (1..=n as i64).map(|i| VehicleId::new(i).unwrap()).collect();
    let mut control = ControlConfig::default();
    control.offset_free.enabled = Some(offset_free);
    control.leader_observer.enabled = Some(observer);
    TeamDesign {
        graph: FormationGraph::new(&ids, topology, gains).unwrap(),
        formation: Formation::from_offsets(
            (0..n).map(|i| Vector3::new(-1.5 * i as f64, 3.0 * i as f64, 0.0)).collect(),
        ),
        model: zoh(&VehicleParams::default(), &OperatingPoint::default(), 0.2),
        leader_initial: leader,
        u_star: Input::new(170.0, 0.0, 0.0),
        vehicle: VehicleParams::default(),
        control,
        leader_estimated: Vec::new(),
    }
}

fn same(a: &Decision, b: &Decision) -> bool {
    let bits = |d: &Decision| {
        let mut v: Vec<u64> = d.commands.iter().flat_map(|(_, u)| u.iter().map(|x| x.to_bits())).collect();
        if let Some(s) = &d.share {
            v.extend(s.state.iter().flatten().map(|x| x.to_bits()));
            v.extend(s.plan.iter().flatten().map(|x| x.to_bits()));
            v.extend(s.error.iter().flatten().map(|x| x.to_bits()));
            v.extend(s.leader.iter().flat_map(|l| l.pose).map(|x| x.to_bits()));
            v.extend(s.leader.iter().map(|l| u64::from(l.hops)));
        }
        v
    };
    bits(a) == bits(b) && a.fallback == b.fallback
}

/// Runs copies A (leader 1, which also drives the vehicles) and B (leader 2) of every unit on the same
/// observations for `steps` steps; returns, per vehicle, whether its two copies ever decided differently, and
/// per vehicle the largest error of the leader pose it shared in the last step against leader 1 (None: it
/// shared none).
fn differs(
    kind: SchemeKind,
    topology: &Topology,
    gains: &[f64],
    offset_free: bool,
    observer: bool,
    steps: u64,
) -> (Vec<bool>, Vec<Option<f64>>) {
    let l1 = State::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
    let l2 = State::new(37.0, -12.5, 0.4, 1.0, 0.0, 0.0);
    let da = design(topology, gains, l1, offset_free, observer);
    let db = design(topology, gains, l2, offset_free, observer);
    let mut a: Vec<Box<dyn Controller>> = kind.build(&da).unwrap();
    let mut b: Vec<Box<dyn Controller>> = kind.build(&db).unwrap();
    let n = gains.len();
    let ids = da.graph.ids().to_vec();
    let mut leader = auv_agents::VirtualLeader::new(da.model.clone(), l1, da.u_star);
    let mut x: Vec<State> = (0..n)
        .map(|i| da.formation.desired(i, &leader.at(0)) + State::new(0.4, -0.3 * i as f64, 0.1, 0.0, 0.05, 0.0))
        .collect();
    let mut shares: Vec<Option<Received>> = vec![None; n];
    let mut differ = vec![false; n];
    let mut pose_error = vec![None; n];
    for k in 0..steps {
        let mut next = vec![None; n];
        let mut u = vec![Input::zeros(); n];
        for i in 0..n {
            let meas = [MeasuredState { vehicle: ids[i], age: 0, state: x[i] }];
            let received: Vec<Received> =
                da.graph.neighbours(i).into_iter().filter_map(|j| shares[j].clone()).collect();
            let obs = Observation { step: k, measurements: &meas, received: &received };
            let (ra, rb) = (a[i].step(&obs).unwrap(), b[i].step(&obs).unwrap());
            differ[i] |= !same(&ra, &rb);
            u[i] = ra.commands[0].1;
            let truth = leader.at(k);
            pose_error[i] = ra
                .share
                .as_ref()
                .and_then(|s| s.leader)
                .map(|l| (0..3).map(|r| (l.pose[r] - truth[r]).abs()).fold(0.0, f64::max));
            next[i] = ra.share.map(|share| Received { from: ids[i], age: 1, share });
        }
        shares = next;
        for i in 0..n {
            x[i] = da.model.a * x[i] + da.model.b * (u[i] + Input::new(4.0, 4.0, 0.0));
        }
    }
    (differ, pose_error)
}

#[test]
fn unpinned_agents_decide_without_the_leader_trajectory() {
    let cases: [(Topology, Vec<f64>); 3] = [
        (Topology::Ring, vec![1.0, 0.0, 0.0, 0.0, 0.0]),
        (
            Topology::Edges((1..6).map(|i| [VehicleId::new(i).unwrap(), VehicleId::new(i + 1).unwrap()]).collect()),
            vec![0.0, 0.0, 2.0, 0.0, 0.0, 0.0],
        ),
        (Topology::Complete, vec![0.0, 0.5, 0.0, 1.0]),
    ];
    for kind in DISTRIBUTED {
        for (topology, gains) in &cases {
            // Offset-free tracking on the first team only (it adds nothing the leader could leak through).
            for offset_free in [false, true].into_iter().take(if gains.len() == 5 { 2 } else { 1 }) {
                let (differ, _) = differs(kind, topology, gains, offset_free, false, 8);
                for (i, g) in gains.iter().enumerate() {
                    if *g == 0.0 {
                        assert!(!differ[i], "{kind} ({topology:?}, g = {gains:?}): unpinned agent {i} used x^*");
                    } else {
                        assert!(differ[i], "{kind} ({topology:?}, g = {gains:?}): pinned agent {i} ignored the leader");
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
    let line = Topology::Edges((1..6).map(|i| [VehicleId::new(i).unwrap(), VehicleId::new(i + 1).unwrap()]).collect());
    let cases: [(Topology, Vec<f64>); 3] = [
        (Topology::Ring, vec![1.0, 0.0, 0.0, 0.0, 0.0]),
        (line, vec![0.0, 0.0, 2.0, 0.0, 0.0, 0.0]),
        (Topology::Complete, vec![0.0, 0.5, 0.0, 1.0]),
    ];
    for kind in DISTRIBUTED {
        for (topology, gains) in &cases {
            let (differ, pose_error) = differs(kind, topology, gains, true, true, 8);
            for (i, g) in gains.iter().enumerate() {
                if *g == 0.0 {
                    assert!(
                        !differ[i],
                        "{kind} ({topology:?}, g = {gains:?}): unpinned agent {i} used x^* with the observer"
                    );
                    let e = pose_error[i].unwrap_or_else(|| panic!("{kind}: unpinned agent {i} shares no estimate"));
                    assert!(e < 1e-9, "{kind} ({topology:?}): agent {i}'s estimate is {e} m off x^*");
                } else {
                    assert!(differ[i], "{kind} ({topology:?}, g = {gains:?}): pinned agent {i} ignored the leader");
                }
            }
            let (_, off) = differs(kind, topology, gains, true, false, 3);
            assert!(off.iter().all(Option::is_none), "{kind}: an estimate was shared with the observer off");
        }
    }
}
