//! Reading a recording back: its messages and scenario ([`read`]), re-publishing it onto Zenoh
//! ([`publish`], `auvtb replay`), and checking it against a fresh run of its own scenario ([`compare`],
//! `auvtb replay --check`).

use super::{RecordError, RecordLevel, SCENARIO_METADATA, ScenarioRecord};
use crate::runtime::net::messages::LinkEventsMsg;
use anyhow::{Result, anyhow};
use auv_plant::wire::TeamId;
use auv_plant::wire::keys::Key;
use std::collections::BTreeMap;

/// One recorded message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordedMessage {
    /// Its topic: a Zenoh key, or a Foxglove topic (`/foxglove/…`).
    pub topic: String,
    /// Simulation time [ns].
    pub log_time: u64,
    /// When the recorder received it: wall clock [ns since the Unix epoch].
    pub publish_time: u64,
    /// The bytes (the wire message itself on a key's channel).
    pub data: Vec<u8>,
}

/// A recording read back.
#[derive(Debug, Clone)]
pub struct Recording {
    /// The scenario it recorded.
    pub scenario: ScenarioRecord,
    /// Every message, in file order.
    pub messages: Vec<RecordedMessage>,
}

impl Recording {
    /// The messages on Zenoh keys (what [`publish`] sends), in file order.
    pub fn wire(&self) -> impl Iterator<Item = &RecordedMessage> {
        self.messages.iter().filter(|m| m.topic.starts_with("auvtb/"))
    }

    /// Messages per topic.
    pub fn counts(&self) -> BTreeMap<&str, u64> {
        let mut c = BTreeMap::new();
        for m in &self.messages {
            *c.entry(m.topic.as_str()).or_default() += 1;
        }
        c
    }
}

/// Reads a recording from the bytes of an MCAP file.
pub fn read(bytes: &[u8]) -> Result<Recording, RecordError> {
    let scenario = scenario_record(bytes)?;
    let mut messages = Vec::new();
    for m in mcap::MessageStream::new(bytes)? {
        let m = m?;
        messages.push(RecordedMessage {
            topic: m.channel.topic.clone(),
            log_time: m.log_time,
            publish_time: m.publish_time,
            data: m.data.into_owned(),
        });
    }
    Ok(Recording { scenario, messages })
}

/// The scenario metadata of a recording.
fn scenario_record(bytes: &[u8]) -> Result<ScenarioRecord, RecordError> {
    let mut scenario = None;
    for record in mcap::read::LinearReader::new(bytes)? {
        if let mcap::records::Record::Metadata(m) = record?
            && m.name == SCENARIO_METADATA
        {
            let field = |k: &str| {
                m.metadata
                    .get(k)
                    .cloned()
                    .ok_or_else(|| RecordError::Content(format!("the scenario metadata has no {k:?}")))
            };
            let level = field("level")?.parse::<RecordLevel>().map_err(|e| RecordError::Content(e.to_string()))?;
            scenario = Some(ScenarioRecord { toml: field("toml")?, team: field("team")?, level });
        }
    }
    scenario.ok_or_else(|| {
        RecordError::Content("no scenario metadata: not a recording made by auvtb (run, plant or record)".into())
    })
}

/// The team of a recording's keys.
fn team_of(scenario: &ScenarioRecord) -> Result<TeamId, RecordError> {
    TeamId::new(&scenario.team)
        .map_err(|e| RecordError::Content(format!("the recording's team {:?}: {e}", scenario.team)))
}

