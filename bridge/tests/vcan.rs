//! The CAN bus test: a bridge and simulated ECUs on a real (virtual) SocketCAN interface.
//!
//! Ignored by a plain `cargo test` (it needs a vcan interface, which this host may not have: cargo reports it
//! as ignored, never as passed); run with `--include-ignored` and `AUVTB_VCAN` naming an existing vcan
//! interface (e.g. `AUVTB_VCAN=vcan0`). `tests/vcan/run-in-qemu.sh` runs it inside a QEMU guest whose
//! kernel has vcan. `AUVTB_CANDUMP_LOG` chooses where the candump log goes (default: the temp dir).

use std::sync::{Arc, Mutex};
use std::time::Duration;

use auv_bridge::codec::{Command, Frame, VescCodec, parse_candump_line};
use auv_bridge::curve::{CommandMode, ThrustCurve};
use auv_bridge::ecu_sim::{EcuConfig, EcuFault, EcuSim};
use auv_bridge::io::{
    BridgeConfig, BridgeInput, BridgeReport, CanBus, CandumpLog, EcuControl, EcuSnapshot, now_us, run_bridge,
    run_ecu_sim,
};
use auv_bridge::safety::{Health, SafetyConfig, ZeroReason};
use auv_bridge::{ThrusterAllocation, ThrusterLayout};
use tokio::sync::{mpsc, watch};

const MAX: f64 = 353.6;
const N_PER_A: f64 = 8.0;
const PERIOD: Duration = Duration::from_millis(20);

type Seen = Arc<Mutex<Vec<(u64, Frame)>>>;

fn curves() -> Vec<ThrustCurve> {
    (1..=4).map(|n| ThrustCurve::linear(n, CommandMode::Current, -MAX, MAX, N_PER_A)).collect()
}

fn frames_of(seen: &Seen, id: u32, after_us: u64) -> Vec<(u64, Frame)> {
    seen.lock()
        .unwrap()
        .iter()
        .filter(|(t, f)| f.id == id && f.extended && !f.error && *t >= after_us)
        .copied()
        .collect()
}

fn current_of(f: &Frame) -> f64 {
    f64::from(i32::from_be_bytes([f.data[0], f.data[1], f.data[2], f.data[3]])) / 1000.0
}

#[test]
#[ignore = "needs a vcan interface: tests/vcan/run-in-qemu.sh runs it (AUVTB_VCAN=vcan0, --include-ignored)"]
fn bridge_and_ecus_on_vcan() {
    let iface = vcan_iface();
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    rt.block_on(scenario(&iface));
}

/// The interface `AUVTB_VCAN` names; asked for and missing is a failure, never a skip.
fn vcan_iface() -> String {
    let iface = std::env::var("AUVTB_VCAN").expect(
        "the bus test needs a vcan interface: run tests/vcan/run-in-qemu.sh, or set AUVTB_VCAN=vcan0 with it up",
    );
    assert!(
        std::path::Path::new("/sys/class/net").join(&iface).exists(),
        "AUVTB_VCAN={iface} but {iface} does not exist: `ip link add dev {iface} type vcan && ip link set {iface} up`"
    );
    iface
}

/// A standard-id frame without data, as a marker around the replay.
fn marker(id: u32) -> Frame {
    Frame { id, extended: false, rtr: false, error: false, len: 0, data: [0; 8] }
}

/// The frames strictly between the last `start` marker and the first `end` marker after it.
fn between(frames: &[Frame], start: u32, end: u32) -> Option<Vec<Frame>> {
    let from = frames.iter().rposition(|f| *f == marker(start))? + 1;
    let to = from + frames[from..].iter().position(|f| *f == marker(end))?;
    Some(frames[from..to].to_vec())
}

/// can-utils against the bridge's log format, both ways: a log the bridge wrote while it sent (VESC current
/// commands and every classic frame form: standard and extended ids, no data and eight bytes, remote
/// frames with and without a length) is replayed by `canplayer` onto the bus, and what comes back, read by
/// the bridge's socket and printed by `candump -L`, is frame for frame what was sent.
#[test]
#[ignore = "needs a vcan interface and can-utils: tests/vcan/run-in-qemu.sh runs it (AUVTB_VCAN=vcan0, --include-ignored)"]
fn canplayer_replays_a_log_the_bridge_wrote() {
    let iface = vcan_iface();
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    rt.block_on(replay(&iface));
}

