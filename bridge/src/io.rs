//! SocketCAN I/O (`socketcan` 4 with tokio) and the two runtime loops: the bridge (thrust commands out,
//! feedback in, safety gate) and the ECU simulator (one simulated VESC per node).
//!
//! Every frame sent or received is written to an optional candump-format log (`(sec.usec) iface ID#DATA`,
//! wall-clock time), the format `candump -l` writes and `canplayer` reads.

use std::io::Write;
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use nalgebra::Vector3;
use socketcan::{SocketOptions, id::ERR_MASK_ALL};
use tokio::sync::{mpsc, watch};

use crate::allocation::ThrusterAllocation;
use crate::codec::{Command, DecodeStats, Frame, Message, VescCodec, candump_line, from_socketcan, to_socketcan};
use crate::curve::ThrustCurve;
use crate::ecu_sim::{EcuFault, EcuSim};
use crate::msg::{CanFrameRecord, MAX_FRAMES};
use crate::safety::{CommandGate, FeedbackHealth, Health, SafetyConfig, ZeroReason};

/// Wall-clock time in µs since the Unix epoch (0 if the clock is before 1970).
pub fn now_us() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_micros() as u64)
}

/// A shared candump log sink.
#[derive(Clone)]
pub struct CandumpLog(Arc<Mutex<Box<dyn Write + Send>>>);

impl std::fmt::Debug for CandumpLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("CandumpLog")
    }
}

impl CandumpLog {
    /// Logs to any writer (a file, a Vec behind a pipe…).
    pub fn new(w: Box<dyn Write + Send>) -> Self {
        Self(Arc::new(Mutex::new(w)))
    }

    /// Creates (truncates) a log file.
    pub fn create(path: &std::path::Path) -> std::io::Result<Self> {
        Ok(Self::new(Box::new(std::io::BufWriter::new(std::fs::File::create(path)?))))
    }

    /// Appends one line; a failing log never stops the bus.
    pub fn write(&self, t_us: u64, iface: &str, frame: &Frame) {
        if let Ok(mut w) = self.0.lock() {
            let _ = writeln!(w, "{}", candump_line(t_us, iface, frame));
        }
    }

    /// Flushes buffered lines.
    pub fn flush(&self) {
        if let Ok(mut w) = self.0.lock() {
            let _ = w.flush();
        }
    }
}

/// The frames a bus sent and received since its owner last took them, for publishing
/// ([`crate::msg::CanFramesMsg`]). Bounded: past [`MAX_FRAMES`] a frame is counted as lost, not kept, and
/// the bus never waits for the tap.
#[derive(Debug, Clone, Default)]
pub struct FrameTap(Arc<Mutex<(Vec<CanFrameRecord>, u64)>>);

impl FrameTap {
    /// An empty tap.
    pub fn new() -> Self {
        Self::default()
    }

    fn push(&self, t_us: u64, tx: bool, f: &Frame) {
        if let Ok(mut b) = self.0.lock() {
            if b.0.len() < MAX_FRAMES {
                b.0.push(CanFrameRecord::of(t_us, tx, f));
            } else {
                b.1 += 1;
            }
        }
    }

    /// The frames since the last call, in the order the bus saw them, and how many did not fit.
    pub fn take(&self) -> (Vec<CanFrameRecord>, u64) {
        self.0.lock().map(|mut b| (std::mem::take(&mut b.0), std::mem::take(&mut b.1))).unwrap_or_default()
    }
}

/// One CAN interface, opened with error frames enabled.
#[derive(Debug)]
pub struct CanBus {
    sock: socketcan::tokio::CanSocket,
    iface: String,
    log: Option<CandumpLog>,
    tap: Option<FrameTap>,
}

impl CanBus {
    /// Opens `iface` (e.g. `can0`, `vcan0`) and subscribes to every error class.
    pub fn open(iface: &str, log: Option<CandumpLog>) -> std::io::Result<Self> {
        let sock = socketcan::tokio::CanSocket::open(iface)
            .map_err(|e| std::io::Error::new(e.kind(), format!("opening CAN interface {iface}: {e}")))?;
        sock.set_error_filter(ERR_MASK_ALL)?;
        sock.set_recv_timestamp(true)?;
        Ok(Self { sock, iface: iface.to_string(), log, tap: None })
    }

    /// Also hands every frame sent and received to `tap`.
    pub fn with_tap(mut self, tap: FrameTap) -> Self {
        self.tap = Some(tap);
        self
    }

    /// The interface name.
    pub fn iface(&self) -> &str {
        &self.iface
    }

