//! The EvoLogics driver against the loopback simulator: frames exchanged between two or three drivers, and
//! each link fault (garbled reply, reply timeout, dropped connection) reported, recovered from and counted so
//! that no frame is lost silently. Waits are bounded by a generous patience, never asserted on.

use std::time::{Duration, Instant};

use auv_modem::evologics::sim::{Fault, Sim, SimConfig};
use auv_modem::evologics::{DriverConfig, DriverError, Endpoint, EvoLogicsModem};
use auv_modem::{BROADCAST, FailReason, FrameId, LinkFault, Modem, ModemError, ModemEvent, Received};
use tokio::runtime::{Builder, Runtime};

/// Longest wait for anything (a loaded 2-core machine); reaching it fails the test.
const PATIENCE: Duration = Duration::from_secs(30);

fn runtime() -> Runtime {
    match Builder::new_multi_thread().worker_threads(2).enable_all().build() {
        Ok(rt) => rt,
        Err(e) => panic!("tokio runtime: {e}"),
    }
}

/// Short backoffs so that reconnections are quick; the reply timeout stays long enough never to fire by
/// accident.
fn config(endpoint: Endpoint) -> DriverConfig {
    let mut c = DriverConfig::new(endpoint);
    c.backoff_initial = Duration::from_millis(50);
    c.backoff_max = Duration::from_millis(400);
    c.busy_retry = Duration::from_millis(50);
    c.report_timeout = Duration::from_secs(20);
    c
}

/// A driver and everything it reported.
struct Node {
    modem: EvoLogicsModem,
    events: Vec<ModemEvent>,
}

impl Node {
    fn new(modem: EvoLogicsModem) -> Self {
        Node { modem, events: Vec::new() }
    }

    fn received(&self) -> Vec<&Received> {
        self.events
            .iter()
            .filter_map(|e| match e {
                ModemEvent::Received(r) => Some(r),
                _ => None,
            })
            .collect()
    }

    fn count(&self, pred: impl Fn(&ModemEvent) -> bool) -> usize {
        self.events.iter().filter(|e| pred(e)).count()
    }

    fn connected(&self) -> usize {
        self.count(|e| matches!(e, ModemEvent::Connected { .. }))
    }

    fn disconnects(&self) -> Vec<&LinkFault> {
        self.events
            .iter()
            .filter_map(|e| match e {
                ModemEvent::Disconnected { fault, .. } => Some(fault),
                _ => None,
            })
            .collect()
    }

    /// The terminal events of this frame.
    fn outcomes(&self, id: FrameId) -> Vec<&ModemEvent> {
        self.events.iter().filter(|e| e.terminal() == Some(id)).collect()
    }

    fn settled(&self, id: FrameId) -> bool {
        !self.outcomes(id).is_empty()
    }
}

struct Clock(Instant);

impl Clock {
    fn now(&self) -> f64 {
        self.0.elapsed().as_secs_f64()
    }
}

