//! The live view on sockets: a subscriber on `auvtb/<team>/**` whose callback hands each sample to a hub
//! thread through an unbounded channel (the session's receive path never waits on the view), the hub
//! deriving the channels and messages ([`Feed`]) and queueing each for the clients subscribed to its
//! channel, and one task per WebSocket client that sends what its queue holds and reads its subscriptions.
//!
//! A client never holds up the run: its queue ([`Backlog`]) is bounded, the oldest frames dropped when it
//! is full, and the drops of every client are reported on stderr when the server stops. A client message
//! that is not valid (not JSON, an op this server does not take, a channel not advertised) is answered with
//! a `status` warning, counted and otherwise ignored.

use super::{Backlog, ClientOp, Event, Feed, Frame, Outgoing, StatusLevel, Subscriptions};
use super::{CLIENT_QUEUE, SUBPROTOCOL, advertise, message_data, parse_client, server_info, status};
use anyhow::{Result, anyhow};
use auv_plant::wire::TeamId;
use futures_util::{SinkExt, StreamExt};
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;
use tokio::sync::{Notify, mpsc, watch};
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::http::{HeaderValue, StatusCode};
use tokio_tungstenite::tungstenite::protocol::WebSocketConfig;

/// How long a stopping server gives its clients to take what is still queued before it closes them.
pub const CLOSE_GRACE: Duration = Duration::from_secs(3);
/// The largest client message read (a subscription list); a larger one ends that client's connection.
pub const MAX_CLIENT_MESSAGE: usize = 1 << 20;
/// How many queued messages a client's task sends before it flushes the socket.
const BATCH: usize = 256;

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic elsewhere cannot leave these plain counters and queues half-updated in a way that matters.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

struct Client {
    peer: SocketAddr,
    state: Mutex<ClientState>,
    wake: Notify,
    /// The server's count of clients with a subscription.
    listeners: Arc<AtomicUsize>,
}

struct ClientState {
    subs: Subscriptions,
    backlog: Backlog,
    /// Channels advertised to this client: ids 1 ..= advertised.
    advertised: u32,
    sent: u64,
    ignored: u64,
    closing: bool,
    gone: bool,
    /// Whether this client is in the server's count of listeners.
    listening: bool,
}

impl Client {
    /// Keeps the count of listeners up to date after a change of `st`'s subscriptions or presence.
    fn recount(&self, st: &mut ClientState) {
        let now = !st.gone && !st.subs.is_empty();
        if now != st.listening {
            st.listening = now;
            if now {
                self.listeners.fetch_add(1, Ordering::SeqCst);
            } else {
                self.listeners.fetch_sub(1, Ordering::SeqCst);
            }
        }
    }

    fn leave(&self) {
        let mut st = lock(&self.state);
        st.gone = true;
        st.backlog.discard();
        self.recount(&mut st);
    }

    /// A client message not taken: answered with a warning and counted.
    fn ignore(&self, why: &str) {
        let mut st = lock(&self.state);
        st.ignored += 1;
        st.backlog.push_text(status(StatusLevel::Warning, why));
        drop(st);
        self.wake.notify_one();
    }

    fn take(&self, op: ClientOp) {
        match op {
            ClientOp::Subscribe(list) => {
                for (id, channel) in list {
                    let refused = {
                        let mut st = lock(&self.state);
                        let advertised = st.advertised;
                        let refused = st.subs.subscribe(id, channel, advertised).err();
                        self.recount(&mut st);
                        refused
                    };
                    if let Some(why) = refused {
                        self.ignore(&why);
                    }
                }
            }
            ClientOp::Unsubscribe(ids) => {
                for id in ids {
                    let known = {
                        let mut st = lock(&self.state);
                        let known = st.subs.unsubscribe(id);
                        self.recount(&mut st);
                        known
                    };
                    if !known {
                        self.ignore(&format!("unsubscribe: no subscription {id}"));
                    }
                }
            }
        }
    }
}

struct Hub {
    feed: Feed,
    clients: Vec<Arc<Client>>,
    server_info: String,
    closing: bool,
    /// Clients with a subscription (read by the subscriber's callback too).
    listeners: Arc<AtomicUsize>,
}

