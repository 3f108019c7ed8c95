//! A simulator of several EvoLogics modems speaking the AT protocol on loopback TCP, with fault injection.
//!
//! Each connection is one modem with an address. [`Sim::endpoint`] is a shared listener that gives each new
//! connection the first address of [`SimConfig::addresses`] not currently connected (by default 1, 2, 3, …
//! in connection order); [`Sim::endpoint_for`] is a listener of its own for each configured address (a new
//! connection there replaces an older one of the same address), which keeps a modem's address across the
//! driver's reconnections.
//!
//! Protocol: `AT?AL` answers the address; `AT*SENDIM,<len>,<dst>,<flag>,<data>` answers `OK` (then
//! `SENDSTART`), and after [`SimConfig::delay`] writes `RECVSTART`, `RECVEND` and `RECVIM` to the destination
//! (to every other connected modem for 255) and, for `ack`, `DELIVEREDIM,<dst>` to the sender (`FAILEDIM` when
//! the destination is not connected or the delivery was dropped), with `SENDEND`. Any other command answers
//! `ERROR UNSUPPORTED COMMAND`; a command that does not parse answers `ERROR WRONG FORMAT`.
//!
//! Faults ([`Fault`], injected per address with [`Sim::inject`], consumed in order) and a seeded,
//! deterministic fraction of dropped deliveries ([`SimConfig::drop_fraction`]).
//!
//! The simulator reads the commands and writes its lines with its own reading of the S2C grammar
//! ([`at`]), never with the driver's codec: a framing bug shared by both would pass every driver test.

pub mod at;

use std::collections::{BTreeMap, VecDeque};
use std::net::SocketAddr;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::mpsc;
use tokio::task::AbortHandle;

use super::url::Endpoint;
use at::{Flag, HostCommand, HostReader, IM_PAYLOAD_MAX, RecvIm};

/// How the simulated modems behave.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// The modems' addresses, in the order the shared listener hands them out. Default 1..=8.
    pub addresses: Vec<u8>,
    /// Time from `OK` to the delivery (and its report). Default 20 ms.
    pub delay: Duration,
    /// Fraction of deliveries (per destination) dropped, drawn from `seed`, the sender, the destination and
    /// the sender's message count, so the same sequence of commands drops the same deliveries. Default 0.
    pub drop_fraction: f64,
    /// Seed of the drops.
    pub seed: u64,
    /// Write `SENDSTART`/`SENDEND`/`RECVSTART`/`RECVEND` notifications. Default on.
    pub notifications: bool,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            addresses: (1..=8).collect(),
            delay: Duration::from_millis(20),
            drop_fraction: 0.0,
            seed: 0,
            notifications: true,
        }
    }
}

/// A fault to inject into one modem's next command(s).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Fault {
    /// Answer the next command with a garbled (non-text) line instead of executing it.
    GarbleNextReply,
    /// Do not answer, nor execute, the next command (the driver's reply timeout fires).
    SilentNextReply,
    /// Answer the next `AT*SENDIM` with `BUSY delivering data to address <dst>` instead of executing it.
    BusyNextSend,
    /// Answer the next `AT*SENDIM` with `ERROR <reason>` instead of executing it.
    RejectNextSend(String),
    /// Execute the next `AT*SENDIM` but never write its delivery report.
    LoseNextReport,
    /// Answer `after` more commands normally, then close the connection when the next one arrives (without
    /// executing it).
    DropConnection {
        /// Commands answered before the drop.
        after: u32,
    },
}

/// What the simulator counted.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SimStats {
    /// Connections accepted.
    pub connections: u64,
    /// Connections refused (no free address).
    pub refused: u64,
    /// Commands received.
    pub commands: u64,
    /// Commands that did not parse.
    pub command_errors: u64,
    /// `AT*SENDIM` commands executed.
    pub sends: u64,
    /// `RECVIM` lines written (one per receiving modem).
    pub deliveries: u64,
    /// Deliveries dropped by [`SimConfig::drop_fraction`].
    pub dropped: u64,
    /// `DELIVEREDIM` lines written.
    pub delivered_reports: u64,
    /// `FAILEDIM` lines written.
    pub failed_reports: u64,
    /// Reports not written (lost by fault, or the sender was not connected).
    pub lost_reports: u64,
    /// Replies garbled by fault.
    pub garbled: u64,
    /// Commands swallowed by fault.
    pub silenced: u64,
    /// `BUSY` replies by fault.
    pub busy: u64,
    /// `ERROR` replies by fault.
    pub rejected: u64,
    /// Connections closed by the simulator (fault or [`Sim::disconnect`]).
    pub drops: u64,
}

