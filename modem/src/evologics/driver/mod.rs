//! [`EvoLogicsModem`]: the [`Modem`] for an EvoLogics S2C modem, its I/O on a background tokio task.
//!
//! The task connects, asks the modem's address (`AT?AL`), then hands queued frames to the modem one at a time
//! as `AT*SENDIM`, waiting for each reply (`OK`, `ERROR`, `BUSY`) up to [`DriverConfig::reply_timeout`].
//! A garbled reply, a reply timeout or a broken connection ends the connection: the driver reports
//! [`ModemEvent::Disconnected`] naming the fault, reconnects with exponential backoff and sends again the frame
//! whose command was in flight (it had not been accepted); after [`DriverConfig::max_attempts`] such attempts
//! the frame fails with [`FailReason::GaveUp`]. Frames the modem accepted with `ack` wait for their
//! `DELIVEREDIM`/`FAILEDIM` (across reconnections) up to [`DriverConfig::report_timeout`], then fail with
//! [`FailReason::ReportTimeout`].
//!
//! Here: the configuration, the errors and the handle ([`EvoLogicsModem`], the [`Modem`] impl and the mapping
//! of event times to the caller's clock); `task`: the background task (connection, commands, replies).

mod task;

use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, mpsc as std_mpsc};
use std::time::{Duration, Instant as StdInstant};

use tokio::runtime::Handle;
use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use tokio::time::Instant;

use super::codec::MAX_IM_PAYLOAD;
use super::url::Endpoint;
use crate::{BROADCAST, FailReason, FrameId, LinkFault, Modem, ModemError, ModemEvent};
use task::{Frame, Stamped, Task, ToTask};

/// How the driver talks to the modem and how it handles failures.
#[derive(Debug, Clone, PartialEq)]
pub struct DriverConfig {
    /// Where the modem's AT interface listens.
    pub endpoint: Endpoint,
    /// Ask for delivery acknowledgements of unicast frames (`ack`; broadcasts are always `noack`). Default on.
    pub ack: bool,
    /// Longest wait for the TCP connection. Default 5 s.
    pub connect_timeout: Duration,
    /// Longest wait for the reply to a command. Default 5 s.
    pub reply_timeout: Duration,
    /// Longest wait for the delivery report of a frame the modem accepted with `ack`. Default 60 s.
    pub report_timeout: Duration,
    /// First wait before reconnecting; doubled after each failed attempt. Default 0.2 s.
    pub backoff_initial: Duration,
    /// Longest wait before reconnecting. Default 10 s.
    pub backoff_max: Duration,
    /// Times a frame's command may be cut short by a link fault before the frame fails. Default 3.
    pub max_attempts: u32,
    /// Wait after a `BUSY` reply before trying the frame again. Default 1 s.
    pub busy_retry: Duration,
    /// `BUSY` replies a frame may get before it fails. Default 30.
    pub max_busy: u32,
    /// Hold further frames while one sent with `ack` awaits its report (the modem handles one instant
    /// message at a time). Default on.
    pub hold_while_awaiting_report: bool,
    /// Most frames pending at once. Default 256.
    pub queue_capacity: usize,
}

impl DriverConfig {
    /// The defaults for a modem at `endpoint`.
    pub fn new(endpoint: Endpoint) -> Self {
        DriverConfig {
            endpoint,
            ack: true,
            connect_timeout: Duration::from_secs(5),
            reply_timeout: Duration::from_secs(5),
            report_timeout: Duration::from_secs(60),
            backoff_initial: Duration::from_millis(200),
            backoff_max: Duration::from_secs(10),
            max_attempts: 3,
            busy_retry: Duration::from_secs(1),
            max_busy: 30,
            hold_while_awaiting_report: true,
            queue_capacity: 256,
        }
    }
}

/// Why the driver could not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DriverError {
    /// The first connection failed.
    #[error(
        "could not bring up the modem at {endpoint}: {fault}; check the URL, that the modem is powered and \
         reachable, and that its AT interface listens on that port"
    )]
    Connect {
        /// Where.
        endpoint: String,
        /// What went wrong.
        fault: LinkFault,
    },
    /// [`EvoLogicsModem::connect_blocking`] was called on a runtime thread.
    #[error("connect_blocking was called inside a tokio runtime: use `EvoLogicsModem::connect(config).await` there")]
    InsideRuntime,
    /// The runtime stopped before the first connection.
    #[error("the tokio runtime shut down before the modem at {endpoint} was connected")]
    Stopped {
        /// Where.
        endpoint: String,
    },
}

