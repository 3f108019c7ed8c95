//! How a role that follows the plant's clock waits: what it heard from the plant ([`PlantInbox`]), what it
//! repeats while it waits ([`Resender`], see [`super::RESEND_EVERY`]), and the wait itself ([`listen`]),
//! shared by the control units ([`super::unit`]) and the channel ([`super::channel`]).

use super::presence::PlantWatch;
use super::{Outbox, PlantNews, Positions, Samples};
use anyhow::Result;
use auv_plant::wire::TeamId;
use auv_plant::wire::keys::Key;
use std::collections::BTreeMap;
use tokio::time::{Instant, timeout_at};
use zenoh::sample::Sample;

/// What a role has heard from the plant: ground truth by step, the step the run stopped at, and the
/// messages it rejected.
#[derive(Debug, Default)]
pub struct PlantInbox {
    /// Ground truth (true horizontal positions) by step.
    pub truth: BTreeMap<u64, Positions>,
    /// The last step of a run that ended early (divergence), once the plant said so.
    pub stop_at: Option<u64>,
    /// Messages that did not decode or came from the wrong sender.
    pub rejected: u64,
}

impl PlantInbox {
    /// Takes the plant's clock or truth sample (`key`, already parsed); `false` when `key` is neither.
    pub fn take(&mut self, team: &TeamId, key: &Key, bytes: &[u8], k: u64) -> bool {
        if !matches!(key, Key::Clock | Key::Truth) {
            return false;
        }
        match super::plant_news(team, key, bytes, k) {
            PlantNews::Stop(step) => self.stop_at = Some(step),
            PlantNews::Truth(step, xy) => {
                self.truth.insert(step, xy);
            }
            PlantNews::Nothing => {}
            PlantNews::Rejected => self.rejected += 1,
        }
        true
    }

    /// Whether the run ended before step k.
    pub fn stopped_before(&self, k: u64) -> bool {
        self.stop_at.is_some_and(|s| s < k)
    }
}

/// What a role last published, repeated every [`super::RESEND_EVERY`] while it waits.
pub struct Resender {
    outbox: Outbox,
    last: Vec<(String, Vec<u8>)>,
    next: Instant,
}

impl Resender {
    /// Nothing sent yet, on `session`.
    pub fn new(session: &zenoh::Session) -> Self {
        Self { outbox: Outbox::new(session), last: Vec::new(), next: Instant::now() + super::RESEND_EVERY }
    }

    /// The publishers.
    pub fn outbox(&self) -> &Outbox {
        &self.outbox
    }

    /// Publishes `messages` (key, bytes) in order and keeps them to repeat.
    pub async fn send(&mut self, messages: Vec<(String, Vec<u8>)>) -> Result<()> {
        self.last = messages;
        self.resend().await
    }

    /// Publishes the kept messages again and schedules the next repeat.
    pub async fn resend(&mut self) -> Result<()> {
        self.outbox.resend(&self.last).await?;
        self.next = Instant::now() + super::RESEND_EVERY;
        Ok(())
    }
}

/// What came while a role listened.
pub enum Heard {
    /// A sample of its subscriptions.
    Sample(Sample),
    /// Nothing yet: it repeated what it last sent.
    Resent,
    /// The plant's liveliness changed (the deadline may have moved).
    PlantChanged,
}

/// Why listening ended without a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Silence {
    /// The Zenoh session closed.
    Closed,
    /// The deadline passed with the plant's token withdrawn.
    PlantLeft,
    /// The deadline passed.
    TimedOut,
}

/// Waits until `until` for the next sample, the next repeat of what was sent, or a change of the plant's
/// presence, whichever comes first.
pub async fn listen(
    samples: &mut Samples,
    plant: &mut PlantWatch,
    until: Instant,
    resender: &mut Resender,
) -> Result<Result<Heard, Silence>> {
    tokio::select! {
        _ = tokio::time::sleep_until(resender.next), if !resender.last.is_empty() => {
            resender.resend().await?;
            Ok(Ok(Heard::Resent))
        }
        s = timeout_at(until, samples.recv()) => Ok(match s {
            Ok(Some(sample)) => Ok(Heard::Sample(sample)),
            Ok(None) => Err(Silence::Closed),
            Err(_) if plant.presence.gone().is_some() => Err(Silence::PlantLeft),
            Err(_) => Err(Silence::TimedOut),
        }),
        open = plant.changed() => Ok(if open { Ok(Heard::PlantChanged) } else { Err(Silence::Closed) }),
    }
}