enum Out {
    Bytes(Vec<u8>),
    Close,
}

struct Conn {
    id: u64,
    tx: mpsc::UnboundedSender<Out>,
}

struct State {
    cfg: SimConfig,
    conns: BTreeMap<u8, Conn>,
    faults: BTreeMap<u8, VecDeque<Fault>>,
    /// `AT*SENDIM` executed per sender, for the drop draws.
    seq: BTreeMap<u8, u64>,
    stats: SimStats,
    next_id: u64,
    tasks: Vec<AbortHandle>,
}

impl State {
    fn write(&self, address: u8, bytes: Vec<u8>) -> bool {
        self.conns.get(&address).is_some_and(|c| c.tx.send(Out::Bytes(bytes)).is_ok())
    }

    fn line(&self, address: u8, line: &str) -> bool {
        self.write(address, at::line(line))
    }
}

type Shared = Arc<Mutex<State>>;

fn lock(state: &Shared) -> MutexGuard<'_, State> {
    state.lock().unwrap_or_else(|e| e.into_inner())
}

/// How a listener assigns addresses.
#[derive(Clone, Copy)]
enum Assign {
    /// The first configured address not connected.
    FirstFree,
    /// Always this one.
    Fixed(u8),
}

/// The simulator: its listeners and modems run on the tokio runtime it was started on, until it is dropped.
pub struct Sim {
    shared_addr: SocketAddr,
    own_addrs: BTreeMap<u8, SocketAddr>,
    state: Shared,
}

impl Sim {
    /// Binds the listeners on 127.0.0.1 (ports chosen by the system) and starts accepting.
    pub async fn start(config: SimConfig) -> std::io::Result<Sim> {
        let addresses = config.addresses.clone();
        let state: Shared = Arc::new(Mutex::new(State {
            cfg: config,
            conns: BTreeMap::new(),
            faults: BTreeMap::new(),
            seq: BTreeMap::new(),
            stats: SimStats::default(),
            next_id: 0,
            tasks: Vec::new(),
        }));
        let shared = TcpListener::bind("127.0.0.1:0").await?;
        let shared_addr = shared.local_addr()?;
        let mut listeners = vec![(shared, Assign::FirstFree)];
        let mut own_addrs = BTreeMap::new();
        for a in addresses {
            let l = TcpListener::bind("127.0.0.1:0").await?;
            own_addrs.insert(a, l.local_addr()?);
            listeners.push((l, Assign::Fixed(a)));
        }
        for (listener, assign) in listeners {
            let task = tokio::spawn(accept_loop(listener, assign, Arc::clone(&state)));
            lock(&state).tasks.push(task.abort_handle());
        }
        Ok(Sim { shared_addr, own_addrs, state })
    }

    /// The shared listener: connections get addresses in connection order.
    pub fn endpoint(&self) -> Endpoint {
        Endpoint::new(self.shared_addr.ip().to_string(), self.shared_addr.port())
    }

    /// The listener of the modem with this address (`None` if it is not configured).
    pub fn endpoint_for(&self, address: u8) -> Option<Endpoint> {
        self.own_addrs.get(&address).map(|a| Endpoint::new(a.ip().to_string(), a.port()))
    }

    /// Queues a fault for the modem with this address (kept across its reconnections, consumed in order).
    pub fn inject(&self, address: u8, fault: Fault) {
        lock(&self.state).faults.entry(address).or_default().push_back(fault);
    }

    /// Faults injected and not yet consumed, for this address.
    pub fn faults_left(&self, address: u8) -> usize {
        lock(&self.state).faults.get(&address).map_or(0, VecDeque::len)
    }

    /// Closes the connection of this modem, if any (true if there was one).
    pub fn disconnect(&self, address: u8) -> bool {
        let mut st = lock(&self.state);
        let closed = st.conns.remove(&address).is_some_and(|c| c.tx.send(Out::Close).is_ok());
        if closed {
            st.stats.drops += 1;
        }
        closed
    }

    /// Addresses currently connected.
    pub fn connected(&self) -> Vec<u8> {
        lock(&self.state).conns.keys().copied().collect()
    }

    /// What the simulator has counted so far.
    pub fn stats(&self) -> SimStats {
        lock(&self.state).stats.clone()
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        let mut st = lock(&self.state);
        for t in st.tasks.drain(..) {
            t.abort();
        }
        st.conns.clear();
    }
}