    /// Sends one frame (logged).
    pub async fn send(&self, f: &Frame) -> std::io::Result<()> {
        let cf = to_socketcan(f).ok_or_else(|| std::io::Error::other(format!("frame id {:#x} out of range", f.id)))?;
        self.sock.write_frame(cf).await?;
        let t = now_us();
        if let Some(l) = &self.log {
            l.write(t, &self.iface, f);
        }
        if let Some(tap) = &self.tap {
            tap.push(t, true, f);
        }
        Ok(())
    }

    /// Receives one frame (logged).
    pub async fn recv(&self) -> std::io::Result<Frame> {
        self.recv_stamped().await.map(|(_, f)| f)
    }

    /// Receives one frame with the kernel's receive timestamp (µs since the Unix epoch, `SO_TIMESTAMPNS`):
    /// when the frame reached this socket, not when this task was scheduled to read it. The log gets the
    /// same time, as `candump -l` does. Falls back to the wall clock if the kernel gave no timestamp.
    pub async fn recv_stamped(&self) -> std::io::Result<(u64, Frame)> {
        let (cf, stamps) = self.sock.read_frame_with_timestamps().await?;
        let t = stamps
            .socket
            .and_then(|at| at.duration_since(UNIX_EPOCH).ok())
            .map_or_else(now_us, |d| d.as_micros() as u64);
        let f = from_socketcan(&cf);
        if let Some(l) = &self.log {
            l.write(t, &self.iface, &f);
        }
        if let Some(tap) = &self.tap {
            tap.push(t, false, &f);
        }
        Ok((t, f))
    }

    /// Flushes the log.
    pub fn flush_log(&self) {
        if let Some(l) = &self.log {
            l.flush();
        }
    }
}

/// CAN_ERR_BUSOFF: the bus-off class bit of an error frame's id (linux/can/error.h).
pub const CAN_ERR_BUSOFF: u32 = 0x40;

/// Input to the bridge loop.
#[derive(Debug, Clone, PartialEq)]
pub enum BridgeInput {
    /// A per-thruster thrust command, stamped by its sender (µs, [`now_us`] clock).
    Thrust {
        /// Sender's stamp.
        stamp_us: u64,
        /// Vehicle engaged.
        engaged: bool,
        /// Thrust per thruster [N].
        thrust: Vec<f64>,
    },
    /// A τ command, allocated by the bridge (needs an allocation in the config).
    Tau {
        /// Sender's stamp.
        stamp_us: u64,
        /// Vehicle engaged.
        engaged: bool,
        /// τ = [τu, τv, τr].
        tau: [f64; 3],
    },
}

/// Bridge configuration.
#[derive(Debug, Clone)]
pub struct BridgeConfig {
    /// One curve per thruster, in thruster order.
    pub curves: Vec<ThrustCurve>,
    /// Timing of the safety gate and feedback health.
    pub safety: SafetyConfig,
    /// Command period (also the rate of the zeros sent when commands stop).
    pub period: Duration,
    /// Allocation for τ commands and the achieved τ (must have as many thrusters as curves).
    pub allocation: Option<ThrusterAllocation>,
}

/// What the bridge publishes after every period.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BridgeReport {
    /// Time of the report [µs].
    pub t_us: u64,
    /// When the gate accepted the command it holds [µs], if any: the instant its timeout counts from.
    pub command_received_us: Option<u64>,
    /// Thrust sent in the last period [N].
    pub commanded: Vec<f64>,
    /// Last thrust reported by each ECU [N] (0 before any feedback).
    pub measured: Vec<f64>,
    /// τ achieved by the measured thrusts (with an allocation).
    pub achieved_tau: Option<[f64; 3]>,
    /// Feedback health per thruster.
    pub health: Vec<Health>,
    /// Why the output is zero, if it is.
    pub zeroed: Option<ZeroReason>,
    /// Commands accepted / dropped by the gate.
    pub commands_accepted: u64,
    /// Stale or out-of-order commands dropped.
    pub commands_dropped: u64,
    /// Error frames seen.
    pub error_frames: u64,
    /// A bus-off was reported (cleared when feedback arrives again).
    pub bus_off: bool,
    /// Decoder counters.
    pub decode: DecodeStats,
    /// Frames the codec could not encode (values out of range).
    pub encode_errors: u64,
}

