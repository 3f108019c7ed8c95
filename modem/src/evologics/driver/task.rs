//! The driver's background task: connects, asks the modem's address, hands the queued frames to the modem one
//! at a time and turns its replies and notifications into [`ModemEvent`]s stamped with the monotonic clock.

use std::collections::VecDeque;
use std::sync::atomic::Ordering;
use std::sync::{Arc, mpsc as std_mpsc};
use std::time::{Duration, Instant as StdInstant};

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio::net::tcp::OwnedWriteHalf;
use tokio::sync::mpsc;
use tokio::time::{Instant, sleep_until, timeout};

use super::{DriverConfig, Shared};
use crate::evologics::codec::{CodecError, Command, ImFlag, Incoming, Notification, RecvFrame, Reply, ReplyParser};
use crate::{FailReason, FrameId, LinkFault, ModemEvent, Received, RxMeta};

/// A frame on its way to the modem.
pub(super) struct Frame {
    id: FrameId,
    dst: u8,
    data: Vec<u8>,
    ack: bool,
    /// Attempts cut short by a link fault.
    attempts: u32,
    /// `BUSY` replies.
    busy: u32,
}

impl Frame {
    /// A frame not tried yet.
    pub(super) fn new(id: FrameId, dst: u8, data: Vec<u8>, ack: bool) -> Self {
        Frame { id, dst, data, ack, attempts: 0, busy: 0 }
    }
}

/// A frame the modem accepted with `ack`, awaiting `DELIVEREDIM`/`FAILEDIM`.
struct Awaiting {
    id: FrameId,
    dst: u8,
    deadline: Instant,
}

/// What the handle tells the task.
pub(super) enum ToTask {
    Send(Frame),
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum PendingKind {
    Address,
    SendIm,
}

/// The command whose reply the driver waits for.
struct Pending {
    kind: PendingKind,
    summary: String,
    deadline: Instant,
}

/// Why a connection ended.
enum End {
    /// The handle was dropped: stop.
    HandleGone,
    /// A link fault.
    Fault(LinkFault),
}

/// An event with the monotonic time it happened at.
pub(super) type Stamped = (StdInstant, ModemEvent);

/// The driver's background task.
pub(super) struct Task {
    cfg: DriverConfig,
    rx: mpsc::UnboundedReceiver<ToTask>,
    tx: mpsc::UnboundedSender<Stamped>,
    shared: Arc<Shared>,
    ready: Option<std_mpsc::SyncSender<Result<u16, LinkFault>>>,
    queue: VecDeque<Frame>,
    awaiting: VecDeque<Awaiting>,
    /// The head of `queue` has its command in flight.
    in_flight: bool,
    /// `Disconnected` was reported and no `Connected` since.
    down_reported: bool,
}

impl Task {
    /// A task that reports its first connection's outcome (the modem's address, or the fault) on `ready`.
    pub(super) fn new(
        cfg: DriverConfig,
        rx: mpsc::UnboundedReceiver<ToTask>,
        tx: mpsc::UnboundedSender<Stamped>,
        shared: Arc<Shared>,
        ready: std_mpsc::SyncSender<Result<u16, LinkFault>>,
    ) -> Self {
        Task {
            cfg,
            rx,
            tx,
            shared,
            ready: Some(ready),
            queue: VecDeque::new(),
            awaiting: VecDeque::new(),
            in_flight: false,
            down_reported: false,
        }
    }

    fn emit(&self, ev: ModemEvent) {
        // A closed channel means the handle is gone; the task stops at its next receive.
        let _ = self.tx.send((StdInstant::now(), ev));
    }

    fn anomaly(&self, fault: LinkFault) {
        self.shared.stats().anomalies += 1;
        self.emit(ModemEvent::Anomaly { at: 0.0, fault });
    }

    fn fail(&self, id: FrameId, reason: FailReason) {
        self.emit(ModemEvent::Failed { id, at: 0.0, reason });
    }

