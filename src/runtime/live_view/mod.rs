//! The live Foxglove view (`--live`): a run's topics served as they happen on a Foxglove WebSocket server
//! (ws-protocol `foxglove.websocket.v1`), so Foxglove shows a run while it runs, as it shows its `run.mcap`
//! afterwards.
//!
//! The channels are the recording's at `--record full`, derived by the recorder's own
//! [`Topics`](crate::runtime::record::Topics): one per wire key, advertised when the key is first seen
//! (message encoding `cbor`, no schema), and `/foxglove/truth` and `/foxglove/desired` (JSON
//! `foxglove.PosesInFrame` with its JSON Schema), advertised from the start; log times are the same
//! simulation times. A repeat is served once, as it is recorded once.
//!
//! This module is the pure part: the channel table ([`Feed`]), the JSON and binary messages of the protocol
//! subset ([`server_info`], [`advertise`], [`status`], [`message_data`], [`parse_client`]), a client's
//! subscriptions ([`Subscriptions`]) and its bounded queue ([`Backlog`]). [`server`] puts them on sockets.

pub mod server;

use crate::runtime::record::{Filed, RecordLevel, Topics, foxglove};
use auv_plant::wire::TeamId;
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::Arc;

/// The WebSocket subprotocol a client must ask for.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// The binary opcode of a message data frame.
pub const MESSAGE_DATA: u8 = 0x01;
/// The channel id of `/foxglove/truth`.
pub const TRUTH_CHANNEL: u32 = 1;
/// The channel id of `/foxglove/desired`.
pub const DESIRED_CHANNEL: u32 = 2;
/// How many message frames a client's queue holds before the oldest are dropped.
pub const CLIENT_QUEUE: usize = 16_384;

/// One advertised channel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Channel {
    /// The channel id (1, 2, … in the order channels were advertised).
    pub id: u32,
    /// The topic: a wire key, or a Foxglove topic.
    pub topic: String,
    /// The message encoding (`cbor` or `json`).
    pub encoding: &'static str,
    /// The schema's name (empty for the wire keys).
    pub schema_name: &'static str,
    /// The schema (empty for the wire keys).
    pub schema: Arc<str>,
    /// The schema's encoding (`jsonschema` for the poses; `None` where there is no schema).
    pub schema_encoding: Option<&'static str>,
}

/// What one wire message gives the live view.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A channel to advertise: [`Feed::channels`]`[i]`.
    Advertise(usize),
    /// A message on a channel.
    Message {
        /// The channel id.
        channel: u32,
        /// The log time [ns]: the simulation time, as the recording's.
        log_time: u64,
        /// The payload (the wire bytes, or the poses' JSON).
        data: Arc<[u8]>,
    },
}

/// The channel table of a run and its messages, derived from the wire traffic by the recorder's
/// [`Topics`] at [`RecordLevel::Full`].
pub struct Feed {
    topics: Topics,
    channels: Vec<Channel>,
    /// The channel id of each of `topics`' topics, by topic number.
    wire: Vec<u32>,
}

impl Feed {
    /// The feed of the run `r` on team `team`: the two pose channels, and no wire key yet.
    pub fn new(r: &crate::config::Resolved, team: &TeamId) -> Self {
        let schema: Arc<str> = foxglove::poses_schema().into();
        let poses = |id, topic: &str| Channel {
            id,
            topic: topic.to_string(),
            encoding: "json",
            schema_name: foxglove::POSES_SCHEMA_NAME,
            schema: schema.clone(),
            schema_encoding: Some("jsonschema"),
        };
        let channels =
            vec![poses(TRUTH_CHANNEL, foxglove::TRUTH_TOPIC), poses(DESIRED_CHANNEL, foxglove::DESIRED_TOPIC)];
        Self { topics: Topics::new(r, team, RecordLevel::Full), channels, wire: Vec::new() }
    }

    /// Every channel advertised so far, in id order.
    pub fn channels(&self) -> &[Channel] {
        &self.channels
    }

    /// Only the channel of a message on `key`, for when nobody listens: the channel to advertise if the key
    /// is new ([`Feed::channels`]`[i]`), and no message. (A client that subscribes later takes the traffic
    /// from then on; a repeat of a message it never got is new to it.)
    pub fn note(&mut self, key: &str) -> Option<usize> {
        let (_, new) = self.topics.topic(key);
        if !new {
            return None;
        }
        let id = self.channels.len() as u32 + 1;
        self.channels.push(Channel {
            id,
            topic: key.to_string(),
            encoding: "cbor",
            schema_name: "",
            schema: "".into(),
            schema_encoding: None,
        });
        self.wire.push(id);
        Some(self.channels.len() - 1)
    }

