//! The plant's presence as a unit or the channel sees it (its liveliness token `plant/0/alive`), and how
//! long they may wait for the plant's data of a step.
//!
//! Every step's data come from the plant, so a unit has one deadline per step: the startup timeout plus
//! the barrier timeout after it began to wait. Before the run's first step that is not enough: the plant
//! declares its token, then waits up to the startup timeout for every unit and then up to the startup
//! timeout again for their config digests ([`super::digest::check_agreement`]) before it publishes step 0.
//! A unit that began to wait when its own setup was done could give up on a plant still legitimately
//! starting (the HIL run on a loaded QEMU guest, 2026-12-22: "nothing from the plant for step 0"). So
//! until the first step, a plant that is present extends the deadline to its own startup budget counted
//! from its appearance; a plant whose token is withdrawn shortens it to [`PLANT_GRACE`].

use super::NetOptions;
use anyhow::{Result, anyhow};
use auv_plant::wire::{TeamId, keys};
use tokio::time::Instant;
use zenoh::sample::{Sample, SampleKind};

/// How long a unit waits for a plant whose liveliness token was withdrawn (a router restart withdraws it
/// too, and gives it back on reconnection).
pub const PLANT_GRACE: std::time::Duration = std::time::Duration::from_secs(5);

/// What a unit knows of the plant's token: when it appeared, and when it was withdrawn (if it is away).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PlantPresence {
    appeared: Option<Instant>,
    gone: Option<Instant>,
}

impl PlantPresence {
    /// Takes a change of the token at `at` into account.
    pub fn note(&mut self, kind: SampleKind, at: Instant) {
        match kind {
            SampleKind::Put => {
                self.appeared = Some(at);
                self.gone = None;
            }
            SampleKind::Delete => self.gone = Some(at),
        }
    }

    /// When the plant's token was withdrawn, if it is away.
    pub fn gone(&self) -> Option<Instant> {
        self.gone
    }

    /// Until when to wait for the plant's data of a step whose wait began at `began`; `started` once the
    /// run's first step came.
    pub fn deadline(&self, began: Instant, started: bool, opts: &NetOptions) -> Instant {
        let mut d = began + opts.startup_timeout + opts.barrier_timeout;
        if !started && let Some(a) = self.appeared {
            d = d.max(a + 2 * opts.startup_timeout + opts.barrier_timeout);
        }
        match self.gone {
            Some(g) => d.min(g + PLANT_GRACE),
            None => d,
        }
    }
}

/// The plant's liveliness, followed on a session.
pub struct PlantWatch {
    sub: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<Sample>>,
    /// What is known so far.
    pub presence: PlantPresence,
}

impl PlantWatch {
    /// Subscribes to the plant's token (with history: a plant already up is seen at once).
    pub async fn new(session: &zenoh::Session, team: &TeamId) -> Result<Self> {
        let sub = session
            .liveliness()
            .declare_subscriber(keys::alive(team, keys::Role::Plant, 0))
            .history(true)
            .await
            .map_err(|e| anyhow!("zenoh: {e}"))?;
        Ok(Self { sub, presence: PlantPresence::default() })
    }

    /// Waits for the next change of the token and notes it; `false` when the session closed.
    pub async fn changed(&mut self) -> bool {
        match self.sub.recv_async().await {
            Ok(s) => {
                self.presence.note(s.kind(), Instant::now());
                true
            }
            Err(_) => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn opts() -> NetOptions {
        NetOptions {
            startup_timeout: Duration::from_secs(20),
            barrier_timeout: Duration::from_secs(5),
            ..NetOptions::default()
        }
    }

    #[test]
    fn a_present_plant_gets_its_startup_budget_before_the_first_step_only() {
        let t0 = Instant::now();
        let o = opts();
        let mut p = PlantPresence::default();
        // No plant seen: the unit's own deadline.
        assert_eq!(p.deadline(t0, false, &o), t0 + Duration::from_secs(25));
        // The plant appeared 10 s after the unit began to wait: presence (20 s) and agreement (20 s) counted
        // from then, plus the barrier.
        p.note(SampleKind::Put, t0 + Duration::from_secs(10));
        assert_eq!(p.deadline(t0, false, &o), t0 + Duration::from_secs(55));
        // Once the run started, every step has the unit's own deadline again.
        assert_eq!(p.deadline(t0, true, &o), t0 + Duration::from_secs(25));
        // A plant long present does not shorten a later wait.
        assert_eq!(p.deadline(t0 + Duration::from_secs(100), false, &o), t0 + Duration::from_secs(125));
    }

    #[test]
    fn a_withdrawn_token_leaves_the_grace_and_a_new_one_restores_the_wait() {
        let t0 = Instant::now();
        let o = opts();
        let mut p = PlantPresence::default();
        p.note(SampleKind::Put, t0);
        p.note(SampleKind::Delete, t0 + Duration::from_secs(1));
        assert_eq!(p.gone(), Some(t0 + Duration::from_secs(1)));
        assert_eq!(p.deadline(t0, false, &o), t0 + Duration::from_secs(1) + PLANT_GRACE);
        assert_eq!(p.deadline(t0, true, &o), t0 + Duration::from_secs(1) + PLANT_GRACE);
        p.note(SampleKind::Put, t0 + Duration::from_secs(2));
        assert_eq!(p.gone(), None);
        assert_eq!(p.deadline(t0, true, &o), t0 + Duration::from_secs(25));
    }
}