/// The channel's per-step link outcomes (`link/0/events`) in a recording, as (step k of the header,
/// outcomes) in file order, decoded strictly; the rest of the file is not copied. Empty when the recording
/// has none (a centralized scheme, `--record summary`, a channel run with `--no-link-events`).
pub fn link_events(bytes: &[u8]) -> Result<Vec<(u64, LinkEventsMsg)>, RecordError> {
    let team = team_of(&scenario_record(bytes)?)?;
    let topic = auv_plant::wire::keys::link_events(&team);
    let mut out = Vec::new();
    for m in mcap::MessageStream::new(bytes)? {
        let m = m?;
        if m.channel.topic != topic {
            continue;
        }
        let (h, events) = auv_plant::wire::decode::<LinkEventsMsg>(&m.data, &team, Some(0))
            .map_err(|e| RecordError::Content(format!("{topic} at t = {:.3} s: {e}", m.log_time as f64 * 1e-9)))?;
        out.push((h.k, events));
    }
    Ok(out)
}

/// The CAN traffic of a HIL recording as candump logs (`auvtb replay --candump`), one per interface: every
/// frame the bridges published on `bridge/<i>/can`, in the order they handled them, as the lines
/// `(sec.usec) iface ID#DATA` that `canplayer -I` replays onto a bus. Each message is decoded strictly;
/// `lost` sums the frames the bridges could not fit into their messages. Empty when the recording has no CAN
/// traffic (not a HIL run, or recorded at `--record summary`).
pub fn candump_logs(rec: &Recording) -> Result<(BTreeMap<String, Vec<String>>, u64), RecordError> {
    use auv_bridge::msg::CanFramesMsg;
    let team = team_of(&rec.scenario)?;
    let mut logs: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let mut lost = 0;
    for m in &rec.messages {
        let Ok(Key::Can(id)) = Key::parse(&team, &m.topic) else { continue };
        let (_, msg) = auv_plant::wire::decode::<CanFramesMsg>(&m.data, &team, Some(id.get()))
            .map_err(|e| RecordError::Content(format!("{} at t = {:.3} s: {e}", m.topic, m.log_time as f64 * 1e-9)))?;
        lost += msg.lost;
        let log = logs.entry(msg.iface.clone()).or_default();
        log.extend(msg.frames.iter().map(|f| auv_bridge::codec::candump_line(f.t_us, &msg.iface, &f.frame())));
    }
    Ok((logs, lost))
}

/// Reads a recording file.
pub fn read_file(path: &std::path::Path) -> Result<Recording, RecordError> {
    let bytes = std::fs::read(path).map_err(|source| RecordError::Io { path: path.to_path_buf(), source })?;
    read(&bytes).map_err(|e| match e {
        RecordError::Mcap(m) => RecordError::Content(format!("{}: not a readable MCAP file: {m}", path.display())),
        other => other,
    })
}

/// Whether a topic takes part in the byte-for-byte check: everything but the summaries (wall-clock
/// statistics) and their acknowledgements (as many as the units' repeats needed).
pub fn compared(team: &TeamId, topic: &str) -> bool {
    !matches!(Key::parse(team, topic), Ok(Key::Summary(..) | Key::SummaryAck))
}

/// The outcome of comparing two recordings.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CheckReport {
    /// Topics compared.
    pub topics: usize,
    /// Messages compared (of the recording).
    pub messages: u64,
    /// Each difference, one line each; empty when the two are identical.
    pub differences: Vec<String>,
}