/// Runs the bridge until `inputs` closes, then sends zeros to every thruster and returns the last report.
/// Reports go to `reports` after every period.
pub async fn run_bridge(
    bus: CanBus,
    codec: Arc<VescCodec>,
    cfg: BridgeConfig,
    mut inputs: mpsc::Receiver<BridgeInput>,
    reports: watch::Sender<BridgeReport>,
) -> std::io::Result<BridgeReport> {
    let n = cfg.curves.len();
    let mut gate = CommandGate::new(cfg.safety, n);
    let mut health = FeedbackHealth::new(cfg.safety, n);
    let mut report = BridgeReport { measured: vec![0.0; n], ..Default::default() };
    let mut tick = tokio::time::interval(cfg.period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    // The command timeout instant already served (zeros sent), so that it is served once.
    let mut served: Option<u64> = None;
    loop {
        // The command timeout is served at its instant, not at the next period: zeros go out within
        // `zero_after` of the last command instead of up to one period later. A timeout whose instant has
        // passed while another branch ran (a CAN frame ready at the same moment) is still due: it must not
        // fall back to the next period, which cost up to 20 ms in an emulated guest.
        let due = gate.timeout_at_us().filter(|t| served != Some(*t));
        let timeout = due.map(|t| Duration::from_micros(t.saturating_sub(now_us())));
        tokio::select! {
            biased;
            _ = tokio::time::sleep(timeout.unwrap_or(Duration::from_secs(3600))), if timeout.is_some() => {
                // Woken before the instant on the wall clock the gate reads (clocks differ by µs): re-arm.
                served = due.filter(|t| now_us() >= *t);
                tick.reset_immediately();
            }
            input = inputs.recv() => match input {
                Some(BridgeInput::Thrust { stamp_us, engaged, thrust }) => {
                    gate.on_command(now_us(), stamp_us, engaged, &thrust);
                }
                Some(BridgeInput::Tau { stamp_us, engaged, tau }) => {
                    let thrust = cfg.allocation.as_ref().map(|a| a.allocate(&Vector3::from(tau)).thrust);
                    // Without an allocation a τ command cannot be honoured: it counts as dropped.
                    match thrust {
                        Some(t) => { gate.on_command(now_us(), stamp_us, engaged, &t); }
                        None => gate.dropped += 1,
                    }
                }
                None => break,
            },
            _ = tick.tick() => {
                let now = now_us();
                let out = gate.output(now);
                for (curve, f) in cfg.curves.iter().zip(&out.thrust) {
                    send_command(&bus, &codec, curve, &curve.command(*f), &mut report).await?;
                }
                report.t_us = now;
                report.command_received_us = gate.received_us();
                report.commanded = out.thrust;
                report.zeroed = out.zeroed;
                report.health = health.all(now);
                report.commands_accepted = gate.accepted;
                report.commands_dropped = gate.dropped;
                report.decode = codec.stats();
                report.achieved_tau = cfg.allocation.as_ref().map(|a| a.achieved(&report.measured).into());
                reports.send_replace(report.clone());
            }
            frame = bus.recv() => {
                let f = frame?;
                if f.error {
                    report.error_frames += 1;
                    report.bus_off |= f.id & CAN_ERR_BUSOFF != 0;
                    continue;
                }
                if let Ok((node, Message::Feedback(fb))) = codec.decode(&f)
                    && let Some(i) = cfg.curves.iter().position(|c| c.node == node)
                    && let Some(t) = cfg.curves[i].thrust_from_feedback(&fb)
                {
                    report.measured[i] = t;
                    health.on_feedback(i, now_us());
                    report.bus_off = false;
                }
            }
        }
    }
    // Clean shutdown: zeros to every thruster.
    for curve in &cfg.curves {
        send_command(&bus, &codec, curve, &curve.command(0.0), &mut report).await?;
    }
    report.commanded = vec![0.0; n];
    report.zeroed = Some(ZeroReason::NoCommand);
    bus.flush_log();
    reports.send_replace(report.clone());
    Ok(report)
}

async fn send_command(
    bus: &CanBus,
    codec: &VescCodec,
    curve: &ThrustCurve,
    c: &Command,
    report: &mut BridgeReport,
) -> std::io::Result<()> {
    match codec.encode_command(curve.node, c) {
        Ok(f) => bus.send(&f).await,
        Err(_) => {
            report.encode_errors += 1;
            Ok(())
        }
    }
}

/// Control of a running ECU simulator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EcuControl {
    /// Injects (or clears) a fault on a node.
    SetFault {
        /// Node id.
        node: u8,
        /// The fault.
        fault: EcuFault,
    },
}

/// A snapshot of one simulated ECU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EcuSnapshot {
    /// Node id.
    pub node: u8,
    /// Thrust commanded by the last command [N].
    pub target: f64,
    /// Thrust produced [N].
    pub thrust: f64,
    /// Commands received.
    pub commands: u64,
    /// Watchdog trips.
    pub watchdog_trips: u64,
}