    /// What the message `bytes` received on `key` gives: a channel to advertise if the key is new, its
    /// message, and for a ground truth the two pose messages. Nothing for a repeat.
    pub fn push(&mut self, key: &str, bytes: &[u8]) -> Vec<Event> {
        let mut events = Vec::with_capacity(4);
        if let Some(i) = self.note(key) {
            events.push(Event::Advertise(i));
        }
        let Filed::Kept(kept) = self.topics.file(key, bytes) else { return events };
        if let Some(&channel) = self.wire.get(kept.topic) {
            events.push(Event::Message { channel, log_time: kept.log_time, data: bytes.into() });
        }
        if let Some(p) = kept.poses {
            let t = p.log_time;
            events.push(Event::Message { channel: TRUTH_CHANNEL, log_time: t, data: p.truth.into() });
            events.push(Event::Message { channel: DESIRED_CHANNEL, log_time: t, data: p.desired.into() });
        }
        events
    }
}

/// The `serverInfo` message a client gets on connecting.
pub fn server_info(name: &str, session_id: &str, metadata: &BTreeMap<String, String>) -> String {
    serde_json::json!({
        "op": "serverInfo",
        "name": name,
        "capabilities": [],
        "supportedEncodings": [],
        "metadata": metadata,
        "sessionId": session_id,
    })
    .to_string()
}

/// The `advertise` message of `channels`.
pub fn advertise<'a>(channels: impl IntoIterator<Item = &'a Channel>) -> String {
    let channels: Vec<serde_json::Value> = channels
        .into_iter()
        .map(|c| {
            let mut v = serde_json::json!({
                "id": c.id,
                "topic": c.topic,
                "encoding": c.encoding,
                "schemaName": c.schema_name,
                "schema": &*c.schema,
            });
            if let (Some(e), Some(o)) = (c.schema_encoding, v.as_object_mut()) {
                o.insert("schemaEncoding".into(), e.into());
            }
            v
        })
        .collect();
    serde_json::json!({ "op": "advertise", "channels": channels }).to_string()
}

/// The level of a `status` message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StatusLevel {
    /// Information.
    Info = 0,
    /// A warning (a client message ignored).
    Warning = 1,
    /// An error.
    Error = 2,
}

/// A `status` message to a client.
pub fn status(level: StatusLevel, message: &str) -> String {
    serde_json::json!({ "op": "status", "level": level as u8, "message": message }).to_string()
}

/// A binary message data frame: the opcode, the subscription id (u32 LE), the log time (u64 LE, ns) and
/// the payload.
pub fn message_data(subscription: u32, log_time: u64, payload: &[u8]) -> Vec<u8> {
    let mut f = Vec::with_capacity(13 + payload.len());
    f.push(MESSAGE_DATA);
    f.extend_from_slice(&subscription.to_le_bytes());
    f.extend_from_slice(&log_time.to_le_bytes());
    f.extend_from_slice(payload);
    f
}

/// A client operation of the subset served.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ClientOp {
    /// `subscribe`: (subscription id, channel id) pairs.
    Subscribe(Vec<(u32, u32)>),
    /// `unsubscribe`: subscription ids.
    Unsubscribe(Vec<u32>),
}

/// Why a client message was ignored.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OpError {
    /// Not a JSON object.
    #[error("not a JSON object: {0}")]
    Json(String),
    /// No `op` string.
    #[error("no \"op\" field")]
    NoOp,
    /// An op this server does not take.
    #[error("unsupported op {0:?} (this server takes subscribe and unsubscribe)")]
    Unsupported(String),
    /// A known op with fields missing or of the wrong type.
    #[error("{op}: {why}")]
    Fields {
        /// The op.
        op: &'static str,
        /// What is wrong.
        why: String,
    },
}

#[derive(serde::Deserialize)]
struct SubscribeBody {
    subscriptions: Vec<SubscriptionBody>,
}

#[derive(serde::Deserialize)]
#[serde(rename_all = "camelCase")]
struct SubscriptionBody {
    id: u32,
    channel_id: u32,
}

#[derive(serde::Deserialize)]
#[serde(rename_all = "camelCase")]
struct UnsubscribeBody {
    subscription_ids: Vec<u32>,
}