impl Hub {
    /// A message on `key` (`None`: its bytes were not copied, nobody listening then).
    fn push(&mut self, key: &str, bytes: Option<&[u8]>) {
        let events = match bytes {
            Some(b) if self.listeners.load(Ordering::SeqCst) > 0 => self.feed.push(key, b),
            // Nobody to send a message to: only a new key's advertisement, for clients to come.
            _ => self.feed.note(key).map(Event::Advertise).into_iter().collect(),
        };
        for event in events {
            match event {
                Event::Advertise(i) => {
                    let Some(ch) = self.feed.channels().get(i) else { continue };
                    let text = advertise([ch]);
                    for c in self.clients.iter() {
                        let mut st = lock(&c.state);
                        if st.gone {
                            continue;
                        }
                        st.backlog.push_text(text.clone());
                        st.advertised = st.advertised.max(ch.id);
                        drop(st);
                        c.wake.notify_one();
                    }
                }
                Event::Message { channel, log_time, data } => {
                    for c in self.clients.iter() {
                        let mut st = lock(&c.state);
                        let Some(subscription) = st.subs.of_channel(channel).filter(|_| !st.gone) else { continue };
                        st.backlog.push_data(Frame { subscription, log_time, data: data.clone() });
                        drop(st);
                        c.wake.notify_one();
                    }
                }
            }
        }
    }

    /// A new client, with serverInfo and every channel so far queued for it.
    fn join(&mut self, peer: SocketAddr) -> Arc<Client> {
        let mut backlog = Backlog::new(CLIENT_QUEUE);
        backlog.push_text(self.server_info.clone());
        backlog.push_text(advertise(self.feed.channels()));
        let state = ClientState {
            subs: Subscriptions::default(),
            backlog,
            advertised: self.feed.channels().len() as u32,
            sent: 0,
            ignored: 0,
            closing: self.closing,
            gone: false,
            listening: false,
        };
        let listeners = self.listeners.clone();
        let c = Arc::new(Client { peer, state: Mutex::new(state), wake: Notify::new(), listeners });
        self.clients.push(c.clone());
        c
    }

    fn close_all(&mut self) {
        self.closing = true;
        for c in &self.clients {
            lock(&c.state).closing = true;
            c.wake.notify_one();
        }
    }
}

enum Item {
    /// A message on a key, its bytes copied only when a client listens.
    Sample(String, Option<Vec<u8>>),
    Stop,
}

/// What one client got.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ClientReport {
    /// The client's address.
    pub peer: SocketAddr,
    /// Messages sent to it (JSON and frames).
    pub sent: u64,
    /// Frames dropped from its queue because it read too slowly.
    pub dropped: u64,
    /// Its messages ignored (malformed, an unsupported op, a channel not advertised).
    pub ignored: u64,
}

/// What the server did, reported when it stops.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveViewReport {
    /// The address it served on.
    pub addr: SocketAddr,
    /// Channels advertised.
    pub channels: usize,
    /// Wire messages received from the session (repeats included).
    pub received: u64,
    /// Every client that connected, in order.
    pub clients: Vec<ClientReport>,
}

impl std::fmt::Display for LiveViewReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "live: foxglove websocket on ws://{} stopped: {} wire messages received, {} channels, {} clients",
            self.addr,
            self.received,
            self.channels,
            self.clients.len()
        )?;
        for (i, c) in self.clients.iter().enumerate() {
            let sep = if i == 0 { ": " } else { "; " };
            write!(
                f,
                "{sep}client {} ({}) sent {} dropped {} ignored {}",
                i + 1,
                c.peer,
                c.sent,
                c.dropped,
                c.ignored
            )?;
        }
        Ok(())
    }
}

/// A live view serving a session's traffic.
pub struct LiveView {
    addr: SocketAddr,
    subscriber: zenoh::pubsub::Subscriber<()>,
    samples: mpsc::UnboundedSender<Item>,
    hub_task: tokio::task::JoinHandle<()>,
    accept_task: tokio::task::JoinHandle<()>,
    stop: watch::Sender<bool>,
    hub: Arc<Mutex<Hub>>,
    received: Arc<AtomicU64>,
}

/// The keys the subscriber's callback has seen.
#[derive(Default)]
struct KeySet(std::collections::HashSet<String>);

impl KeySet {
    /// Whether `key` is new (it is added then); no allocation for a key already seen.
    fn insert_new(&mut self, key: &str) -> bool {
        if self.0.contains(key) {
            return false;
        }
        self.0.insert(key.to_string());
        true
    }
}