async fn accept_loop(listener: TcpListener, assign: Assign, state: Shared) {
    loop {
        let Ok((stream, _)) = listener.accept().await else {
            // Accept errors (e.g. too many open files) are transient: try again shortly.
            tokio::time::sleep(Duration::from_millis(10)).await;
            continue;
        };
        let _ = stream.set_nodelay(true);
        let (tx, rx) = mpsc::unbounded_channel();
        let mut st = lock(&state);
        let address = match assign {
            Assign::Fixed(a) => Some(a),
            Assign::FirstFree => st.cfg.addresses.iter().copied().find(|a| !st.conns.contains_key(a)),
        };
        let Some(address) = address else {
            st.stats.refused += 1;
            continue;
        };
        st.stats.connections += 1;
        let id = st.next_id;
        st.next_id += 1;
        if let Some(old) = st.conns.insert(address, Conn { id, tx }) {
            let _ = old.tx.send(Out::Close);
        }
        let task = tokio::spawn(serve(stream, address, id, rx, Arc::clone(&state)));
        st.tasks.push(task.abort_handle());
        st.tasks.retain(|t| !t.is_finished());
    }
}

/// One modem's connection.
async fn serve(stream: TcpStream, address: u8, id: u64, mut rx: mpsc::UnboundedReceiver<Out>, state: Shared) {
    let (mut rd, mut wr) = stream.into_split();
    let mut parser = HostReader::default();
    let mut buf = vec![0u8; 4096];
    'conn: loop {
        tokio::select! {
            out = rx.recv() => match out {
                Some(Out::Bytes(b)) => {
                    if wr.write_all(&b).await.is_err() {
                        break 'conn;
                    }
                }
                Some(Out::Close) | None => break 'conn,
            },
            r = rd.read(&mut buf) => match r {
                Ok(0) | Err(_) => break 'conn,
                Ok(n) => {
                    parser.feed(&buf[..n]);
                    while let Some(cmd) = parser.next_command() {
                        if !command(&state, address, id, cmd) {
                            break 'conn;
                        }
                    }
                }
            },
        }
    }
    // Writes queued before a close (e.g. a reply, then the drop) are flushed first by the channel's order;
    // anything after is discarded with the connection.
    let mut st = lock(&state);
    if st.conns.get(&address).is_some_and(|c| c.id == id) {
        st.conns.remove(&address);
    }
}

/// Executes one command from `address`; false: close the connection.
fn command(state: &Shared, address: u8, id: u64, cmd: HostCommand) -> bool {
    let mut st = lock(state);
    if st.conns.get(&address).is_none_or(|c| c.id != id) {
        // Replaced by a newer connection.
        return false;
    }
    st.stats.commands += 1;
    let is_send = matches!(cmd, HostCommand::SendIm { .. });
    // The fault that applies to this command, if any.
    let mut fault = None;
    if let Some(queue) = st.faults.get_mut(&address)
        && let Some(front) = queue.front_mut()
    {
        match front {
            Fault::DropConnection { after } if *after > 0 => *after -= 1,
            Fault::GarbleNextReply | Fault::SilentNextReply | Fault::DropConnection { .. } => fault = queue.pop_front(),
            Fault::BusyNextSend | Fault::RejectNextSend(_) | Fault::LoseNextReport if is_send => {
                fault = queue.pop_front();
            }
            _ => {}
        }
    }
    match fault {
        Some(Fault::GarbleNextReply) => {
            st.stats.garbled += 1;
            st.write(address, b"\x15\xfeOK\x00?\r\n".to_vec());
            return true;
        }
        Some(Fault::SilentNextReply) => {
            st.stats.silenced += 1;
            return true;
        }
        Some(Fault::DropConnection { .. }) => {
            st.stats.drops += 1;
            st.conns.remove(&address);
            return false;
        }
        _ => {}
    }
    match cmd {
        HostCommand::Malformed => {
            st.stats.command_errors += 1;
            st.line(address, "ERROR WRONG FORMAT");
        }
        HostCommand::QueryAddress => {
            st.line(address, &address.to_string());
        }
        HostCommand::Unsupported => {
            st.line(address, "ERROR UNSUPPORTED COMMAND");
        }
        HostCommand::SendIm { dst, flag, data } => {
            match &fault {
                Some(Fault::BusyNextSend) => {
                    st.stats.busy += 1;
                    st.line(address, &format!("BUSY delivering data to address {dst}"));
                    return true;
                }
                Some(Fault::RejectNextSend(reason)) => {
                    st.stats.rejected += 1;
                    st.line(address, &format!("ERROR {reason}"));
                    return true;
                }
                _ => {}
            }
            if data.len() > IM_PAYLOAD_MAX {
                st.line(address, "ERROR WRONG FORMAT");
                return true;
            }
            st.stats.sends += 1;
            let seq = {
                let s = st.seq.entry(address).or_insert(0);
                *s += 1;
                *s
            };
            st.line(address, "OK");
            let duration_us = airtime_us(data.len());
            if st.cfg.notifications {
                st.line(address, &format!("SENDSTART,{dst},im,{duration_us},0"));
            }
            let delivery = Delivery {
                src: address,
                dst,
                flag,
                data,
                seq,
                duration_us,
                lose_report: fault == Some(Fault::LoseNextReport),
            };
            let delay = st.cfg.delay;
            let task = tokio::spawn(deliver(Arc::clone(state), delay, delivery));
            st.tasks.retain(|t| !t.is_finished());
            st.tasks.push(task.abort_handle());
        }
    }
    true
}