/// Runs simulated ECUs on a bus until `control` closes; STATUS every `period`, STATUS_5 every tenth.
pub async fn run_ecu_sim(
    bus: CanBus,
    codec: Arc<VescCodec>,
    mut ecus: Vec<EcuSim>,
    period: Duration,
    mut control: mpsc::Receiver<EcuControl>,
    snapshots: watch::Sender<Vec<EcuSnapshot>>,
) -> std::io::Result<Vec<EcuSnapshot>> {
    let mut tick = tokio::time::interval(period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut k: u64 = 0;
    let snap = |ecus: &[EcuSim]| -> Vec<EcuSnapshot> {
        ecus.iter()
            .map(|e| EcuSnapshot {
                node: e.node(),
                target: e.target(),
                thrust: e.thrust(),
                commands: e.commands,
                watchdog_trips: e.watchdog_trips,
            })
            .collect()
    };
    loop {
        tokio::select! {
            c = control.recv() => match c {
                Some(EcuControl::SetFault { node, fault }) => {
                    for e in ecus.iter_mut().filter(|e| e.node() == node) {
                        e.set_fault(fault);
                    }
                }
                None => break,
            },
            _ = tick.tick() => {
                let now = now_us();
                k += 1;
                for e in ecus.iter_mut() {
                    e.step(now);
                    let fbs = [e.status(), if k.is_multiple_of(10) { e.status5() } else { None }];
                    for fb in fbs.into_iter().flatten() {
                        if let Ok(f) = codec.encode_feedback(e.node(), &fb) {
                            bus.send(&f).await?;
                        }
                    }
                }
                snapshots.send_replace(snap(&ecus));
            }
            frame = bus.recv() => {
                let f = frame?;
                if let Ok((node, Message::Command(c))) = codec.decode(&f) {
                    let now = now_us();
                    for e in ecus.iter_mut().filter(|e| e.node() == node) {
                        e.on_command(now, &c);
                    }
                }
            }
        }
    }
    bus.flush_log();
    Ok(snap(&ecus))
}

#[cfg(test)]
mod tests {
    use super::*;
    use socketcan::{CanErrorFrame, CanFrame, EmbeddedFrame};

    #[test]
    fn frames_convert_both_ways() {
        let f = Frame::extended(0x117, &[0, 0, 0xC7, 0x38]);
        let cf = to_socketcan(&f).unwrap();
        assert!(cf.is_extended());
        assert_eq!(from_socketcan(&cf), f);
        let std =
            Frame { id: 0x123, extended: false, rtr: false, error: false, len: 2, data: [1, 2, 0, 0, 0, 0, 0, 0] };
        assert_eq!(from_socketcan(&to_socketcan(&std).unwrap()), std);
        let rtr = Frame { rtr: true, len: 4, data: [0; 8], ..std };
        assert_eq!(from_socketcan(&to_socketcan(&rtr).unwrap()), rtr);
        assert!(to_socketcan(&Frame { id: 0x800, ..std }).is_none());
        let err = Frame { id: CAN_ERR_BUSOFF, extended: true, rtr: false, error: true, len: 8, data: [0; 8] };
        assert_eq!(from_socketcan(&to_socketcan(&err).unwrap()), err);
    }

    #[test]
    fn bus_off_error_frames_are_recognised() {
        let e = CanFrame::Error(CanErrorFrame::new_error(CAN_ERR_BUSOFF, &[0; 8]).unwrap());
        let f = from_socketcan(&e);
        assert!(f.error && f.id & CAN_ERR_BUSOFF != 0);
        assert_eq!(candump_line(0, "can0", &f), "(0.000000) can0 20000040#0000000000000000");
    }

    #[test]
    fn the_tap_keeps_order_and_counts_what_does_not_fit() {
        let tap = FrameTap::new();
        let f = |i: u32| Frame::extended(i, &[i as u8]);
        for i in 0..(MAX_FRAMES as u32 + 3) {
            tap.push(u64::from(i), i % 2 == 0, &f(i));
        }
        let (frames, lost) = tap.take();
        assert_eq!((frames.len(), lost), (MAX_FRAMES, 3));
        assert!(frames.iter().enumerate().all(|(i, r)| r.t_us == i as u64 && r.frame() == f(i as u32)));
        assert!(frames[0].tx && !frames[1].tx);
        // Taken means gone: the next period starts empty, with nothing lost.
        assert_eq!(tap.take(), (Vec::new(), 0));
        tap.push(7, false, &f(7));
        assert_eq!(tap.take().0.len(), 1);
    }
}