    /// Runs until the handle is dropped (or the first connection fails).
    pub(super) async fn run(mut self) {
        let mut backoff = self.cfg.backoff_initial;
        loop {
            let fault = match self.open().await {
                Ok(stream) => match self.session(stream).await {
                    (End::HandleGone, _) => return,
                    (End::Fault(fault), established) => {
                        self.shared.stats().session_faults += 1;
                        if established {
                            backoff = self.cfg.backoff_initial;
                        }
                        fault
                    }
                },
                Err(fault) => {
                    self.shared.stats().connect_failures += 1;
                    fault
                }
            };
            if let Some(ready) = self.ready.take() {
                let _ = ready.try_send(Err(fault));
                return;
            }
            if !self.down_reported {
                self.down_reported = true;
                self.emit(ModemEvent::Disconnected { at: 0.0, fault: fault.clone() });
            }
            if self.in_flight {
                self.in_flight = false;
                if let Some(head) = self.queue.front_mut() {
                    head.attempts += 1;
                    if head.attempts >= self.cfg.max_attempts {
                        let attempts = head.attempts;
                        if let Some(frame) = self.queue.pop_front() {
                            self.fail(frame.id, FailReason::GaveUp { attempts, last: fault });
                        }
                    }
                }
            }
            if !self.idle(backoff).await {
                return;
            }
            backoff = (backoff * 2).min(self.cfg.backoff_max);
        }
    }

    async fn open(&self) -> Result<TcpStream, LinkFault> {
        let failed = |detail: String| LinkFault::ConnectFailed { endpoint: self.cfg.endpoint.to_string(), detail };
        match timeout(self.cfg.connect_timeout, TcpStream::connect(self.cfg.endpoint.socket_addr())).await {
            Ok(Ok(stream)) => {
                let _ = stream.set_nodelay(true);
                Ok(stream)
            }
            Ok(Err(e)) => Err(failed(e.to_string())),
            Err(_) => Err(failed(format!("no connection within {} s", self.cfg.connect_timeout.as_secs_f64()))),
        }
    }

    /// Waits `d` while taking frames from the handle and expiring reports. False: the handle is gone.
    async fn idle(&mut self, d: Duration) -> bool {
        let until = Instant::now() + d;
        loop {
            let wake = self.awaiting.iter().map(|a| a.deadline).min().map_or(until, |t| t.min(until));
            tokio::select! {
                m = self.rx.recv() => match m {
                    None => return false,
                    Some(ToTask::Send(frame)) => self.queue.push_back(frame),
                },
                _ = sleep_until(wake) => {
                    self.expire_reports();
                    if Instant::now() >= until {
                        return true;
                    }
                }
            }
        }
    }

    fn expire_reports(&mut self) {
        let now = Instant::now();
        while let Some(i) = self.awaiting.iter().position(|a| a.deadline <= now) {
            if let Some(a) = self.awaiting.remove(i) {
                self.fail(a.id, FailReason::ReportTimeout { waited_s: self.cfg.report_timeout.as_secs_f64() });
            }
        }
    }

    async fn write(&self, wr: &mut OwnedWriteHalf, cmd: &Command) -> Result<(), LinkFault> {
        self.shared.stats().commands += 1;
        match timeout(self.cfg.reply_timeout, wr.write_all(&cmd.encode())).await {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => Err(LinkFault::Closed { detail: format!("writing {}: {e}", cmd.summary()) }),
            Err(_) => Err(LinkFault::ReplyTimeout {
                command: format!("{} (still unwritten)", cmd.summary()),
                waited_s: self.cfg.reply_timeout.as_secs_f64(),
            }),
        }
    }

