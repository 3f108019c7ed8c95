//! The bridge's safety state machine (pure: every call gets the time, in µs of a monotonic clock).
//!
//! - Zero thrust unless the vehicle is engaged and commands are fresh.
//! - A command whose stamp is more than `stale_after` (100 ms) old on arrival is dropped and counted.
//! - With no accepted command for `zero_after` (180 ms) the output is zeros, sent at that instant (so they
//!   are on the bus within the 200 ms of ARCHITECTURE §7 even on a loaded machine) and then kept up at the
//!   normal rate (an ECU that stops hearing from us would only stop after its own 500 ms watchdog).
//! - Per-thruster feedback age gives healthy (≤ `degraded_after`), degraded (≤ `lost_after`) or lost.

use serde::{Deserialize, Serialize};

/// Timing thresholds [ms].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// Commands older than this on arrival are dropped.
    pub stale_after_ms: u64,
    /// With no accepted command for this long, send zeros.
    pub zero_after_ms: u64,
    /// Feedback older than this: degraded.
    pub degraded_after_ms: u64,
    /// Feedback older than this (or none yet): lost.
    pub lost_after_ms: u64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self { stale_after_ms: 100, zero_after_ms: 180, degraded_after_ms: 100, lost_after_ms: 500 }
    }
}

/// What happened to a received command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandVerdict {
    /// Taken as the current command.
    Accepted,
    /// Dropped: it was this old on arrival [µs].
    Stale {
        /// Age on arrival [µs].
        age_us: u64,
    },
    /// Dropped: it is older than the command already held.
    OutOfOrder,
}

/// Why the output is zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZeroReason {
    /// No command yet.
    NoCommand,
    /// The vehicle is not engaged.
    NotEngaged,
    /// No accepted command within `zero_after`.
    Timeout,
}

/// Thrusts to send now.
#[derive(Debug, Clone, PartialEq)]
pub struct GateOutput {
    /// Per-thruster thrust [N].
    pub thrust: Vec<f64>,
    /// Set when the output was forced to zero.
    pub zeroed: Option<ZeroReason>,
}

/// Command freshness and engagement.
#[derive(Debug, Clone)]
pub struct CommandGate {
    cfg: SafetyConfig,
    n: usize,
    last: Option<Held>,
    /// Commands accepted.
    pub accepted: u64,
    /// Commands dropped as stale or out of order.
    pub dropped: u64,
}

#[derive(Debug, Clone)]
struct Held {
    stamp_us: u64,
    received_us: u64,
    engaged: bool,
    thrust: Vec<f64>,
}

impl CommandGate {
    /// A gate for `n` thrusters.
    pub fn new(cfg: SafetyConfig, n: usize) -> Self {
        Self { cfg, n, last: None, accepted: 0, dropped: 0 }
    }

    /// A command stamped `stamp_us` arrives at `now_us`. Missing thrusts are zero, extra ones ignored,
    /// non-finite ones zero.
    pub fn on_command(&mut self, now_us: u64, stamp_us: u64, engaged: bool, thrust: &[f64]) -> CommandVerdict {
        let age_us = now_us.saturating_sub(stamp_us);
        if age_us > self.cfg.stale_after_ms * 1000 {
            self.dropped += 1;
            return CommandVerdict::Stale { age_us };
        }
        if self.last.as_ref().is_some_and(|h| stamp_us < h.stamp_us) {
            self.dropped += 1;
            return CommandVerdict::OutOfOrder;
        }
        let mut t: Vec<f64> = thrust.iter().take(self.n).map(|f| if f.is_finite() { *f } else { 0.0 }).collect();
        t.resize(self.n, 0.0);
        self.last = Some(Held { stamp_us, received_us: now_us, engaged, thrust: t });
        self.accepted += 1;
        CommandVerdict::Accepted
    }

    /// When the held command was accepted [µs since the Unix epoch]: the instant `zero_after` counts from.
    pub fn received_us(&self) -> Option<u64> {
        self.last.as_ref().map(|h| h.received_us)
    }

    /// The thrusts to send at `now_us`.
    /// When the held command times out (the first instant [`CommandGate::output`] gives zeros for it), while
    /// a non-zero command is held.
    pub fn timeout_at_us(&self) -> Option<u64> {
        self.last
            .as_ref()
            .filter(|h| h.engaged && h.thrust.iter().any(|f| *f != 0.0))
            .map(|h| h.received_us + self.cfg.zero_after_ms * 1000 + 1)
    }

    /// The output at `now_us`.
    pub fn output(&self, now_us: u64) -> GateOutput {
        let zero = |r| GateOutput { thrust: vec![0.0; self.n], zeroed: Some(r) };
        match &self.last {
            None => zero(ZeroReason::NoCommand),
            Some(h) if !h.engaged => zero(ZeroReason::NotEngaged),
            Some(h) if now_us.saturating_sub(h.received_us) > self.cfg.zero_after_ms * 1000 => {
                zero(ZeroReason::Timeout)
            }
            Some(h) => GateOutput { thrust: h.thrust.clone(), zeroed: None },
        }
    }
}

