//! Recording a run's Zenoh traffic as MCAP (<https://mcap.dev>), for Foxglove and for replay.
//!
//! Every message on `auvtb/<team>/**` goes on a channel named by its key, as the exact bytes sent
//! (message encoding `cbor`, self-describing, no schema): measurements, commands, shares as transmitted,
//! the clock, ground truth, summaries and their acknowledgements. A lockstep unit repeats its last message
//! while it waits ([`crate::runtime::net::RESEND_EVERY`]); a repeat is the same bytes on the same key and is recorded
//! once (the count of repeats dropped is in the `recording` metadata). A message's log time is its header's
//! simulation time t = k·T_s, so a recording's timeline is the scenario's, identical from run to run; its
//! publish time is the wall clock when it was received.
//!
//! Beside the wire channels, [`foxglove`] derives the team's true and desired poses, and the file's
//! metadata holds the resolved scenario (`scenario`), which `auvtb replay --check` re-runs, and the
//! launcher's version (`auvtb`).
//!
//! [`Recorder`] is the pure part (bytes in, MCAP out); [`live`] subscribes it to a Zenoh session, and
//! [`replay`] reads a file back, re-publishes it and checks it against a re-run.

pub mod foxglove;
pub mod live;
pub mod replay;

use auv_plant::wire::keys::Key;
use auv_plant::wire::{self, TeamId, TruthMsg};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::io::{Seek, Write};

/// How much of a run's traffic is recorded (`--record`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecordLevel {
    /// Nothing: no `run.mcap`.
    Off,
    /// The clock, ground truth, fault estimates, summaries and acknowledgements, and the Foxglove poses:
    /// what a run did, without the per-vehicle traffic.
    Summary,
    /// Every message.
    Full,
}

impl RecordLevel {
    /// The level's name, as `--record` takes it.
    pub fn as_str(self) -> &'static str {
        match self {
            RecordLevel::Off => "off",
            RecordLevel::Summary => "summary",
            RecordLevel::Full => "full",
        }
    }

    /// Whether a message on `key` is recorded at this level.
    pub fn keeps(self, key: Option<&Key>) -> bool {
        match self {
            RecordLevel::Off => false,
            RecordLevel::Full => true,
            RecordLevel::Summary => {
                matches!(key, Some(Key::Clock | Key::Truth | Key::Summary(..) | Key::SummaryAck | Key::Fdi(..)))
            }
        }
    }
}

/// A record level that is none of off, summary and full.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown record level {0:?}: give off, summary or full")]
pub struct UnknownLevel(pub String);

impl std::str::FromStr for RecordLevel {
    type Err = UnknownLevel;
    fn from_str(s: &str) -> Result<Self, UnknownLevel> {
        match s {
            "off" => Ok(RecordLevel::Off),
            "summary" => Ok(RecordLevel::Summary),
            "full" => Ok(RecordLevel::Full),
            other => Err(UnknownLevel(other.to_string())),
        }
    }
}

/// Why a recording could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The MCAP library refused.
    #[error("mcap: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is MCAP but not a recording this launcher can use.
    #[error("{0}")]
    Content(String),
}

/// What was recorded.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecordSummary {
    /// Messages written, per topic (wire keys and Foxglove topics).
    pub per_topic: BTreeMap<String, u64>,
    /// Repeats of a message already recorded (same key, same bytes), not written again.
    pub repeats: u64,
    /// Messages without a readable header (written, at the last simulation time seen).
    pub unreadable_headers: u64,
    /// Messages left out by the level.
    pub left_out: u64,
}

impl RecordSummary {
    /// Every message written.
    pub fn messages(&self) -> u64 {
        self.per_topic.values().sum()
    }
}

/// The metadata record holding the resolved scenario.
pub const SCENARIO_METADATA: &str = "scenario";
/// The metadata record naming the launcher that wrote the file.
pub const AUVTB_METADATA: &str = "auvtb";
/// The metadata record with the recording's own counts, written last.
pub const RECORDING_METADATA: &str = "recording";

/// The resolved scenario's text and the run's identity, as [`SCENARIO_METADATA`] holds them.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioRecord {
    /// The resolved scenario as TOML ([`Resolved::scenario_toml`](crate::config::Resolved::scenario_toml)).
    pub toml: String,
    /// The team id of every key.
    pub team: String,
    /// The level it was recorded at.
    pub level: RecordLevel,
}

/// The topics of a recording, derived from the wire traffic message by message: which messages a level
/// keeps, repeats dropped, each message's log time from its header, and the Foxglove poses of every ground
/// truth. Pure (bytes in, topics out): the [`Recorder`] writes what it files into MCAP, and the live view
/// ([`crate::runtime::live_view`]) serves the same topics to Foxglove over a WebSocket.
pub struct Topics {
    level: RecordLevel,
    team: TeamId,
    index: HashMap<String, usize>,
    seen: HashSet<(usize, u64, u64, u64)>,
    desired: foxglove::DesiredPoses,
    last_log_time: u64,
}

