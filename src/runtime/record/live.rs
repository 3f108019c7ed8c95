//! The recorder on a Zenoh session: a subscriber on `auvtb/<team>/**` whose callback hands each sample to a
//! writer thread through an unbounded channel, so the session's receive path never blocks on file I/O and no
//! sample is dropped.
//!
//! Where it runs decides what it can miss. On the plant's session (`auvtb run`, `auvtb plant --record`) it
//! is declared before the plant publishes anything, and every unit only speaks in reply to the plant, so it
//! sees the whole run. `auvtb record` joins from its own session; [`confirm`] then makes sure its router has
//! the subscription before the recorder reports that it is listening.

use super::{RecordError, RecordLevel, RecordSummary, Recorder, wall_nanos};
use anyhow::{Result, anyhow};
use auv_plant::wire::TeamId;
use std::io::{Seek, Write};
use tokio::sync::mpsc;

enum Item {
    Sample(String, Vec<u8>, u64),
    Stop,
}

/// A recorder subscribed to a session.
pub struct Live<W: Write + Seek + Send + 'static> {
    subscriber: zenoh::pubsub::Subscriber<()>,
    stop: mpsc::UnboundedSender<Item>,
    task: tokio::task::JoinHandle<Result<(W, RecordSummary), RecordError>>,
}

/// The key expression a recorder subscribes to.
pub fn everything(team: &TeamId) -> String {
    auv_plant::wire::keys::everything(team)
}

/// The key of the recorder's probe query ([`confirm`]): nobody answers it; the field ACL lets the recorder
/// send it.
pub fn probe(team: &TeamId) -> String {
    format!("{}/{}/record/probe", auv_plant::wire::keys::PREFIX, team.as_str())
}

/// A copy of every sample on one key, handed out only once the recorder has filed it: whoever stops the
/// recording on a message it saw there (`auvtb record` on the final summary acknowledgement) stops after
/// that message is in the file. A second subscriber on the same session gives no such order: its sample
/// could wake the stopper before the recorder's callback had queued the same sample, and the final
/// acknowledgement was then missing from the file (CI, 2026-12-22: 471 of 472 messages).
pub struct Tap {
    /// The full key expression to copy (e.g. `keys::summary_ack(team)`).
    pub key: String,
    /// Where the copies go.
    pub tx: mpsc::UnboundedSender<Vec<u8>>,
}

/// Subscribes `recorder` to every message of `team` on `session`.
pub async fn start<W: Write + Seek + Send + 'static>(
    session: &zenoh::Session,
    team: &TeamId,
    recorder: Recorder<W>,
) -> Result<Live<W>> {
    start_tapped(session, team, recorder, None).await
}

/// [`start`], with the samples on `tap.key` copied to `tap.tx` after the recorder filed each.
pub async fn start_tapped<W: Write + Seek + Send + 'static>(
    session: &zenoh::Session,
    team: &TeamId,
    mut recorder: Recorder<W>,
    tap: Option<Tap>,
) -> Result<Live<W>> {
    let (tx, mut rx) = mpsc::unbounded_channel::<Item>();
    let sink = tx.clone();
    let subscriber = session
        .declare_subscriber(everything(team))
        .callback(move |s| {
            let item =
                Item::Sample(s.key_expr().as_str().to_string(), s.payload().to_bytes().into_owned(), wall_nanos());
            // The receiver lives until Stop; a send can fail only after it, when nothing is wanted.
            let _ = sink.send(item);
        })
        .await
        .map_err(|e| anyhow!("zenoh: recorder subscription: {e}"))?;
    let task = tokio::task::spawn_blocking(move || {
        while let Some(item) = rx.blocking_recv() {
            match item {
                Item::Sample(key, bytes, at) => {
                    recorder.message_at(&key, &bytes, at)?;
                    if let Some(t) = tap.as_ref().filter(|t| t.key == key) {
                        // The stopper may have gone (Ctrl-C); then nobody needs the copy.
                        let _ = t.tx.send(bytes);
                    }
                }
                Item::Stop => break,
            }
        }
        recorder.finish()
    });
    Ok(Live { subscriber, stop: tx, task })
}

/// Waits until the router of `session` has processed everything this session declared so far: a query goes
/// to the router on the same link as the declarations, after them, and its final reply comes back only once
/// the router has handled it.
pub async fn confirm(session: &zenoh::Session, team: &TeamId) -> Result<()> {
    let replies = session
        .get(probe(team))
        .timeout(std::time::Duration::from_secs(10))
        .await
        .map_err(|e| anyhow!("zenoh: recorder probe: {e}"))?;
    while replies.recv_async().await.is_ok() {}
    Ok(())
}

impl<W: Write + Seek + Send + 'static> Live<W> {
    /// Stops recording: everything received until now is written, then the file is finished.
    pub async fn finish(self) -> Result<(W, RecordSummary)> {
        let _ = self.subscriber.undeclare().await;
        let _ = self.stop.send(Item::Stop);
        let written = self.task.await.map_err(|e| anyhow!("recorder thread: {e}"))?;
        written.map_err(|e| anyhow!("recording: {e}"))
    }
}

/// The plant's recorder: `level` of the run `r` into memory, subscribed on the plant's `session` (before the
/// plant publishes anything); `None` for [`RecordLevel::Off`].
pub async fn start_in_memory(
    session: &zenoh::Session,
    r: &crate::config::Resolved,
    team: &TeamId,
    level: RecordLevel,
) -> Result<Option<Live<std::io::Cursor<Vec<u8>>>>> {
    if level == RecordLevel::Off {
        return Ok(None);
    }
    let rec = Recorder::new(std::io::Cursor::new(Vec::new()), r, team, level).map_err(|e| anyhow!("recording: {e}"))?;
    Ok(Some(start(session, team, rec).await?))
}

impl Live<std::io::Cursor<Vec<u8>>> {
    /// Stops a recording into memory and returns the file's bytes. A recording that failed is reported on
    /// stderr and given up: it never costs the run its own results.
    pub async fn finish_in_memory(self) -> Option<Vec<u8>> {
        match self.finish().await {
            Ok((w, _)) => Some(w.into_inner()),
            Err(e) => {
                eprintln!("warning: {e:#}: this run has no run.mcap");
                None
            }
        }
    }
}