/// [`start`] where `addr` is given; nothing otherwise.
pub async fn start_if(
    session: &zenoh::Session,
    r: &crate::config::Resolved,
    team: &TeamId,
    addr: Option<SocketAddr>,
) -> Result<Option<LiveView>> {
    match addr {
        Some(a) => Ok(Some(start(session, r, team, a).await?)),
        None => Ok(None),
    }
}

fn listener(addr: SocketAddr) -> std::io::Result<tokio::net::TcpListener> {
    let socket = if addr.is_ipv4() { tokio::net::TcpSocket::new_v4()? } else { tokio::net::TcpSocket::new_v6()? };
    socket.set_reuseaddr(true)?;
    socket.bind(addr)?;
    socket.listen(64)
}

/// Serves the traffic of `team` on `session` (the run `r`) as a Foxglove WebSocket server on `addr`, and
/// prints the address bound on stderr (`live: foxglove websocket on ws://HOST:PORT`; port 0 picks one).
pub async fn start(
    session: &zenoh::Session,
    r: &crate::config::Resolved,
    team: &TeamId,
    addr: SocketAddr,
) -> Result<LiveView> {
    let listener = listener(addr).map_err(|e| anyhow!("--live {addr}: cannot listen: {e}"))?;
    let addr = listener.local_addr().map_err(|e| anyhow!("--live {addr}: {e}"))?;
    let metadata = BTreeMap::from([
        ("team".to_string(), team.as_str().to_string()),
        ("scheme".to_string(), r.scheme.name().to_string()),
        ("steps".to_string(), r.steps.to_string()),
        ("vehicles".to_string(), r.ids.len().to_string()),
        ("ts".to_string(), r.plant.ts.to_string()),
    ]);
    let session_id = format!("{}-{}", team.as_str(), crate::runtime::record::wall_nanos());
    let name = concat!("auvtb ", env!("CARGO_PKG_VERSION"));
    let listeners = Arc::new(AtomicUsize::new(0));
    let hub = Arc::new(Mutex::new(Hub {
        feed: Feed::new(r, team),
        clients: Vec::new(),
        server_info: server_info(name, &session_id, &metadata),
        closing: false,
        listeners: listeners.clone(),
    }));
    let (tx, mut rx) = mpsc::unbounded_channel::<Item>();
    let sink = tx.clone();
    let listening = listeners.clone();
    let received = Arc::new(AtomicU64::new(0));
    let count = received.clone();
    let keys = Mutex::new(KeySet::default());
    let subscriber = session
        .declare_subscriber(crate::runtime::record::live::everything(team))
        .callback(move |s| {
            count.fetch_add(1, Ordering::Relaxed);
            let key = s.key_expr().as_str();
            // The receiver lives until Stop; a send can fail only after it, when nothing is wanted.
            if listening.load(Ordering::SeqCst) > 0 {
                let _ = sink.send(Item::Sample(key.to_string(), Some(s.payload().to_bytes().into_owned())));
            } else if lock(&keys).insert_new(key) {
                // Nobody listening: only a key not seen before goes to the hub (to be advertised), so that
                // the hub thread is not woken for every message.
                let _ = sink.send(Item::Sample(key.to_string(), None));
            }
        })
        .await
        .map_err(|e| anyhow!("zenoh: live view subscription: {e}"))?;
    let h = hub.clone();
    let hub_task = tokio::task::spawn_blocking(move || {
        while let Some(Item::Sample(key, bytes)) = rx.blocking_recv() {
            lock(&h).push(&key, bytes.as_deref());
        }
        lock(&h).close_all();
    });
    let (stop, stopped) = watch::channel(false);
    let accept_task = tokio::spawn(accept_loop(listener, hub.clone(), stopped));
    eprintln!("live: foxglove websocket on ws://{addr}");
    Ok(LiveView { addr, subscriber, samples: tx, hub_task, accept_task, stop, hub, received })
}

async fn accept_loop(listener: tokio::net::TcpListener, hub: Arc<Mutex<Hub>>, mut stop: watch::Receiver<bool>) {
    let mut clients = tokio::task::JoinSet::new();
    loop {
        tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok((stream, peer)) => {
                    let _ = stream.set_nodelay(true);
                    clients.spawn(serve_client(stream, peer, hub.clone()));
                }
                Err(e) => {
                    eprintln!("live: accept: {e}");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            },
            _ = stop.changed() => break,
        }
        while clients.try_join_next().is_some() {}
    }
    drop(listener);
    let drained = async { while clients.join_next().await.is_some() {} };
    if tokio::time::timeout(CLOSE_GRACE, drained).await.is_err() {
        clients.abort_all();
        while clients.join_next().await.is_some() {}
    }
}