/// Polls every node until `done` holds; fails the test after [`PATIENCE`].
fn run_until(clock: &Clock, nodes: &mut [&mut Node], what: &str, done: impl Fn(&[&mut Node]) -> bool) {
    let deadline = Instant::now() + PATIENCE;
    loop {
        let t = clock.now();
        for n in nodes.iter_mut() {
            let evs = n.modem.poll(t);
            for e in &evs {
                assert!(e.at() <= t + 1e-9, "event after now ({t}): {e:?}");
            }
            n.events.extend(evs);
        }
        if done(nodes) {
            return;
        }
        if Instant::now() > deadline {
            let logs: Vec<_> = nodes.iter().map(|n| (n.modem.address(), &n.events)).collect();
            panic!("gave up waiting for {what}; events: {logs:#?}");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Polls for a further quiet period, so that duplicates or stray events would show.
fn settle(clock: &Clock, nodes: &mut [&mut Node], period: Duration) {
    let until = Instant::now() + period;
    run_until(clock, nodes, "a quiet period", |_| Instant::now() >= until);
}

fn connect(rt: &Runtime, cfg: DriverConfig) -> Node {
    match EvoLogicsModem::connect_blocking(cfg, rt.handle()) {
        Ok(m) => Node::new(m),
        Err(e) => panic!("connect: {e}"),
    }
}

fn start_sim(rt: &Runtime, cfg: SimConfig) -> Sim {
    match rt.block_on(Sim::start(cfg)) {
        Ok(sim) => sim,
        Err(e) => panic!("simulator: {e}"),
    }
}

fn own_endpoint(sim: &Sim, address: u8) -> Endpoint {
    match sim.endpoint_for(address) {
        Some(e) => e,
        None => panic!("address {address} is not configured"),
    }
}

fn send(clock: &Clock, node: &mut Node, dst: u16, payload: &[u8]) -> FrameId {
    match node.modem.send(clock.now(), dst, payload) {
        Ok(id) => id,
        Err(e) => panic!("send: {e}"),
    }
}

/// Every event's time is at or after the previous one's.
fn assert_times_monotone(node: &Node) {
    for w in node.events.windows(2) {
        assert!(w[0].at() <= w[1].at(), "times go back: {:?} then {:?}", w[0], w[1]);
    }
}

#[test]
fn three_drivers_exchange_broadcast_and_unicast_with_acks() {
    let rt = runtime();
    let sim = start_sim(&rt, SimConfig::default());
    let clock = Clock(Instant::now());
    // The shared listener hands out addresses in connection order.
    let mut a = connect(&rt, config(sim.endpoint()));
    let mut b = connect(&rt, config(sim.endpoint()));
    let mut c = connect(&rt, config(sim.endpoint()));
    assert_eq!([a.modem.address(), b.modem.address(), c.modem.address()], [1, 2, 3]);
    assert_eq!(a.modem.max_payload(), 64);

    // Refused at once, nothing queued.
    assert_eq!(a.modem.send(0.0, 2, &[0; 65]), Err(ModemError::PayloadTooLarge { len: 65, max: 64 }));
    assert_eq!(a.modem.send(0.0, 2, &[]), Err(ModemError::EmptyPayload));
    assert_eq!(a.modem.send(0.0, 256, b"x"), Err(ModemError::InvalidAddress { dst: 256, max: 255 }));
    assert!(matches!(a.modem.send(f64::NAN, 2, b"x"), Err(ModemError::InvalidTime(_))));
    assert_eq!(a.modem.pending(), 0);

    let hello: &[u8] = b"hello, all\r\nOK\r\n";
    let bcast = send(&clock, &mut a, BROADCAST, hello);
    let ab = send(&clock, &mut a, 2, b"a,b");
    let bc = send(&clock, &mut b, 3, b"b\nc");
    let ca = send(&clock, &mut c, 1, &[0, 255, b'\r']);
    assert_eq!((a.modem.pending(), b.modem.pending(), c.modem.pending()), (2, 1, 1));
    run_until(&clock, &mut [&mut a, &mut b, &mut c], "all frames settled and received", |n| {
        n[0].settled(bcast)
            && n[0].settled(ab)
            && n[1].settled(bc)
            && n[2].settled(ca)
            && n[0].received().len() == 1
            && n[1].received().len() == 2
            && n[2].received().len() == 2
    });
    settle(&clock, &mut [&mut a, &mut b, &mut c], Duration::from_millis(300));

    assert!(matches!(a.outcomes(bcast)[..], [ModemEvent::Sent { .. }]), "{:?}", a.outcomes(bcast));
    assert!(matches!(a.outcomes(ab)[..], [ModemEvent::Delivered { .. }]), "{:?}", a.outcomes(ab));
    assert!(matches!(b.outcomes(bc)[..], [ModemEvent::Delivered { .. }]), "{:?}", b.outcomes(bc));
    assert!(matches!(c.outcomes(ca)[..], [ModemEvent::Delivered { .. }]), "{:?}", c.outcomes(ca));

    // Each frame arrived exactly once, byte for byte, with its addresses and metadata.
    let rx_b: Vec<(u16, u16, &[u8])> = b.received().iter().map(|r| (r.src, r.dst, &r.payload[..])).collect();
    assert!(rx_b.contains(&(1, BROADCAST, hello)) && rx_b.contains(&(1, 2, &b"a,b"[..])), "{rx_b:?}");
    let rx_c: Vec<(u16, u16, &[u8])> = c.received().iter().map(|r| (r.src, r.dst, &r.payload[..])).collect();
    assert!(rx_c.contains(&(1, BROADCAST, hello)) && rx_c.contains(&(2, 3, &b"b\nc"[..])), "{rx_c:?}");
    let rx_a: Vec<(u16, u16, &[u8])> = a.received().iter().map(|r| (r.src, r.dst, &r.payload[..])).collect();
    assert_eq!(rx_a, vec![(3, 1, &[0, 255, b'\r'][..])]);
    let meta = &a.received()[0].meta;
    assert_eq!((meta.rssi_db, meta.integrity, meta.ack_requested), (Some(-50.0), Some(180.0), Some(true)));
    assert!(meta.duration_s.is_some_and(|d| d > 0.0) && meta.relative_velocity_mps == Some(0.0));
    assert_eq!(b.received().iter().find(|r| r.dst == BROADCAST).and_then(|r| r.meta.ack_requested), Some(false));

    for n in [&a, &b, &c] {
        assert_eq!(n.modem.pending(), 0);
        assert_eq!(n.connected(), 1);
        assert!(n.disconnects().is_empty(), "{:?}", n.disconnects());
        assert_eq!(n.count(|e| matches!(e, ModemEvent::Anomaly { .. })), 0, "{:?}", n.events);
        assert_times_monotone(n);
    }
    // The interleaved notifications were skipped, and counted.
    let sa = a.modem.stats();
    assert_eq!(sa.skipped_by_keyword.get("SENDSTART"), Some(&2));
    assert_eq!(sa.skipped_by_keyword.get("SENDEND"), Some(&2));
    assert_eq!(sa.skipped_by_keyword.get("RECVSTART"), Some(&1));
    assert_eq!(sa.skipped_by_keyword.get("RECVEND"), Some(&1));
    assert_eq!(sa.skipped, 6);
    assert_eq!(sa.commands, 3, "AT?AL and two AT*SENDIM");
    let s = sim.stats();
    assert_eq!((s.sends, s.deliveries, s.delivered_reports, s.failed_reports), (4, 5, 3, 0));
}

/// Two drivers on their own listeners (so that a reconnection keeps the address), the first with `cfg`.
fn pair(rt: &Runtime, sim: &Sim, tweak: impl Fn(&mut DriverConfig)) -> (Node, Node) {
    let mut cfg = config(own_endpoint(sim, 1));
    tweak(&mut cfg);
    let a = connect(rt, cfg);
    // The async constructor, from the runtime.
    let b = match rt.block_on(EvoLogicsModem::connect(config(own_endpoint(sim, 2)))) {
        Ok(m) => Node::new(m),
        Err(e) => panic!("connect: {e}"),
    };
    assert_eq!((a.modem.address(), b.modem.address()), (1, 2));
    (a, b)
}

/// Injects `fault` into modem 1, sends one frame 1 → 2 and checks: one `Disconnected` matching `expect`, a
/// reconnection, the frame delivered exactly once.
fn fault_then_delivered_once(fault: Fault, tweak: impl Fn(&mut DriverConfig), expect: impl Fn(&LinkFault) -> bool) {
    let rt = runtime();
    let sim = start_sim(&rt, SimConfig::default());
    let clock = Clock(Instant::now());
    let (mut a, mut b) = pair(&rt, &sim, tweak);
    sim.inject(1, fault);
    let id = send(&clock, &mut a, 2, b"survives,\r\nfaults");
    run_until(&clock, &mut [&mut a, &mut b], "the frame settled after a reconnection", |n| {
        n[0].settled(id) && n[0].connected() == 2
    });
    settle(&clock, &mut [&mut a, &mut b], Duration::from_millis(300));

    let faults = a.disconnects();
    assert_eq!(faults.len(), 1, "{:?}", a.events);
    assert!(expect(faults[0]), "unexpected fault: {:?}", faults[0]);
    assert_eq!(a.connected(), 2, "first connection and one reconnection");
    assert!(matches!(a.outcomes(id)[..], [ModemEvent::Delivered { .. }]), "{:?}", a.outcomes(id));
    let got: Vec<&[u8]> = b.received().iter().map(|r| &r.payload[..]).collect();
    assert_eq!(got, vec![&b"survives,\r\nfaults"[..]], "delivered exactly once");
    assert_eq!((a.modem.pending(), b.modem.pending()), (0, 0));
    assert_eq!(sim.faults_left(1), 0);
    assert_eq!(sim.stats().sends, 1, "the faulty attempt was not executed, the second was");
    let st = a.modem.stats();
    assert_eq!((st.connects, st.session_faults), (2, 1));
    assert_times_monotone(&a);
}

#[test]
fn a_garbled_reply_is_reported_reconnected_and_the_frame_delivered_once() {
    fault_then_delivered_once(
        Fault::GarbleNextReply,
        |_| {},
        |f| matches!(f, LinkFault::Garbled { line, detail } if line.contains("\\x15\\xfeOK") && detail.contains("0x15")),
    );
}

#[test]
fn a_reply_timeout_is_reported_reconnected_and_the_frame_delivered_once() {
    fault_then_delivered_once(
        Fault::SilentNextReply,
        |c| c.reply_timeout = Duration::from_millis(1500),
        |f| matches!(f, LinkFault::ReplyTimeout { command, waited_s } if command.starts_with("AT*SENDIM,17,2,ack") && *waited_s == 1.5),
    );
}

#[test]
fn a_dropped_connection_is_reported_reconnected_and_the_frame_delivered_once() {
    fault_then_delivered_once(
        Fault::DropConnection { after: 0 },
        |_| {},
        |f| matches!(f, LinkFault::Closed { detail } if detail.contains("closed")),
    );
}

#[test]
fn an_idle_connection_drop_is_reported_and_recovered() {
    let rt = runtime();
    let sim = start_sim(&rt, SimConfig::default());
    let clock = Clock(Instant::now());
    let (mut a, mut b) = pair(&rt, &sim, |_| {});
    assert!(sim.disconnect(1));
    run_until(&clock, &mut [&mut a, &mut b], "a reconnection", |n| n[0].connected() == 2);
    assert!(matches!(a.disconnects()[..], [LinkFault::Closed { .. }]), "{:?}", a.events);
    assert_eq!(a.modem.address(), 1);
    let id = send(&clock, &mut a, 2, b"after");
    run_until(&clock, &mut [&mut a, &mut b], "delivery", |n| n[0].settled(id) && n[1].received().len() == 1);
    assert!(matches!(a.outcomes(id)[..], [ModemEvent::Delivered { .. }]));
    assert_eq!(sim.stats().drops, 1);
}

#[test]
fn a_frame_that_keeps_failing_gives_up_with_the_reason_and_the_next_one_goes_through() {
    let rt = runtime();
    let sim = start_sim(&rt, SimConfig::default());
    let clock = Clock(Instant::now());
    let (mut a, mut b) = pair(&rt, &sim, |c| c.max_attempts = 2);
    sim.inject(1, Fault::GarbleNextReply);
    sim.inject(1, Fault::DropConnection { after: 1 }); // AT?AL of the reconnection answered, then the drop.
    let doomed = send(&clock, &mut a, 2, b"doomed");
    let next = send(&clock, &mut a, 2, b"next");
    run_until(&clock, &mut [&mut a, &mut b], "both frames settled", |n| n[0].settled(doomed) && n[0].settled(next));
    settle(&clock, &mut [&mut a, &mut b], Duration::from_millis(300));

    match &a.outcomes(doomed)[..] {
        [ModemEvent::Failed { reason: FailReason::GaveUp { attempts: 2, last: LinkFault::Closed { .. } }, .. }] => {}
        other => panic!("expected the doomed frame to give up after 2 attempts, got {other:?}"),
    }
    assert!(matches!(a.outcomes(next)[..], [ModemEvent::Delivered { .. }]), "{:?}", a.outcomes(next));
    let got: Vec<&[u8]> = b.received().iter().map(|r| &r.payload[..]).collect();
    assert_eq!(got, vec![&b"next"[..]]);
    assert!(matches!(a.disconnects()[..], [LinkFault::Garbled { .. }, LinkFault::Closed { .. }]), "{:?}", a.events);
    assert_eq!(a.connected(), 3);
    assert_eq!(a.modem.pending(), 0);
}

#[test]
fn busy_replies_are_retried_and_refusals_fail_with_the_modems_words() {
    let rt = runtime();
    let sim = start_sim(&rt, SimConfig::default());
    let clock = Clock(Instant::now());
    let (mut a, mut b) = pair(&rt, &sim, |_| {});
    sim.inject(1, Fault::BusyNextSend);
    sim.inject(1, Fault::BusyNextSend);
    let busy = send(&clock, &mut a, 2, b"patient");
    run_until(&clock, &mut [&mut a, &mut b], "the frame settled", |n| n[0].settled(busy));
    sim.inject(1, Fault::RejectNextSend("BUFFER FULL".into()));
    let refused = send(&clock, &mut a, 2, b"refused");
    run_until(&clock, &mut [&mut a, &mut b], "the refusal", |n| n[0].settled(refused));
    settle(&clock, &mut [&mut a, &mut b], Duration::from_millis(200));
    assert!(matches!(a.outcomes(busy)[..], [ModemEvent::Delivered { .. }]), "{:?}", a.outcomes(busy));
    match &a.outcomes(refused)[..] {
        [ModemEvent::Failed { reason: FailReason::Rejected { reply }, .. }] => assert_eq!(reply, "ERROR BUFFER FULL"),
        other => panic!("expected a refusal, got {other:?}"),
    }
    assert_eq!(b.received().len(), 1);
    assert_eq!(a.modem.stats().busy_replies, 2);
    assert!(a.disconnects().is_empty(), "busy and error replies keep the connection");
    assert_eq!(a.modem.pending(), 0);
}

#[test]
fn a_lost_delivery_report_fails_after_the_report_timeout() {
    let rt = runtime();
    let sim = start_sim(&rt, SimConfig::default());
    let clock = Clock(Instant::now());
    let (mut a, mut b) = pair(&rt, &sim, |c| c.report_timeout = Duration::from_millis(1500));
    sim.inject(1, Fault::LoseNextReport);
    let unknown = send(&clock, &mut a, 2, b"no report");
    let next = send(&clock, &mut a, 2, b"reported");
    run_until(&clock, &mut [&mut a, &mut b], "both frames settled", |n| n[0].settled(unknown) && n[0].settled(next));
    match &a.outcomes(unknown)[..] {
        [ModemEvent::Failed { reason: FailReason::ReportTimeout { waited_s }, .. }] => assert_eq!(*waited_s, 1.5),
        other => panic!("expected a report timeout, got {other:?}"),
    }
    assert!(matches!(a.outcomes(next)[..], [ModemEvent::Delivered { .. }]), "{:?}", a.outcomes(next));
    assert_eq!(b.received().len(), 2, "the frame itself did arrive");
    assert_eq!(sim.stats().lost_reports, 1);
}

/// Sends `n` acknowledged frames 1 → 2 over a lossy simulator and returns, per frame, whether it was
/// delivered, checking that the counts add up on every side.
fn lossy_run(n: usize, seed: u64) -> Vec<bool> {
    let rt = runtime();
    let cfg = SimConfig { drop_fraction: 0.4, seed, notifications: false, ..SimConfig::default() };
    let sim = start_sim(&rt, cfg);
    let clock = Clock(Instant::now());
    let (mut a, mut b) = pair(&rt, &sim, |_| {});
    let ids: Vec<FrameId> = (0..n).map(|i| send(&clock, &mut a, 2, format!("frame {i}").as_bytes())).collect();
    run_until(&clock, &mut [&mut a, &mut b], "every frame settled", |nodes| ids.iter().all(|&id| nodes[0].settled(id)));
    settle(&clock, &mut [&mut a, &mut b], Duration::from_millis(200));
    let outcomes: Vec<bool> = ids
        .iter()
        .map(|&id| match &a.outcomes(id)[..] {
            [ModemEvent::Delivered { .. }] => true,
            [ModemEvent::Failed { reason: FailReason::NotAcknowledged, .. }] => false,
            other => panic!("{id}: expected delivered or not acknowledged, got {other:?}"),
        })
        .collect();
    let delivered = outcomes.iter().filter(|&&d| d).count();
    let s = sim.stats();
    assert_eq!(b.received().len(), delivered, "every acknowledged frame arrived, and only those");
    assert_eq!((s.deliveries as usize, s.dropped as usize), (delivered, n - delivered));
    assert_eq!((s.delivered_reports as usize, s.failed_reports as usize), (delivered, n - delivered));
    assert_eq!(a.modem.pending(), 0);
    outcomes
}

#[test]
fn lossy_deliveries_are_each_accounted_for_and_deterministic() {
    let first = lossy_run(12, 42);
    let delivered = first.iter().filter(|&&d| d).count();
    assert!(delivered > 0 && delivered < 12, "40 % loss should both deliver and drop some: {first:?}");
    assert_eq!(lossy_run(12, 42), first, "the same seed drops the same frames");
}

#[test]
fn the_first_connection_failure_is_a_clear_error() {
    let rt = runtime();
    // A port nothing listens on: bind one, then free it.
    let port = match std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()) {
        Ok(a) => a.port(),
        Err(e) => panic!("bind: {e}"),
    };
    let cfg = config(Endpoint::new("127.0.0.1", port));
    match EvoLogicsModem::connect_blocking(cfg.clone(), rt.handle()) {
        Err(e @ DriverError::Connect { fault: LinkFault::ConnectFailed { .. }, .. }) => {
            let msg = e.to_string();
            // The operating system's words, not a timeout.
            assert!(msg.to_lowercase().contains("refused"), "{msg}");
            assert!(msg.contains(&format!("evologics://127.0.0.1:{port}")) && msg.contains("check the URL"), "{msg}");
        }
        Err(e) => panic!("expected a connection failure, got {e}"),
        Ok(_) => panic!("connected to a closed port"),
    }
    let inside = rt.block_on(async { EvoLogicsModem::connect_blocking(cfg, &tokio::runtime::Handle::current()) });
    assert!(matches!(inside, Err(DriverError::InsideRuntime)));
}

#[test]
fn frames_still_pending_when_the_runtime_stops_fail_rather_than_vanish() {
    let sim_rt = runtime();
    let sim = start_sim(&sim_rt, SimConfig::default());
    let driver_rt = runtime();
    let clock = Clock(Instant::now());
    let mut a = connect(&driver_rt, config(own_endpoint(&sim, 1)));
    sim.inject(1, Fault::SilentNextReply);
    let id = send(&clock, &mut a, 2, b"in flight");
    run_until(&clock, &mut [&mut a], "the command in flight", |_| sim.faults_left(1) == 0);
    assert_eq!(a.modem.pending(), 1);
    driver_rt.shutdown_background();
    run_until(&clock, &mut [&mut a], "the frame settled", |n| n[0].settled(id));
    assert!(
        matches!(a.outcomes(id)[..], [ModemEvent::Failed { reason: FailReason::GaveUp { .. }, .. }]),
        "{:?}",
        a.outcomes(id)
    );
    assert_eq!(a.modem.pending(), 0);
    assert_eq!(a.modem.send(clock.now(), 2, b"late"), Err(ModemError::Closed));
}
