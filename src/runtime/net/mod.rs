//! The distributed runtime over Zenoh: the plant server, the control units (agents or the central unit)
//! and the embedded launcher that runs them all in one process over real sessions on loopback.
//!
//! Only this module knows about sessions and keys; it adapts [`crate::runner::PlantLoop`] and
//! [`crate::runner::UnitDriver`], the same halves the in-process runner uses, so a scenario gives the
//! same trajectories whether it runs in one process or across machines.

pub mod channel;
pub mod digest;
pub mod embedded;
pub mod field_kit;
pub mod listen;
pub mod messages;
pub mod modem_link;
pub mod plant_server;
pub mod presence;
pub mod ros2;
pub mod summary;
pub mod unit;

use anyhow::{Context, Result, anyhow};
use auv_plant::wire::{Header, TeamId};
use std::path::Path;
use std::time::Duration;

/// Runtime options shared by every role.
#[derive(Debug, Clone)]
pub struct NetOptions {
    /// Team id (the `<team>` of every key).
    pub team: TeamId,
    /// How long the plant waits for a step's commands, and a unit for its neighbours' transmissions.
    pub barrier_timeout: Duration,
    /// How long the plant waits for every expected role to appear.
    pub startup_timeout: Duration,
    /// Real-time mode: the plant ticks on the wall clock every T_s and a command that misses its tick is a
    /// deadline miss (the previous command is held); lockstep otherwise.
    pub realtime: bool,
    /// Hardware in the loop (implies real time): the plant integrates with the thrust the bridges report
    /// (`bridge/<id>/thrust`) and leaves the scenario's faults to the hardware; the control units take fault
    /// estimates from the same feedback ([`auv_agents::fdi::FeedbackFdi`]) instead of the emulated FDI.
    pub hil: bool,
    /// Settings of the feedback FDI of HIL runs.
    pub feedback_fdi: auv_agents::fdi::FeedbackFdiConfig,
    /// The channel publishes every step's per-packet outcomes on `link/0/events` (for recordings).
    pub link_events: bool,
    /// The plant also publishes the run as ROS 2 topics over rmw_zenoh, and takes external controllers'
    /// commands ([`ros2`]; `--ros2`).
    pub ros2: Option<ros2::Ros2Options>,
    /// Serve the plant's traffic live to Foxglove on this address (`--live`; [`crate::runtime::live_view`]).
    pub live: Option<std::net::SocketAddr>,
}

impl Default for NetOptions {
    fn default() -> Self {
        Self {
            team: TeamId::new("t1").unwrap_or_else(|_| unreachable_team()),
            barrier_timeout: Duration::from_secs(5),
            startup_timeout: Duration::from_secs(20),
            realtime: false,
            hil: false,
            feedback_fdi: auv_agents::fdi::FeedbackFdiConfig::default(),
            link_events: false,
            ros2: None,
            live: None,
        }
    }
}

fn unreachable_team() -> TeamId {
    // "t1" is a valid literal; this path exists only to avoid an unwrap in library code.
    TeamId::new("team").unwrap_or_else(|_| std::process::abort())
}

/// A header for a message of step `k`.
pub fn header(team: &TeamId, src: u16, seq: u64, k: u64, ts: f64) -> Header {
    Header { v: 0, team: team.clone(), src, seq, k, t: k as f64 * ts }
}

fn set(cfg: &mut zenoh::Config, key: &str, value: &str) -> Result<()> {
    cfg.insert_json5(key, value).map_err(|e| anyhow!("zenoh config {key} = {value}: {e}"))
}

/// The testbed's defaults on top of a zenoh config: no multicast scouting, no scouting delay,
/// timestamping on, and clients that keep retrying their router for 30 s (roles may start in any order).
pub fn apply_defaults(cfg: &mut zenoh::Config) -> Result<()> {
    set(cfg, "connect/timeout_ms", "{ router: -1, peer: -1, client: 30000 }")?;
    set(cfg, "connect/retry", "{ period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 2 }")?;
    set(cfg, "scouting/multicast/enabled", "false")?;
    set(cfg, "scouting/delay", "0")?;
    set(cfg, "timestamping/enabled", "true")?;
    Ok(())
}

/// The zenoh config of a role: `--zenoh PATH`, else `$ZENOH_CONFIG`, else a client of a router on
/// `tcp/127.0.0.1:7447`.
pub fn role_config(path: Option<&Path>) -> Result<zenoh::Config> {
    let from_env = std::env::var_os("ZENOH_CONFIG").map(std::path::PathBuf::from);
    let chosen = path.map(Path::to_path_buf).or(from_env);
    let mut cfg = match &chosen {
        Some(p) => zenoh::Config::from_file(p)
            .map_err(|e| anyhow!("zenoh config {}: {e} (check the JSON5 against configs/zenoh/)", p.display()))?,
        None => {
            let mut c = zenoh::Config::default();
            set(&mut c, "mode", "\"client\"")?;
            set(&mut c, "connect/endpoints", "[\"tcp/127.0.0.1:7447\"]")?;
            c
        }
    };
    if chosen.is_none() {
        apply_defaults(&mut cfg)?;
    }
    Ok(cfg)
}

/// Publishes one lockstep message: reliable and, under congestion, blocking rather than dropped (Zenoh's
/// default for a put is to drop when a queue is full, and one dropped measurement or command stalls a
/// lockstep unit until its barrier times out: seen with seven debug-build processes doing TLS on two cores).
pub async fn put_lockstep(session: &zenoh::Session, key: impl Into<String>, bytes: Vec<u8>) -> Result<()> {
    session
        .put(key.into(), bytes)
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .await
        .map_err(|e| anyhow!("zenoh: {e}"))
}