/// Whether a handshake asks for [`SUBPROTOCOL`].
fn offers_subprotocol(req: &Request) -> bool {
    req.headers()
        .get_all("Sec-WebSocket-Protocol")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|p| p.trim() == SUBPROTOCOL)
}

async fn serve_client(stream: tokio::net::TcpStream, peer: SocketAddr, hub: Arc<Mutex<Hub>>) {
    let choose = |req: &Request, mut resp: Response| -> Result<Response, ErrorResponse> {
        if !offers_subprotocol(req) {
            let mut e = ErrorResponse::new(Some(format!("ask for the subprotocol {SUBPROTOCOL}")));
            *e.status_mut() = StatusCode::BAD_REQUEST;
            return Err(e);
        }
        resp.headers_mut().insert("Sec-WebSocket-Protocol", HeaderValue::from_static(SUBPROTOCOL));
        Ok(resp)
    };
    let config = WebSocketConfig::default().max_message_size(Some(MAX_CLIENT_MESSAGE));
    let ws = match tokio_tungstenite::accept_hdr_async_with_config(stream, choose, Some(config)).await {
        Ok(ws) => ws,
        Err(e) => {
            eprintln!("live: {peer}: handshake refused: {e}");
            return;
        }
    };
    let client = lock(&hub).join(peer);
    let (mut sink, mut source) = ws.split();
    let read = async {
        while let Some(msg) = source.next().await {
            match msg {
                Ok(Message::Text(text)) => match parse_client(text.as_str()) {
                    Ok(op) => client.take(op),
                    Err(e) => client.ignore(&e.to_string()),
                },
                Ok(Message::Binary(_)) => client.ignore("binary message: this server takes no client publishing"),
                Ok(Message::Close(_)) | Err(_) => break,
                Ok(_) => {}
            }
        }
    };
    let write = async {
        loop {
            let (batch, closing) = {
                let mut st = lock(&client.state);
                let n = st.backlog.len().min(BATCH);
                let batch: Vec<Outgoing> = (0..n).filter_map(|_| st.backlog.pop()).collect();
                (batch, st.closing)
            };
            if batch.is_empty() {
                if closing {
                    let _ = sink.send(Message::Close(None)).await;
                    return;
                }
                client.wake.notified().await;
                continue;
            }
            let n = batch.len() as u64;
            for out in batch {
                let msg = match out {
                    Outgoing::Text(t) => Message::text(t),
                    Outgoing::Data(f) => Message::binary(message_data(f.subscription, f.log_time, &f.data)),
                };
                if sink.feed(msg).await.is_err() {
                    return;
                }
            }
            if sink.flush().await.is_err() {
                return;
            }
            lock(&client.state).sent += n;
        }
    };
    tokio::select! {
        _ = read => {}
        _ = write => {}
    }
    client.leave();
}

impl LiveView {
    /// The address it serves on.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Stops serving: everything received until now is queued, each client gets what its queue still
    /// holds (for up to [`CLOSE_GRACE`]) and a close, and the report goes to stderr as one line.
    pub async fn finish(self) -> LiveViewReport {
        let _ = self.subscriber.undeclare().await;
        let _ = self.samples.send(Item::Stop);
        if let Err(e) = self.hub_task.await {
            eprintln!("warning: live view thread: {e}");
            lock(&self.hub).close_all();
        }
        let _ = self.stop.send(true);
        if let Err(e) = self.accept_task.await {
            eprintln!("warning: live view server: {e}");
        }
        let hub = lock(&self.hub);
        let clients = hub
            .clients
            .iter()
            .map(|c| {
                let st = lock(&c.state);
                ClientReport { peer: c.peer, sent: st.sent, dropped: st.backlog.dropped(), ignored: st.ignored }
            })
            .collect();
        let report = LiveViewReport {
            addr: self.addr,
            channels: hub.feed.channels().len(),
            received: self.received.load(Ordering::Relaxed),
            clients,
        };
        eprintln!("{report}");
        report
    }
}
