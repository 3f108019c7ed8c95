//! The CAN bus test: a bridge and simulated ECUs on a real (virtual) SocketCAN interface.
//!
//! Runs only when `AUVTB_VCAN` names an existing vcan interface (e.g. `AUVTB_VCAN=vcan0`); otherwise it
//! prints `skipped: no vcan` and passes. `tests/vcan/run-in-qemu.sh` runs it inside a QEMU guest whose
//! kernel has vcan. `AUVTB_CANDUMP_LOG` chooses where the candump log goes (default: the temp dir).

use std::sync::{Arc, Mutex};
use std::time::Duration;

use auv_bridge::codec::{Frame, VescCodec, parse_candump_line};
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
fn bridge_and_ecus_on_vcan() {
    let Ok(iface) = std::env::var("AUVTB_VCAN") else {
        println!("skipped: no vcan (set AUVTB_VCAN=vcan0 to run)");
        return;
    };
    if !std::path::Path::new("/sys/class/net").join(&iface).exists() {
        println!("skipped: no vcan ({iface} does not exist)");
        return;
    }
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    rt.block_on(scenario(&iface));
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
        while let Ok(f) = sniffer.recv().await {
            seen2.lock().unwrap().push((now_us(), f));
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
    assert!(snap_rx.borrow().iter().all(|s| s.target == 0.0));

    // 2. Engaged command stream at 50 Hz for 1 s.
    let want = [80.0, -40.0, 40.0, -80.0];
    for _ in 0..50 {
        cmd_tx.send(BridgeInput::Thrust { stamp_us: now_us(), engaged: true, thrust: want.to_vec() }).await.unwrap();
        tokio::time::sleep(PERIOD).await;
    }
    let snaps = snap_rx.borrow().clone();
    for (s, w) in snaps.iter().zip(want) {
        assert!((s.target - w).abs() < 1e-6, "ECU {} target {} want {w}", s.node, s.target);
        assert!((s.thrust - w).abs() < 1.0, "ECU {} thrust {} want {w}", s.node, s.thrust);
        assert!(s.commands > 10);
    }
    let rep = rep_rx.borrow().clone();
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
    //    bridge sends at that instant), then at the normal rate.
    let t_last = now_us();
    cmd_tx.send(BridgeInput::Thrust { stamp_us: t_last, engaged: true, thrust: want.to_vec() }).await.unwrap();
    tokio::time::sleep(Duration::from_millis(600)).await;
    let after = frames_of(&seen, 0x101, t_last);
    let first_zero = after.iter().find(|(_, f)| current_of(f) == 0.0).map(|(t, _)| *t).expect("no zero command");
    let delay_ms = (first_zero - t_last) as f64 / 1000.0;
    println!("zeros {delay_ms:.1} ms after the last command");
    assert!((150.0..=200.0).contains(&delay_ms), "zeros after {delay_ms} ms");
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