/// Compares a recording with a re-run's, topic by topic and message by message (the exact bytes, in order),
/// leaving out what [`compared`] leaves out.
pub fn compare(recorded: &Recording, rerun: &Recording) -> CheckReport {
    let team = TeamId::new(&recorded.scenario.team).ok();
    let by_topic = |r: &Recording| {
        let mut m: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
        for msg in &r.messages {
            if team.as_ref().is_none_or(|t| compared(t, &msg.topic)) {
                m.entry(msg.topic.clone()).or_default().push((msg.log_time, msg.data.clone()));
            }
        }
        m
    };
    let (a, b) = (by_topic(recorded), by_topic(rerun));
    let mut report = CheckReport { topics: a.len(), ..CheckReport::default() };
    for (topic, msgs) in &a {
        report.messages += msgs.len() as u64;
        let Some(other) = b.get(topic) else {
            report.differences.push(format!("{topic}: {} messages recorded, none in the re-run", msgs.len()));
            continue;
        };
        let first = msgs.iter().zip(other).position(|(x, y)| x != y);
        let time = |i: usize| msgs.get(i).or(other.get(i)).map(|m| m.0 as f64 * 1e-9).unwrap_or(0.0);
        if msgs.len() != other.len() {
            let i = first.unwrap_or(msgs.len().min(other.len()));
            report.differences.push(format!(
                "{topic}: {} messages recorded, {} in the re-run (the first difference: message {i}, t = {:.3} s)",
                msgs.len(),
                other.len(),
                time(i)
            ));
        } else if let Some(i) = first {
            report.differences.push(format!("{topic}: message {i} (t = {:.3} s) differs from the re-run's", time(i)));
        }
    }
    for (topic, msgs) in &b {
        if !a.contains_key(topic) {
            report.differences.push(format!("{topic}: not recorded, {} messages in the re-run", msgs.len()));
        }
    }
    report
}

/// The resolved scenario of a recording.
pub fn scenario_of(rec: &Recording) -> Result<crate::config::Resolved> {
    let sc = crate::config::Scenario::parse(&rec.scenario.toml)
        .map_err(|e| anyhow!("the recording's scenario does not parse: {e}"))?;
    sc.resolve(None).map_err(|e| anyhow!("the recording's scenario does not resolve: {e}"))
}

/// Re-runs a recording's scenario over the embedded Zenoh, recorded at the same level, and compares.
pub async fn check(rec: &Recording) -> Result<CheckReport> {
    let r = scenario_of(rec)?;
    let team = team_of(&rec.scenario)?;
    if rec.messages.iter().any(|m| matches!(Key::parse(&team, &m.topic), Ok(Key::Thrust(_) | Key::Can(_)))) {
        return Err(anyhow!(
            "the recording is of a HIL run (it holds bridge thrust and CAN traffic): it ran in real time against its ECUs and no re-run can match it byte for byte; --check takes recordings of lockstep runs"
        ));
    }
    let opts = crate::runtime::net::NetOptions {
        team,
        barrier_timeout: std::time::Duration::from_secs(10),
        ..Default::default()
    };
    let run = crate::runtime::net::embedded::run_with(&r, &opts, None, rec.scenario.level).await?;
    let bytes = run.recording.ok_or_else(|| anyhow!("the re-run made no recording (see the warning above)"))?;
    let rerun = read(&bytes).map_err(|e| anyhow!("the re-run's recording: {e}"))?;
    Ok(compare(rec, &rerun))
}

/// Publishes a recording's wire messages onto `session` in simulation-time order, `speed` times faster than
/// recorded (∞: as fast as the session takes them). Returns how many were published.
pub async fn publish(session: &zenoh::Session, rec: &Recording, speed: f64) -> Result<u64> {
    if speed.is_nan() || speed <= 0.0 {
        return Err(anyhow!("--speed {speed}: give a positive factor (inf for as fast as possible)"));
    }
    let mut wire: Vec<&RecordedMessage> = rec.wire().collect();
    // Acknowledgements after everything else of their time: the plant's own ack reaches a recorder on its
    // session by local delivery, which can overtake the unit summary it answers, so the file's order of the
    // two is not causal; a live recorder of the replay stops at the final ack and must have the summaries.
    wire.sort_by_key(|m| (m.log_time, m.topic.ends_with("/summary_ack")));
    let t0 = wire.first().map(|m| m.log_time).unwrap_or(0);
    let start = tokio::time::Instant::now();
    let mut sent = 0;
    for m in wire {
        if speed.is_finite() {
            let at = std::time::Duration::from_secs_f64((m.log_time - t0) as f64 * 1e-9 / speed);
            tokio::time::sleep_until(start + at).await;
        }
        crate::runtime::net::put_lockstep(session, m.topic.clone(), m.data.clone()).await?;
        sent += 1;
    }
    Ok(sent)
}