/// An instant message on its way.
struct Delivery {
    src: u8,
    dst: u8,
    flag: Flag,
    data: Vec<u8>,
    seq: u64,
    duration_us: u64,
    lose_report: bool,
}

/// A plausible instant-message duration: 0.4 s plus 10 ms per byte (µs).
fn airtime_us(len: usize) -> u64 {
    400_000 + 10_000 * len as u64
}

async fn deliver(state: Shared, delay: Duration, d: Delivery) {
    tokio::time::sleep(delay).await;
    let mut st = lock(&state);
    let receivers: Vec<u8> = if d.dst == 255 {
        st.conns.keys().copied().filter(|&a| a != d.src).collect()
    } else if d.dst != d.src && st.conns.contains_key(&d.dst) {
        vec![d.dst]
    } else {
        Vec::new()
    };
    let (rssi, integrity) = (-50, 180);
    let mut delivered = false;
    for r in receivers {
        if st.cfg.drop_fraction > 0.0 && unit(st.cfg.seed, d.src, r, d.seq) < st.cfg.drop_fraction {
            st.stats.dropped += 1;
            continue;
        }
        if st.cfg.notifications {
            st.line(r, "RECVSTART");
            st.line(r, &format!("RECVEND,{},{},{rssi},{integrity}", d.seq * 1_000_000, d.duration_us));
        }
        let frame = RecvIm {
            src: d.src,
            dst: d.dst,
            flag: d.flag,
            duration_us: d.duration_us,
            rssi,
            integrity,
            velocity: 0.0,
            data: &d.data,
        };
        if st.write(r, frame.bytes()) {
            st.stats.deliveries += 1;
            delivered = true;
        }
    }
    if st.cfg.notifications {
        st.line(d.src, &format!("SENDEND,{},im,{},{}", d.dst, d.seq * 1_000_000, d.duration_us));
    }
    if d.flag == Flag::Ack && d.dst != 255 {
        if d.lose_report || !st.write(d.src, at::delivery_report(d.dst, delivered)) {
            st.stats.lost_reports += 1;
        } else if delivered {
            st.stats.delivered_reports += 1;
        } else {
            st.stats.failed_reports += 1;
        }
    }
}

/// A uniform draw in [0, 1) from the seed and the delivery (SplitMix64).
fn unit(seed: u64, src: u8, dst: u8, seq: u64) -> f64 {
    let mut z = seed ^ (u64::from(src) << 56) ^ (u64::from(dst) << 48) ^ seq;
    for _ in 0..2 {
        z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
    }
    (z >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drop_draws_are_uniform_and_deterministic() {
        let draws: Vec<f64> = (0..2000).map(|s| unit(7, 1, 2, s)).collect();
        assert_eq!(draws, (0..2000).map(|s| unit(7, 1, 2, s)).collect::<Vec<_>>());
        assert!(draws.iter().all(|&u| (0.0..1.0).contains(&u)));
        let below = draws.iter().filter(|&&u| u < 0.3).count();
        assert!((500..700).contains(&below), "{below} of 2000 below 0.3");
        assert_ne!(unit(7, 1, 2, 0), unit(8, 1, 2, 0));
        assert_ne!(unit(7, 1, 2, 0), unit(7, 1, 3, 0));
    }
}