async fn replay(iface: &str) {
    const START: u32 = 0x7A0;
    const END: u32 = 0x7A1;
    let dir = std::env::temp_dir().join(format!("auvtb-canplayer-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let recorded = dir.join("recorded.log");
    let codec = VescCodec::vesc_default().unwrap();
    let mut sent: Vec<Frame> = (1..=4u8)
        .flat_map(|n| [10.5, -3.25].map(|a| codec.encode_command(n, &Command::Current(a * f64::from(n))).unwrap()))
        .collect();
    let std_frame = |id, data: &[u8]| {
        let mut f = marker(id);
        f.data[..data.len()].copy_from_slice(data);
        f.len = data.len() as u8;
        f
    };
    sent.extend([
        std_frame(0x123, &[]),
        std_frame(0x7FF, &[1, 2, 3, 4, 5, 6, 7, 8]),
        Frame { rtr: true, len: 2, ..Frame::extended(0x117, &[]) },
        Frame { rtr: true, ..std_frame(0x321, &[]) },
        Frame::extended(0x1FFF_FFFF, &[0xAB]),
    ]);
    {
        let log = CandumpLog::create(&recorded).unwrap();
        let tx = CanBus::open(iface, Some(log)).unwrap();
        for f in &sent {
            tx.send(f).await.unwrap();
            tokio::time::sleep(Duration::from_millis(2)).await;
        }
        tx.flush_log();
    }
    let text = std::fs::read_to_string(&recorded).unwrap();
    let logged: Vec<Frame> = text.lines().map(|l| parse_candump_line(l).unwrap().2).collect();
    assert_eq!(logged, sent, "the bridge's log does not hold what it sent:\n{text}");

    // Two listeners: the bridge's socket and candump.
    let rx = CanBus::open(iface, None).unwrap();
    let got: Arc<Mutex<Vec<Frame>>> = Arc::default();
    let got2 = got.clone();
    let rx_task = tokio::spawn(async move {
        while let Ok(f) = rx.recv().await {
            got2.lock().unwrap().push(f);
        }
    });
    let mut candump = std::process::Command::new("candump")
        .args(["-L", iface])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("candump (can-utils) is needed: apt-get install can-utils");
    let printed: Arc<Mutex<Vec<String>>> = Arc::default();
    let printed2 = printed.clone();
    let out = candump.stdout.take().unwrap();
    std::thread::spawn(move || {
        use std::io::BufRead;
        for line in std::io::BufReader::new(out).lines().map_while(Result::ok) {
            printed2.lock().unwrap().push(line);
        }
    });
    let parsed = |p: &Mutex<Vec<String>>| -> Vec<Frame> {
        p.lock()
            .unwrap()
            .iter()
            .map(|l| parse_candump_line(l).unwrap_or_else(|e| panic!("candump printed: {e}")).2)
            .collect()
    };
    // candump is listening once it has printed a start marker (its socket binds after it starts).
    let probe = CanBus::open(iface, None).unwrap();
    let mut ready = false;
    for _ in 0..100 {
        probe.send(&marker(START)).await.unwrap();
        tokio::time::sleep(Duration::from_millis(50)).await;
        if parsed(&printed).contains(&marker(START)) && got.lock().unwrap().contains(&marker(START)) {
            ready = true;
            break;
        }
    }
    assert!(ready, "candump printed no frame within 5 s");

    let log_iface = text.split_whitespace().nth(1).unwrap().to_string();
    let player = std::process::Command::new("canplayer")
        .arg("-I")
        .arg(&recorded)
        .arg(format!("{iface}={log_iface}"))
        .output()
        .expect("canplayer (can-utils) is needed: apt-get install can-utils");
    assert!(player.status.success(), "canplayer failed: {}", String::from_utf8_lossy(&player.stderr));
    probe.send(&marker(END)).await.unwrap();
    let mut replayed = None;
    let mut dumped = None;
    for _ in 0..100 {
        tokio::time::sleep(Duration::from_millis(50)).await;
        replayed = between(&got.lock().unwrap(), START, END);
        dumped = between(&parsed(&printed), START, END);
        if replayed.is_some() && dumped.is_some() {
            break;
        }
    }
    let _ = candump.kill();
    let _ = candump.wait();
    rx_task.abort();
    let replayed = replayed.expect("the bridge's socket never saw the end marker");
    let dumped = dumped.expect("candump never printed the end marker");
    assert_eq!(replayed, sent, "canplayer's replay, read by the bridge's socket, differs from what was sent");
    assert_eq!(dumped, sent, "candump -L's lines of the replay differ from what was sent");
    println!("canplayer replayed {} frames of {}; candump -L printed them identically", sent.len(), recorded.display());
    let _ = std::fs::remove_dir_all(&dir);
}

async fn scenario(iface: &str) {
    let t_start = std::time::Instant::now();
    let log_path = std::env::var("AUVTB_CANDUMP_LOG")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|_| std::env::temp_dir().join(format!("auvtb-vcan-{}.log", std::process::id())));
    let log = CandumpLog::create(&log_path).unwrap();
    let codec = Arc::new(VescCodec::vesc_default().unwrap());

    // A sniffer sees every frame on the bus.
    let sniffer = CanBus::open(iface, None).unwrap();
    let seen: Seen = Arc::default();
    let seen2 = seen.clone();
    let sniff_task = tokio::spawn(async move {
        // Kernel receive timestamps: when a frame reached the bus, not when this task got to read it.
        while let Ok((t, f)) = sniffer.recv_stamped().await {
            seen2.lock().unwrap().push((t, f));
        }
    });

    // Four simulated ECUs, nodes 1..4.
    let ecus: Vec<EcuSim> = curves()
        .into_iter()
        .map(|c| {
            let mut cfg = EcuConfig::new(c);
            cfg.lag_s = 0.05;
            EcuSim::new(cfg)
        })
        .collect();
    let (ecu_ctl, ecu_ctl_rx) = mpsc::channel(8);
    let (snap_tx, snap_rx) = watch::channel(Vec::<EcuSnapshot>::new());
    let ecu_bus = CanBus::open(iface, None).unwrap();
    let ecu_task =
        tokio::spawn(run_ecu_sim(ecu_bus, codec.clone(), ecus, Duration::from_millis(10), ecu_ctl_rx, snap_tx));

    // The bridge, logging every frame.
    let cfg = BridgeConfig {
        curves: curves(),
        safety: SafetyConfig::default(),
        period: PERIOD,
        allocation: Some(ThrusterAllocation::new(ThrusterLayout::vectored_four([400.0, 400.0, 100.0])).unwrap()),
    };
    let (cmd_tx, cmd_rx) = mpsc::channel(64);
    let (rep_tx, rep_rx) = watch::channel(BridgeReport::default());
    let bridge_bus = CanBus::open(iface, Some(log.clone())).unwrap();
    let bridge_task = tokio::spawn(run_bridge(bridge_bus, codec.clone(), cfg, cmd_rx, rep_tx));

    // 1. Not engaged: zeros.
    cmd_tx.send(BridgeInput::Thrust { stamp_us: now_us(), engaged: false, thrust: vec![80.0; 4] }).await.unwrap();
    tokio::time::sleep(Duration::from_millis(100)).await;
    assert_eq!(rep_rx.borrow().zeroed, Some(ZeroReason::NotEngaged));
    // The ECU simulator publishes every 10 ms: after 100 ms its four ECUs are there to be read (an empty
    // watch would make the `all` below vacuous).
    let snaps = snap_rx.borrow().clone();
    assert_eq!(snaps.len(), 4, "{snaps:?}");
    assert!(snaps.iter().all(|s| s.target == 0.0), "{snaps:?}");
    // A target of 0 is also what an ECU that never heard a command holds: the zeros must have been sent.
    // Every node's command frames on the bus so far (the sniffer's record, not the bridge's own report) carry
    // 0 A, and there is at least one to each node.
    for node in 1..=4u32 {
        let sent = frames_of(&seen, 0x100 | node, 0);
        assert!(!sent.is_empty(), "no command frame to node {node} while not engaged");
        assert!(sent.iter().all(|(_, f)| current_of(f) == 0.0), "node {node} commanded current while not engaged");
    }

    // 2. Engaged command stream at 50 Hz for 1 s.
    let want = [80.0, -40.0, 40.0, -80.0];
    for _ in 0..50 {
        cmd_tx.send(BridgeInput::Thrust { stamp_us: now_us(), engaged: true, thrust: want.to_vec() }).await.unwrap();
        tokio::time::sleep(PERIOD).await;
    }
    let snaps = snap_rx.borrow().clone();
    assert_eq!(snaps.len(), 4, "{snaps:?}");
    for (s, w) in snaps.iter().zip(want) {
        assert!((s.target - w).abs() < 1e-6, "ECU {} target {} want {w}", s.node, s.target);
        assert!((s.thrust - w).abs() < 1.0, "ECU {} thrust {} want {w}", s.node, s.thrust);
        assert!(s.commands > 10);
    }
    let rep = rep_rx.borrow().clone();
    assert_eq!(rep.measured.len(), 4, "{rep:?}");
    assert_eq!(rep.health.len(), 4, "{rep:?}");
    for (m, w) in rep.measured.iter().zip(want) {
        assert!((m - w).abs() < 1.5, "measured {m} want {w}: {rep:?}");
    }
    assert!(rep.health.iter().all(|h| *h == Health::Healthy), "{rep:?}");
    assert_eq!(rep.zeroed, None);
    // The encoded command frame: 80 N / 8 N/A = 10 A = 10000 mA to node 1.
    let cmd1 = frames_of(&seen, 0x101, 0);
    assert!(cmd1.iter().any(|(_, f)| f.payload() == [0x00, 0x00, 0x27, 0x10]), "no 00000101#00002710 seen");
    assert!(!frames_of(&seen, 0x901, 0).is_empty(), "no STATUS from node 1");
    println!("achieved tau {:?}", rep.achieved_tau);

    // 3. A stale command (150 ms old) is dropped and counted; bad frames are rejected and counted.
    let dropped = rep.commands_dropped;
    cmd_tx
        .send(BridgeInput::Thrust { stamp_us: now_us() - 150_000, engaged: true, thrust: vec![300.0; 4] })
        .await
        .unwrap();
    let poker = CanBus::open(iface, None).unwrap();
    poker.send(&Frame::extended(0x901, &[0, 0, 0, 1])).await.unwrap(); // STATUS with DLC 4
    poker.send(&Frame::extended(0x0501, &[0; 4])).await.unwrap(); // unknown command 5
    tokio::time::sleep(Duration::from_millis(60)).await;
    let rep = rep_rx.borrow().clone();
    assert_eq!(rep.commands_dropped, dropped + 1);
    assert!(rep.decode.wrong_dlc >= 1 && rep.decode.unknown_id >= 1, "{:?}", rep.decode);

    // 4. The command stream stops: zeros within 200 ms (the gate times out at zero_after_ms = 180 and the
    //    bridge sends at that instant), then at the normal rate. The zero frame's time is the kernel's
    //    receive stamp on the sniffer, so the sniffer's own scheduling is out of the measurement; what is
    //    left is the gate's 180 ms and the wake-up latency of the bridge's timer, which under emulation (a
    //    TCG guest on a loaded host) can exceed the 20 ms of slack. A probe on the same runtime measures that
    //    latency over the same window, and the bound allows for it beyond the 20 ms.
    let gate = SafetyConfig::default().zero_after_ms as f64;
    assert!(gate <= 180.0, "the gate's own timeout {gate} ms leaves no slack in the 200 ms target");
    let probe = tokio::spawn(async {
        let mut worst = 0.0f64;
        let until = std::time::Instant::now() + Duration::from_millis(500);
        while std::time::Instant::now() < until {
            let t0 = std::time::Instant::now();
            tokio::time::sleep(Duration::from_millis(5)).await;
            worst = worst.max(t0.elapsed().as_secs_f64() * 1000.0 - 5.0);
        }
        worst
    });
    let t_last = now_us();
    cmd_tx.send(BridgeInput::Thrust { stamp_us: t_last, engaged: true, thrust: want.to_vec() }).await.unwrap();
    tokio::time::sleep(Duration::from_millis(600)).await;
    let wake_ms = probe.await.unwrap();
    let after = frames_of(&seen, 0x101, t_last);
    let first_zero = after.iter().find(|(_, f)| current_of(f) == 0.0).map(|(t, _)| *t).expect("no zero command");
    // The gate counts from the instant it accepted the command; how long the command took from this test
    // task to the bridge task (a channel hop, which a TCG guest can delay by a scheduling quantum) is the
    // harness's latency, not the gate's, and is printed beside it.
    let accepted = rep_rx.borrow().command_received_us.expect("the gate holds a command");
    assert!(accepted >= t_last, "accepted at {accepted} before it was sent at {t_last}");
    let delay_ms = (first_zero - accepted) as f64 / 1000.0;
    let hop_ms = (accepted - t_last) as f64 / 1000.0;
    let bound = 200.0 + (wake_ms - 20.0).max(0.0);
    println!(
        "zeros {delay_ms:.1} ms after the gate accepted the last command (bound {bound:.1} ms; worst timer wake-up \
         {wake_ms:.1} ms; test → bridge hop {hop_ms:.1} ms)"
    );
    assert!((gate..=bound).contains(&delay_ms), "zeros after {delay_ms} ms (bound {bound:.1} ms)");
    let zeros = after.iter().filter(|(t, f)| *t > first_zero && current_of(f) == 0.0).count();
    assert!(zeros >= 8, "only {zeros} zero frames after the first one");
    assert_eq!(rep_rx.borrow().zeroed, Some(ZeroReason::Timeout));

    // 5. A dead ECU: its health degrades then is lost; the others stay healthy.
    ecu_ctl.send(EcuControl::SetFault { node: 4, fault: EcuFault::Dead }).await.unwrap();
    tokio::time::sleep(Duration::from_millis(250)).await;
    assert_eq!(rep_rx.borrow().health[3], Health::Degraded);
    tokio::time::sleep(Duration::from_millis(400)).await;
    let h = rep_rx.borrow().health.clone();
    assert_eq!(h, vec![Health::Healthy, Health::Healthy, Health::Healthy, Health::Lost]);

    // 6. Clean shutdown sends zeros to every node.
    cmd_tx.send(BridgeInput::Thrust { stamp_us: now_us(), engaged: true, thrust: want.to_vec() }).await.unwrap();
    tokio::time::sleep(Duration::from_millis(60)).await;
    let t_shut = now_us();
    drop(cmd_tx);
    let last = bridge_task.await.unwrap().unwrap();
    assert_eq!(last.commanded, vec![0.0; 4]);
    tokio::time::sleep(Duration::from_millis(30)).await;
    for node in 1..=4u32 {
        let fs = frames_of(&seen, 0x100 | node, t_shut);
        let (_, f) = fs.last().expect("no frame after shutdown");
        assert_eq!(current_of(f), 0.0, "node {node} not zeroed at shutdown");
    }
    drop(ecu_ctl);
    let snaps = ecu_task.await.unwrap().unwrap();
    assert_eq!(snaps.len(), 4, "{snaps:?}");
    assert!(snaps[..3].iter().all(|s| s.target == 0.0), "{snaps:?}");
    sniff_task.abort();

    // The candump log parses and holds the bridge's frames.
    log.flush();
    let text = std::fs::read_to_string(&log_path).unwrap();
    let lines: Vec<_> = text.lines().collect();
    assert!(lines.len() > 200, "{} log lines", lines.len());
    for l in &lines {
        let (_, i, _) = parse_candump_line(l).unwrap();
        assert_eq!(i, iface);
    }
    assert!(text.contains(&format!("{iface} 00000101#00002710")));
    println!(
        "candump log: {} ({} lines); scenario took {:.2} s",
        log_path.display(),
        lines.len(),
        t_start.elapsed().as_secs_f64()
    );
}