/// Reads a client's text message.
pub fn parse_client(text: &str) -> Result<ClientOp, OpError> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| OpError::Json(e.to_string()))?;
    if !v.is_object() {
        return Err(OpError::Json("a JSON value that is no object".into()));
    }
    let op = v.get("op").and_then(|o| o.as_str()).ok_or(OpError::NoOp)?.to_string();
    match op.as_str() {
        "subscribe" => serde_json::from_value::<SubscribeBody>(v)
            .map(|b| ClientOp::Subscribe(b.subscriptions.into_iter().map(|s| (s.id, s.channel_id)).collect()))
            .map_err(|e| OpError::Fields { op: "subscribe", why: e.to_string() }),
        "unsubscribe" => serde_json::from_value::<UnsubscribeBody>(v)
            .map(|b| ClientOp::Unsubscribe(b.subscription_ids))
            .map_err(|e| OpError::Fields { op: "unsubscribe", why: e.to_string() }),
        _ => Err(OpError::Unsupported(op)),
    }
}

/// A client's subscriptions: subscription id → channel id, at most one per channel.
#[derive(Debug, Clone, Default)]
pub struct Subscriptions {
    by_id: BTreeMap<u32, u32>,
    by_channel: HashMap<u32, u32>,
}

impl Subscriptions {
    /// Subscribes `id` to `channel`, one of the `advertised` channels (ids 1 ..= advertised); why not.
    pub fn subscribe(&mut self, id: u32, channel: u32, advertised: u32) -> Result<(), String> {
        if channel == 0 || channel > advertised {
            return Err(format!("subscription {id}: no channel {channel}"));
        }
        if self.by_id.contains_key(&id) {
            return Err(format!("subscription {id} already exists"));
        }
        if let Some(other) = self.by_channel.get(&channel) {
            return Err(format!("channel {channel} is already subscribed as {other}"));
        }
        self.by_id.insert(id, channel);
        self.by_channel.insert(channel, id);
        Ok(())
    }

    /// Ends subscription `id`; whether it existed.
    pub fn unsubscribe(&mut self, id: u32) -> bool {
        match self.by_id.remove(&id) {
            Some(channel) => {
                self.by_channel.remove(&channel);
                true
            }
            None => false,
        }
    }

    /// The subscription of `channel`, if any.
    pub fn of_channel(&self, channel: u32) -> Option<u32> {
        self.by_channel.get(&channel).copied()
    }

    /// How many subscriptions there are.
    pub fn len(&self) -> usize {
        self.by_id.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.by_id.is_empty()
    }
}

/// One message frame waiting in a client's queue.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The subscription it is for.
    pub subscription: u32,
    /// The log time [ns].
    pub log_time: u64,
    /// The payload.
    pub data: Arc<[u8]>,
}

/// What a client's connection sends next ([`Backlog::pop`]).
#[derive(Debug, Clone, PartialEq)]
pub enum Outgoing {
    /// A JSON message (serverInfo, advertise, status).
    Text(String),
    /// A message data frame.
    Data(Frame),
}

/// A client's outgoing queue: the JSON messages (few: one advertisement per channel, one status per bad
/// client message) never dropped and always first, and at most `capacity` message frames, the oldest
/// dropped (and counted) to make room, so that a client that reads slowly sees the newest traffic and never
/// holds up the run.
#[derive(Debug, Clone)]
pub struct Backlog {
    text: VecDeque<String>,
    data: VecDeque<Frame>,
    capacity: usize,
    dropped: u64,
}

impl Backlog {
    /// An empty queue of `capacity` frames (at least 1).
    pub fn new(capacity: usize) -> Self {
        Self { text: VecDeque::new(), data: VecDeque::new(), capacity: capacity.max(1), dropped: 0 }
    }

    /// Queues a JSON message.
    pub fn push_text(&mut self, text: String) {
        self.text.push_back(text);
    }

    /// Queues a frame, dropping the oldest one if the queue is full.
    pub fn push_data(&mut self, frame: Frame) {
        if self.data.len() >= self.capacity {
            self.data.pop_front();
            self.dropped += 1;
        }
        self.data.push_back(frame);
    }

    /// The next message to send: JSON first, then frames in order.
    pub fn pop(&mut self) -> Option<Outgoing> {
        self.text.pop_front().map(Outgoing::Text).or_else(|| self.data.pop_front().map(Outgoing::Data))
    }

    /// Empties the queue of a client that has gone (what it never took is not counted as dropped).
    pub fn discard(&mut self) {
        self.text.clear();
        self.data.clear();
    }

    /// Frames dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Messages waiting.
    pub fn len(&self) -> usize {
        self.text.len() + self.data.len()
    }

    /// Whether nothing waits.
    pub fn is_empty(&self) -> bool {
        self.text.is_empty() && self.data.is_empty()
    }
}

#[cfg(test)]
mod tests;