/// How often a lockstep unit that is waiting re-publishes what it last sent (its transmission and commands,
/// or the plant its step's truth, measurements and clock). Receivers take a message per (sender, step) once,
/// so a repeat is harmless; it recovers a message that did not get through. Seen with the TLS link: a write
/// whose TLS records could not all go out at once stays in the TLS buffer until the next write (the link
/// does not flush), so the last message before a lockstep wait could sit there until a barrier expired.
pub const RESEND_EVERY: Duration = Duration::from_secs(1);

/// A role's publishers, one per key it publishes, declared on first use: a declared publisher has its
/// route cached by the session, where a bare `put` on a key resolves the matching subscriptions again
/// every time (measured: at 100 vehicles that resolution was the largest single cost of a step).
/// Lockstep delivery as [`put_lockstep`]: reliable, blocking under congestion.
pub struct Outbox {
    session: zenoh::Session,
    publishers: std::sync::Mutex<std::collections::HashMap<String, std::sync::Arc<zenoh::pubsub::Publisher<'static>>>>,
}

impl Outbox {
    /// An outbox on `session`.
    pub fn new(session: &zenoh::Session) -> Self {
        Self { session: session.clone(), publishers: Default::default() }
    }

    async fn publisher(&self, key: &str) -> Result<std::sync::Arc<zenoh::pubsub::Publisher<'static>>> {
        if let Some(p) = self.publishers.lock().map_err(|_| anyhow!("outbox lock poisoned"))?.get(key) {
            return Ok(p.clone());
        }
        let p = self
            .session
            .declare_publisher(key.to_string())
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .await
            .map_err(|e| anyhow!("zenoh: cannot declare a publisher on {key}: {e}"))?;
        let p = std::sync::Arc::new(p);
        self.publishers.lock().map_err(|_| anyhow!("outbox lock poisoned"))?.insert(key.to_string(), p.clone());
        Ok(p)
    }

    /// Publishes `bytes` on `key`.
    pub async fn put(&self, key: &str, bytes: Vec<u8>) -> Result<()> {
        self.publisher(key).await?.put(bytes).await.map_err(|e| anyhow!("zenoh: {e}"))
    }

    /// Publishes (or re-publishes) `messages` (key, bytes) in order.
    pub async fn resend(&self, messages: &[(String, Vec<u8>)]) -> Result<()> {
        for (key, bytes) in messages {
            self.put(key, bytes.clone()).await?;
        }
        Ok(())
    }
}

/// Opens a session.
pub async fn open(cfg: zenoh::Config) -> Result<zenoh::Session> {
    zenoh::open(cfg).await.map_err(|e| anyhow!("cannot open the zenoh session: {e}")).context("zenoh")
}

/// Samples of several subscriptions, in the order they arrived.
pub type Samples = tokio::sync::mpsc::UnboundedReceiver<zenoh::sample::Sample>;

/// Subscribes to every key expression of `exprs` into one queue (a role that needs a few exact keys, not a
/// whole subtree, so that it receives nothing it does not use). The subscriptions last as long as the
/// returned handles.
pub async fn subscribe_all(
    session: &zenoh::Session,
    exprs: &[String],
) -> Result<(Samples, Vec<zenoh::pubsub::Subscriber<()>>)> {
    let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
    let mut subs = Vec::new();
    for e in exprs {
        let tx = tx.clone();
        let sub = session
            .declare_subscriber(e.clone())
            .callback(move |s| {
                // The receiver is gone only when the role has ended.
                let _ = tx.send(s);
            })
            .await
            .map_err(|err| anyhow!("zenoh: cannot subscribe to {e}: {err}"))?;
        subs.push(sub);
    }
    Ok((rx, subs))
}

/// Horizontal positions of the team at one step.
pub type Positions = Vec<(auv_plant::VehicleId, (f64, f64))>;

/// What the plant's clock or ground truth tells a role at step k ([`plant_news`]).
pub enum PlantNews {
    /// The plant stopped early, after this step.
    Stop(u64),
    /// The ground truth of a step to come (or this one).
    Truth(u64, Positions),
    /// Nothing for this role (an old step, an ordinary clock, another key).
    Nothing,
    /// A message that failed strict decoding (to be counted).
    Rejected,
}

/// Reads a clock or ground-truth message (`key` already parsed) as a role at step k reads it: a `last`
/// clock of an earlier step stops the role, a truth of step ≥ k is kept.
pub fn plant_news(team: &TeamId, key: &auv_plant::wire::keys::Key, bytes: &[u8], k: u64) -> PlantNews {
    use auv_plant::wire::keys::Key;
    use auv_plant::wire::{ClockMsg, TruthMsg, decode};
    match key {
        Key::Clock => match decode::<ClockMsg>(bytes, team, Some(0)) {
            Ok((h, c)) if c.last && h.k < k => PlantNews::Stop(h.k),
            _ => PlantNews::Nothing,
        },
        Key::Truth => match decode::<TruthMsg>(bytes, team, Some(0)) {
            Ok((h, t)) if h.k >= k => {
                let xy = t
                    .ids
                    .iter()
                    .enumerate()
                    .filter_map(|(i, id)| {
                        auv_plant::VehicleId::new(i64::from(*id)).ok().map(|v| (v, (t.xy[2 * i], t.xy[2 * i + 1])))
                    })
                    .collect();
                PlantNews::Truth(h.k, xy)
            }
            Ok(_) => PlantNews::Nothing,
            Err(_) => PlantNews::Rejected,
        },
        _ => PlantNews::Nothing,
    }
}