/// Health of one thruster's feedback.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Health {
    /// Fresh feedback.
    Healthy,
    /// Late feedback.
    Degraded,
    /// No feedback (or none yet).
    Lost,
}

/// Feedback ages per thruster.
#[derive(Debug, Clone)]
pub struct FeedbackHealth {
    cfg: SafetyConfig,
    last_us: Vec<Option<u64>>,
}

impl FeedbackHealth {
    /// For `n` thrusters, none heard yet.
    pub fn new(cfg: SafetyConfig, n: usize) -> Self {
        Self { cfg, last_us: vec![None; n] }
    }

    /// Feedback from thruster `i` at `now_us` (out-of-range indices are ignored).
    pub fn on_feedback(&mut self, i: usize, now_us: u64) {
        if let Some(s) = self.last_us.get_mut(i) {
            *s = Some(now_us);
        }
    }

    /// Health of thruster `i` at `now_us`.
    pub fn health(&self, i: usize, now_us: u64) -> Health {
        match self.last_us.get(i).copied().flatten() {
            None => Health::Lost,
            Some(t) => {
                let age = now_us.saturating_sub(t);
                if age <= self.cfg.degraded_after_ms * 1000 {
                    Health::Healthy
                } else if age <= self.cfg.lost_after_ms * 1000 {
                    Health::Degraded
                } else {
                    Health::Lost
                }
            }
        }
    }

    /// Health of every thruster.
    pub fn all(&self, now_us: u64) -> Vec<Health> {
        (0..self.last_us.len()).map(|i| self.health(i, now_us)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1000;

    fn gate() -> CommandGate {
        CommandGate::new(SafetyConfig::default(), 4)
    }

    #[test]
    fn zero_until_a_command_and_unless_engaged() {
        let mut g = gate();
        assert_eq!(g.output(0).zeroed, Some(ZeroReason::NoCommand));
        assert_eq!(g.on_command(10 * MS, 10 * MS, false, &[1.0; 4]), CommandVerdict::Accepted);
        let o = g.output(11 * MS);
        assert_eq!((o.thrust, o.zeroed), (vec![0.0; 4], Some(ZeroReason::NotEngaged)));
        g.on_command(20 * MS, 20 * MS, true, &[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(g.output(21 * MS).thrust, vec![1.0, 2.0, 3.0, 4.0]);
        // Disengaging takes effect at once.
        g.on_command(30 * MS, 30 * MS, false, &[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(g.output(30 * MS).zeroed, Some(ZeroReason::NotEngaged));
    }

    #[test]
    fn stale_command_dropped_at_100_ms() {
        let mut g = gate();
        assert_eq!(g.on_command(1000 * MS, 900 * MS, true, &[5.0; 4]), CommandVerdict::Accepted);
        assert_eq!(g.on_command(1000 * MS, 899 * MS, true, &[9.0; 4]), CommandVerdict::Stale { age_us: 101 * MS });
        assert_eq!(g.output(1001 * MS).thrust, vec![5.0; 4]);
        assert_eq!(g.on_command(1002 * MS, 950 * MS, true, &[7.0; 4]), CommandVerdict::Accepted);
        assert_eq!(g.on_command(1003 * MS, 940 * MS, true, &[8.0; 4]), CommandVerdict::OutOfOrder);
        assert_eq!((g.accepted, g.dropped), (2, 2));
        // A stamp from the future (clock skew) counts as fresh.
        assert_eq!(g.on_command(1004 * MS, 1010 * MS, true, &[1.0; 4]), CommandVerdict::Accepted);
    }

    #[test]
    fn zeros_after_the_timeout_without_commands() {
        let mut g = gate();
        let z = SafetyConfig::default().zero_after_ms * MS;
        assert!(z < 200 * MS, "zeros must be on the bus within 200 ms");
        assert_eq!(g.timeout_at_us(), None);
        g.on_command(0, 0, true, &[10.0, -10.0, f64::NAN]);
        assert_eq!(g.timeout_at_us(), Some(z + 1));
        assert_eq!(g.output(z).thrust, vec![10.0, -10.0, 0.0, 0.0]);
        let o = g.output(z + 1);
        assert_eq!((o.thrust, o.zeroed), (vec![0.0; 4], Some(ZeroReason::Timeout)));
        g.on_command(300 * MS, 300 * MS, true, &[1.0; 4]);
        assert_eq!(g.output(301 * MS).zeroed, None);
    }

    #[test]
    fn health_by_feedback_age() {
        let mut h = FeedbackHealth::new(SafetyConfig::default(), 2);
        assert_eq!(h.all(0), vec![Health::Lost, Health::Lost]);
        h.on_feedback(0, 1000 * MS);
        h.on_feedback(7, 1000 * MS);
        assert_eq!(h.health(0, 1100 * MS), Health::Healthy);
        assert_eq!(h.health(0, 1100 * MS + 1), Health::Degraded);
        assert_eq!(h.health(0, 1500 * MS), Health::Degraded);
        assert_eq!(h.health(0, 1500 * MS + 1), Health::Lost);
        assert_eq!(h.health(1, 1500 * MS), Health::Lost);
        assert_eq!(h.health(9, 0), Health::Lost);
    }
}