/// Counters of what the driver saw, for logs and tests.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DriverStats {
    /// Connections that got as far as the modem's address.
    pub connects: u64,
    /// Connection attempts that failed.
    pub connect_failures: u64,
    /// Connections ended by a link fault.
    pub session_faults: u64,
    /// Commands written.
    pub commands: u64,
    /// `BUSY` replies.
    pub busy_replies: u64,
    /// Anomalies reported.
    pub anomalies: u64,
    /// Notifications read and not interpreted (`SENDSTART`, `RECVEND`, unknown keywords, …).
    pub skipped: u64,
    /// The same, by keyword.
    pub skipped_by_keyword: BTreeMap<String, u64>,
}

struct Shared {
    address: AtomicU32,
    stats: Mutex<DriverStats>,
}

impl Shared {
    fn stats(&self) -> MutexGuard<'_, DriverStats> {
        self.stats.lock().unwrap_or_else(|e| e.into_inner())
    }
}

fn set_at(ev: &mut ModemEvent, t: f64) {
    match ev {
        ModemEvent::Received(r) => r.at = t,
        ModemEvent::Delivered { at, .. }
        | ModemEvent::Sent { at, .. }
        | ModemEvent::Failed { at, .. }
        | ModemEvent::Connected { at, .. }
        | ModemEvent::Disconnected { at, .. }
        | ModemEvent::Anomaly { at, .. } => *at = t,
    }
}

/// An EvoLogics S2C modem reached over TCP: a [`Modem`] whose I/O runs on a background tokio task.
///
/// Event times: the task stamps each event with the monotonic clock; [`Modem::poll`] maps the stamp to the
/// caller's clock through the latest `send`/`poll` call (assuming the caller's clock runs at wall-clock rate
/// in between), clamped so that times never go back and never pass `now`.
pub struct EvoLogicsModem {
    endpoint: Endpoint,
    to_task: mpsc::UnboundedSender<ToTask>,
    events: mpsc::UnboundedReceiver<Stamped>,
    shared: Arc<Shared>,
    task: JoinHandle<()>,
    ack: bool,
    queue_capacity: usize,
    next_id: u64,
    pending: BTreeSet<FrameId>,
    /// The latest (caller's time, monotonic time) pair.
    clock: Option<(f64, StdInstant)>,
    last_at: f64,
}

impl EvoLogicsModem {
    fn start(config: DriverConfig, runtime: &Handle) -> (Self, std_mpsc::Receiver<Result<u16, LinkFault>>) {
        let (to_task, rx) = mpsc::unbounded_channel();
        let (tx, events) = mpsc::unbounded_channel();
        // Capacity 1 and a single send: the task never blocks on it.
        let (ready, ready_rx) = std_mpsc::sync_channel(1);
        let shared = Arc::new(Shared { address: AtomicU32::new(0), stats: Mutex::new(DriverStats::default()) });
        let task = Task::new(config.clone(), rx, tx, Arc::clone(&shared), ready);
        let task = runtime.spawn(task.run());
        let modem = EvoLogicsModem {
            endpoint: config.endpoint,
            to_task,
            events,
            shared,
            task,
            ack: config.ack,
            queue_capacity: config.queue_capacity,
            next_id: 0,
            pending: BTreeSet::new(),
            clock: None,
            last_at: f64::NEG_INFINITY,
        };
        (modem, ready_rx)
    }

    /// The longest the constructors wait: a connection attempt and the reply to `AT?AL`, plus a margin.
    fn first_wait(config: &DriverConfig) -> Duration {
        config.connect_timeout + config.reply_timeout + Duration::from_secs(1)
    }

    fn started(
        self,
        outcome: Result<Result<u16, LinkFault>, std_mpsc::RecvTimeoutError>,
        waited: Duration,
    ) -> Result<Self, DriverError> {
        let endpoint = self.endpoint.to_string();
        match outcome {
            Ok(Ok(_)) => Ok(self),
            Ok(Err(fault)) => Err(DriverError::Connect { endpoint, fault }),
            Err(std_mpsc::RecvTimeoutError::Timeout) => {
                let detail = format!("no address from the modem within {} s", waited.as_secs_f64());
                Err(DriverError::Connect {
                    endpoint: endpoint.clone(),
                    fault: LinkFault::ConnectFailed { endpoint, detail },
                })
            }
            Err(std_mpsc::RecvTimeoutError::Disconnected) => Err(DriverError::Stopped { endpoint }),
        }
    }