/// What [`Topics::file`] made of one wire message.
#[derive(Debug, Clone, PartialEq)]
pub enum Filed {
    /// Left out by the level.
    LeftOut,
    /// A repeat of a message already filed (same key, same bytes): not kept again.
    Repeat,
    /// Kept on its key's topic.
    Kept(Kept),
}

/// A wire message kept on its key's topic ([`Filed::Kept`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Kept {
    /// The key's topic, numbered in the order topics were first kept (0, 1, …).
    pub topic: usize,
    /// Whether this is the topic's first message (a channel to open).
    pub new_topic: bool,
    /// The log time [ns]: the header's simulation time, or the latest seen where the header is unreadable.
    pub log_time: u64,
    /// Whether the message has no readable header.
    pub unreadable_header: bool,
    /// For a ground truth: the true and desired poses it gives.
    pub poses: Option<Poses>,
}

/// The Foxglove poses of one ground truth, as `foxglove.PosesInFrame` JSON ([`foxglove::poses_json`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Poses {
    /// The truth's simulation time [ns].
    pub log_time: u64,
    /// The true poses ([`foxglove::TRUTH_TOPIC`]).
    pub truth: Vec<u8>,
    /// The desired poses ([`foxglove::DESIRED_TOPIC`]).
    pub desired: Vec<u8>,
}

impl Topics {
    /// The topics of the run `r` on team `team` at `level`.
    pub fn new(r: &crate::config::Resolved, team: &TeamId, level: RecordLevel) -> Self {
        Self {
            level,
            team: team.clone(),
            index: HashMap::new(),
            seen: HashSet::new(),
            desired: foxglove::DesiredPoses::new(&r.design),
            last_log_time: 0,
        }
    }

    /// The level.
    pub fn level(&self) -> RecordLevel {
        self.level
    }

    /// The number of `key`'s topic, and whether the key is new (its topic opened by this call). [`file`]
    /// opens the topics of the messages it keeps; a caller that only needs the topics (the live view with
    /// nobody listening) opens them with this.
    ///
    /// [`file`]: Topics::file
    pub fn topic(&mut self, key: &str) -> (usize, bool) {
        if let Some(&topic) = self.index.get(key) {
            return (topic, false);
        }
        let topic = self.index.len();
        self.index.insert(key.to_string(), topic);
        (topic, true)
    }

    /// Files one message received on `key`.
    pub fn file(&mut self, key: &str, bytes: &[u8]) -> Filed {
        let parsed = Key::parse(&self.team, key).ok();
        if !self.level.keeps(parsed.as_ref()) {
            return Filed::LeftOut;
        }
        let header = wire::peek_header(bytes).ok();
        let (topic, new_topic) = self.topic(key);
        let (seq, k) = header.as_ref().map(|h| (h.seq, h.k)).unwrap_or((u64::MAX, u64::MAX));
        if !self.seen.insert((topic, seq, k, hash_of(bytes))) {
            return Filed::Repeat;
        }
        let log_time = header.as_ref().map_or(self.last_log_time, |h| nanos(h.t));
        self.last_log_time = self.last_log_time.max(log_time);
        let poses = match parsed {
            Some(Key::Truth) => wire::decode::<TruthMsg>(bytes, &self.team, Some(0)).ok().map(|(h, truth)| {
                let t = nanos(h.t);
                let xy = truth.xy.chunks_exact(2).map(|p| (p[0], p[1], 0.0));
                Poses {
                    log_time: t,
                    truth: foxglove::poses_json(t, xy),
                    desired: foxglove::poses_json(t, self.desired.at(h.k)),
                }
            }),
            _ => None,
        };
        Filed::Kept(Kept { topic, new_topic, log_time, unreadable_header: header.is_none(), poses })
    }
}

/// Writes wire messages into an MCAP file as they arrive ([`RecordLevel`] decides which).
pub struct Recorder<W: Write + Seek> {
    writer: mcap::Writer<W>,
    topics: Topics,
    channels: Vec<u16>,
    truth_channel: u16,
    desired_channel: u16,
    sequence: u32,
    summary: RecordSummary,
}

/// Nanoseconds of a simulation time (negative or non-finite times count as 0).
fn nanos(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 { (t * 1e9).round() as u64 } else { 0 }
}

pub(crate) fn wall_nanos() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
}

fn hash_of(bytes: &[u8]) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    bytes.hash(&mut h);
    h.finish()
}