    /// One connection: returns why it ended and whether it got as far as the modem's address.
    async fn session(&mut self, stream: TcpStream) -> (End, bool) {
        let (mut rd, mut wr) = stream.into_split();
        let mut parser = ReplyParser::new();
        let mut buf = vec![0u8; 4096];
        let mut established = false;
        let mut busy_until: Option<Instant> = None;
        let cmd = Command::QueryAddress;
        if let Err(f) = self.write(&mut wr, &cmd).await {
            return (End::Fault(f), false);
        }
        let mut pending = Some(Pending {
            kind: PendingKind::Address,
            summary: cmd.summary(),
            deadline: Instant::now() + self.cfg.reply_timeout,
        });
        loop {
            let now = Instant::now();
            if busy_until.is_some_and(|t| t <= now) {
                busy_until = None;
            }
            let held = self.cfg.hold_while_awaiting_report && !self.awaiting.is_empty();
            if established
                && pending.is_none()
                && busy_until.is_none()
                && !held
                && let Some(head) = self.queue.front()
            {
                let flag = if head.ack { ImFlag::Ack } else { ImFlag::NoAck };
                let cmd = Command::SendIm { dst: head.dst, flag, data: head.data.clone() };
                self.in_flight = true;
                if let Err(f) = self.write(&mut wr, &cmd).await {
                    return (End::Fault(f), established);
                }
                pending = Some(Pending {
                    kind: PendingKind::SendIm,
                    summary: cmd.summary(),
                    deadline: Instant::now() + self.cfg.reply_timeout,
                });
            }
            let wake =
                [pending.as_ref().map(|p| p.deadline), busy_until, self.awaiting.iter().map(|a| a.deadline).min()]
                    .into_iter()
                    .flatten()
                    .min();
            tokio::select! {
                m = self.rx.recv() => match m {
                    None => return (End::HandleGone, established),
                    Some(ToTask::Send(frame)) => self.queue.push_back(frame),
                },
                r = rd.read(&mut buf) => match r {
                    Ok(0) => {
                        let detail = "the modem closed the connection".to_string();
                        return (End::Fault(LinkFault::Closed { detail }), established);
                    }
                    Err(e) => return (End::Fault(LinkFault::Closed { detail: e.to_string() }), established),
                    Ok(n) => {
                        parser.push(&buf[..n]);
                        while let Some(item) = parser.next_item() {
                            if let Err(f) = self.handle(item, &mut pending, &mut established, &mut busy_until) {
                                return (End::Fault(f), established);
                            }
                        }
                    }
                },
                _ = sleep_until(wake.unwrap_or(now)), if wake.is_some() => {
                    let now = Instant::now();
                    if let Some(p) = &pending
                        && p.deadline <= now
                    {
                        let fault = LinkFault::ReplyTimeout {
                            command: p.summary.clone(),
                            waited_s: self.cfg.reply_timeout.as_secs_f64(),
                        };
                        return (End::Fault(fault), established);
                    }
                    self.expire_reports();
                }
            }
        }
    }

    /// Handles one item of the modem's output. An error ends the connection.
    fn handle(
        &mut self,
        item: Result<Incoming, CodecError>,
        pending: &mut Option<Pending>,
        established: &mut bool,
        busy_until: &mut Option<Instant>,
    ) -> Result<(), LinkFault> {
        let item = match item {
            Ok(item) => item,
            Err(e) => {
                let fault = LinkFault::Garbled { line: e.line().to_string(), detail: e.to_string() };
                // With a command in flight the garbled line may be its reply: the state is unknown, so
                // reconnect. Otherwise it was a notification: name it and go on.
                if pending.is_some() {
                    return Err(fault);
                }
                self.anomaly(fault);
                return Ok(());
            }
        };
        match item {
            Incoming::Reply(reply) => {
                let Some(p) = pending.take() else {
                    self.anomaly(LinkFault::Unexpected {
                        line: reply_line(&reply),
                        detail: "a reply with no command in flight".to_string(),
                    });
                    return Ok(());
                };
                match p.kind {
                    PendingKind::Address => self.on_address(reply, established),
                    PendingKind::SendIm => self.on_sendim(reply, busy_until),
                }
            }
            Incoming::Notification(n) => {
                self.on_notification(n);
                Ok(())
            }
        }
    }

    fn on_address(&mut self, reply: Reply, established: &mut bool) -> Result<(), LinkFault> {
        let address = match &reply {
            Reply::Value(v) => v.trim().parse::<u8>().ok(),
            _ => None,
        };
        let Some(address) = address else {
            return Err(LinkFault::Garbled {
                line: reply_line(&reply),
                detail: "expected the modem's address (0..=255) in answer to AT?AL".to_string(),
            });
        };
        *established = true;
        self.down_reported = false;
        self.shared.address.store(u32::from(address), Ordering::Relaxed);
        self.shared.stats().connects += 1;
        if let Some(ready) = self.ready.take() {
            let _ = ready.try_send(Ok(u16::from(address)));
        }
        self.emit(ModemEvent::Connected { at: 0.0, address: u16::from(address) });
        Ok(())
    }