    /// Connects (on the current tokio runtime) and waits until the modem has told its address (at most the
    /// connect and reply timeouts plus 1 s). The first [`ModemEvent::Connected`] is among the first events
    /// polled.
    pub async fn connect(config: DriverConfig) -> Result<Self, DriverError> {
        let waited = Self::first_wait(&config);
        let (modem, ready) = Self::start(config, &Handle::current());
        let deadline = Instant::now() + waited;
        let outcome = loop {
            match ready.try_recv() {
                Ok(r) => break Ok(r),
                Err(std_mpsc::TryRecvError::Disconnected) => break Err(std_mpsc::RecvTimeoutError::Disconnected),
                Err(std_mpsc::TryRecvError::Empty) if Instant::now() >= deadline => {
                    break Err(std_mpsc::RecvTimeoutError::Timeout);
                }
                Err(std_mpsc::TryRecvError::Empty) => tokio::time::sleep(Duration::from_millis(5)).await,
            }
        };
        modem.started(outcome, waited)
    }

    /// Like [`EvoLogicsModem::connect`], from synchronous code: the task runs on `runtime`, this thread
    /// waits. Refused ([`DriverError::InsideRuntime`]) on a runtime thread.
    pub fn connect_blocking(config: DriverConfig, runtime: &Handle) -> Result<Self, DriverError> {
        if Handle::try_current().is_ok() {
            return Err(DriverError::InsideRuntime);
        }
        let waited = Self::first_wait(&config);
        let (modem, ready) = Self::start(config, runtime);
        let outcome = ready.recv_timeout(waited);
        modem.started(outcome, waited)
    }

    /// Where the modem is.
    pub fn endpoint(&self) -> &Endpoint {
        &self.endpoint
    }

    /// What the driver has counted so far.
    pub fn stats(&self) -> DriverStats {
        self.shared.stats().clone()
    }

    fn sync_clock(&mut self, now: f64) {
        if now.is_finite() {
            self.clock = Some((now, StdInstant::now()));
        }
    }
}

impl Drop for EvoLogicsModem {
    fn drop(&mut self) {
        self.task.abort();
    }
}

impl Modem for EvoLogicsModem {
    fn address(&self) -> u16 {
        u16::try_from(self.shared.address.load(Ordering::Relaxed)).unwrap_or(0)
    }

    fn send(&mut self, now: f64, dst: u16, payload: &[u8]) -> Result<FrameId, ModemError> {
        if !now.is_finite() {
            return Err(ModemError::InvalidTime(now));
        }
        if payload.is_empty() {
            return Err(ModemError::EmptyPayload);
        }
        if payload.len() > MAX_IM_PAYLOAD {
            return Err(ModemError::PayloadTooLarge { len: payload.len(), max: MAX_IM_PAYLOAD });
        }
        let Ok(wire_dst) = u8::try_from(dst) else {
            return Err(ModemError::InvalidAddress { dst, max: 255 });
        };
        if self.pending.len() >= self.queue_capacity {
            return Err(ModemError::QueueFull { capacity: self.queue_capacity });
        }
        let id = FrameId(self.next_id);
        let ack = self.ack && dst != BROADCAST;
        let frame = Frame::new(id, wire_dst, payload.to_vec(), ack);
        self.to_task.send(ToTask::Send(frame)).map_err(|_| ModemError::Closed)?;
        self.next_id += 1;
        self.pending.insert(id);
        self.sync_clock(now);
        Ok(id)
    }

    fn poll(&mut self, now: f64) -> Vec<ModemEvent> {
        let hi = if now.is_finite() { now.max(self.last_at) } else { self.last_at };
        let mut out = Vec::new();
        let mut stopped = false;
        loop {
            let (stamp, mut ev) = match self.events.try_recv() {
                Ok(item) => item,
                Err(mpsc::error::TryRecvError::Empty) => break,
                Err(mpsc::error::TryRecvError::Disconnected) => {
                    stopped = true;
                    break;
                }
            };
            let t = match self.clock {
                Some((t0, w0)) => t0 + stamp.saturating_duration_since(w0).as_secs_f64(),
                None => hi,
            };
            let t = t.max(self.last_at).min(hi);
            self.last_at = t;
            set_at(&mut ev, t);
            if let Some(id) = ev.terminal() {
                self.pending.remove(&id);
            }
            out.push(ev);
        }
        if stopped && !self.pending.is_empty() {
            // The task is gone (its runtime shut down): its frames will never be settled otherwise.
            let t = hi.max(self.last_at);
            for id in std::mem::take(&mut self.pending) {
                let last = LinkFault::Closed { detail: "the driver's task stopped (its runtime shut down)".into() };
                out.push(ModemEvent::Failed { id, at: t, reason: FailReason::GaveUp { attempts: 0, last } });
            }
        }
        self.sync_clock(now);
        out
    }

    fn max_payload(&self) -> usize {
        MAX_IM_PAYLOAD
    }

    fn pending(&self) -> usize {
        self.pending.len()
    }
}