impl<W: Write + Seek> Recorder<W> {
    /// A recorder of the run `r` on team `team`, writing to `w`.
    pub fn new(w: W, r: &crate::config::Resolved, team: &TeamId, level: RecordLevel) -> Result<Self, RecordError> {
        let opts = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("auvtb ", env!("CARGO_PKG_VERSION")));
        let mut writer = opts.create(w)?;
        let scenario = BTreeMap::from([
            ("toml".to_string(), r.scenario_toml()),
            ("team".to_string(), team.as_str().to_string()),
            ("level".to_string(), level.as_str().to_string()),
            ("scheme".to_string(), r.scheme.name().to_string()),
            ("seed".to_string(), r.plant.seed.to_string()),
            ("steps".to_string(), r.steps.to_string()),
            ("vehicles".to_string(), r.ids.len().to_string()),
        ]);
        writer.write_metadata(&mcap::records::Metadata { name: SCENARIO_METADATA.into(), metadata: scenario })?;
        let me = BTreeMap::from([
            ("version".to_string(), env!("CARGO_PKG_VERSION").to_string()),
            ("git".to_string(), option_env!("AUVTB_GIT_DESCRIBE").unwrap_or("unknown").to_string()),
        ]);
        writer.write_metadata(&mcap::records::Metadata { name: AUVTB_METADATA.into(), metadata: me })?;
        let poses_schema =
            writer.add_schema(foxglove::POSES_SCHEMA_NAME, "jsonschema", foxglove::poses_schema().as_bytes())?;
        let truth_channel = writer.add_channel(poses_schema, foxglove::TRUTH_TOPIC, "json", &BTreeMap::new())?;
        let desired_channel = writer.add_channel(poses_schema, foxglove::DESIRED_TOPIC, "json", &BTreeMap::new())?;
        Ok(Self {
            writer,
            topics: Topics::new(r, team, level),
            channels: Vec::new(),
            truth_channel,
            desired_channel,
            sequence: 0,
            summary: RecordSummary::default(),
        })
    }

    /// The level.
    pub fn level(&self) -> RecordLevel {
        self.topics.level()
    }

    fn put(
        &mut self,
        channel: u16,
        topic: &str,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> Result<(), RecordError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header =
            mcap::records::MessageHeader { channel_id: channel, sequence: self.sequence, log_time, publish_time };
        self.writer.write_to_known_channel(&header, data)?;
        *self.summary.per_topic.entry(topic.to_string()).or_default() += 1;
        Ok(())
    }

    /// Records one message received on `key` (wall-clock receive time now).
    pub fn message(&mut self, key: &str, bytes: &[u8]) -> Result<(), RecordError> {
        self.message_at(key, bytes, wall_nanos())
    }

    /// Records one message received on `key` at `publish_time` (ns since the Unix epoch).
    pub fn message_at(&mut self, key: &str, bytes: &[u8], publish_time: u64) -> Result<(), RecordError> {
        let kept = match self.topics.file(key, bytes) {
            Filed::LeftOut => {
                self.summary.left_out += 1;
                return Ok(());
            }
            Filed::Repeat => {
                self.summary.repeats += 1;
                return Ok(());
            }
            Filed::Kept(kept) => kept,
        };
        if kept.new_topic {
            let id = self.writer.add_channel(0, key, "cbor", &BTreeMap::new())?;
            self.channels.push(id);
        }
        if kept.unreadable_header {
            self.summary.unreadable_headers += 1;
        }
        let channel = *self
            .channels
            .get(kept.topic)
            .ok_or_else(|| RecordError::Content(format!("{key}: topic {} has no channel", kept.topic)))?;
        self.put(channel, key, kept.log_time, publish_time, bytes)?;
        if let Some(p) = kept.poses {
            self.put(self.truth_channel, foxglove::TRUTH_TOPIC, p.log_time, publish_time, &p.truth)?;
            self.put(self.desired_channel, foxglove::DESIRED_TOPIC, p.log_time, publish_time, &p.desired)?;
        }
        Ok(())
    }

    /// The counts so far.
    pub fn summary(&self) -> &RecordSummary {
        &self.summary
    }

    /// Writes the summary section and returns the sink and what was recorded.
    pub fn finish(mut self) -> Result<(W, RecordSummary), RecordError> {
        let counts = BTreeMap::from([
            ("messages".to_string(), self.summary.messages().to_string()),
            ("repeats_dropped".to_string(), self.summary.repeats.to_string()),
            ("unreadable_headers".to_string(), self.summary.unreadable_headers.to_string()),
            ("left_out_by_level".to_string(), self.summary.left_out.to_string()),
        ]);
        self.writer.write_metadata(&mcap::records::Metadata { name: RECORDING_METADATA.into(), metadata: counts })?;
        self.writer.finish()?;
        Ok((self.writer.into_inner(), self.summary))
    }
}

#[cfg(test)]
mod tests;