    fn on_sendim(&mut self, reply: Reply, busy_until: &mut Option<Instant>) -> Result<(), LinkFault> {
        if let Reply::Value(v) = &reply {
            return Err(LinkFault::Garbled {
                line: v.clone(),
                detail: "expected OK, ERROR or BUSY in answer to AT*SENDIM".to_string(),
            });
        }
        self.in_flight = false;
        match reply {
            Reply::Ok => {
                if let Some(frame) = self.queue.pop_front() {
                    if frame.ack {
                        let deadline = Instant::now() + self.cfg.report_timeout;
                        self.awaiting.push_back(Awaiting { id: frame.id, dst: frame.dst, deadline });
                    } else {
                        self.emit(ModemEvent::Sent { id: frame.id, at: 0.0 });
                    }
                }
            }
            Reply::Error(reason) => {
                if let Some(frame) = self.queue.pop_front() {
                    self.fail(frame.id, FailReason::Rejected { reply: format!("ERROR {reason}") });
                }
            }
            Reply::Busy(reason) => {
                self.shared.stats().busy_replies += 1;
                let reply = format!("BUSY {reason}");
                let give_up = match self.queue.front_mut() {
                    Some(head) => {
                        head.busy += 1;
                        head.busy >= self.cfg.max_busy
                    }
                    None => false,
                };
                if give_up {
                    if let Some(frame) = self.queue.pop_front() {
                        self.fail(frame.id, FailReason::Busy { replies: frame.busy, reply });
                    }
                } else {
                    *busy_until = Some(Instant::now() + self.cfg.busy_retry);
                }
            }
            Reply::Value(_) => {}
        }
        Ok(())
    }

    fn on_notification(&mut self, n: Notification) {
        let report = |dst: u8, what: &str| LinkFault::Unexpected {
            line: format!("{what},{dst}"),
            detail: "a delivery report that matches no frame awaiting one".to_string(),
        };
        match n {
            Notification::Recv(frame) => self.emit(ModemEvent::Received(received(frame))),
            Notification::DeliveredIm { dst } => match self.take_awaiting(dst) {
                Some(id) => self.emit(ModemEvent::Delivered { id, at: 0.0 }),
                None => self.anomaly(report(dst, "DELIVEREDIM")),
            },
            Notification::FailedIm { dst } => match self.take_awaiting(dst) {
                Some(id) => self.fail(id, FailReason::NotAcknowledged),
                None => self.anomaly(report(dst, "FAILEDIM")),
            },
            Notification::CanceledIm { dst } => match self.take_awaiting(dst) {
                Some(id) => self.fail(id, FailReason::Canceled),
                None => self.anomaly(report(dst, "CANCELEDIM")),
            },
            Notification::AsyncError(reason) => self.anomaly(LinkFault::ModemError { line: format!("ERROR {reason}") }),
            Notification::Other { keyword, .. } => {
                let mut stats = self.shared.stats();
                stats.skipped += 1;
                *stats.skipped_by_keyword.entry(keyword).or_insert(0) += 1;
            }
        }
    }

    /// The oldest frame to `dst` awaiting its report.
    fn take_awaiting(&mut self, dst: u8) -> Option<FrameId> {
        let i = self.awaiting.iter().position(|a| a.dst == dst)?;
        self.awaiting.remove(i).map(|a| a.id)
    }
}

fn reply_line(reply: &Reply) -> String {
    let bytes = Incoming::Reply(reply.clone()).encode();
    String::from_utf8_lossy(&bytes).trim_end().to_string()
}

fn received(f: RecvFrame) -> Received {
    Received {
        src: u16::from(f.src),
        dst: u16::from(f.dst),
        at: 0.0,
        meta: RxMeta {
            rssi_db: Some(f64::from(f.rssi)),
            integrity: Some(f64::from(f.integrity)),
            propagation_time_s: f.propagation_us.map(|us| us as f64 * 1e-6),
            relative_velocity_mps: Some(f.velocity),
            duration_s: f.duration_us.map(|us| us as f64 * 1e-6),
            ack_requested: f.flag.map(|flag| flag == ImFlag::Ack),
        },
        payload: f.data,
    }
}
