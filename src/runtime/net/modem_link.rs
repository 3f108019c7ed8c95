//! A vehicle's shares through a real acoustic modem (`auvtb agent --modem URL`) instead of the channel role.
//!
//! Each step the agent broadcasts its share as the standard acoustic frame ([`frame::encode`], fitted to
//! the modem's payload by [`fit_to_payload`]) and takes what the modem received since the last step as
//! its neighbours' shares (the sender and its step from the frame itself, not from the modem address).
//! Towards the channel role the vehicle transmits nothing, so the emulated links carry none of its shares:
//! a team with some vehicles on real modems runs two acoustic networks side by side, the real one among
//! those vehicles and the emulated one among the others. Over real water the run is no longer reproducible
//! step for step; every frame's fate is counted, and the modem's link faults are reported as they happen.

use crate::links::{fit_to_payload, leader_turn};
use auv_agents::controller::Share;
use auv_agents::link::frame;
use auv_modem::{BROADCAST, Modem, ModemEvent};
use auv_plant::VehicleId;
use std::time::Instant;

/// What became of the frames over the modem.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ModemCounts {
    /// Frames given to the modem.
    pub sent: u64,
    /// Frames the modem accepted or had acknowledged.
    pub accepted: u64,
    /// Frames the modem failed, or refused at send.
    pub failed: u64,
    /// Frames received and decoded.
    pub received: u64,
    /// Frames received that were not a share frame (another system on the channel, or corruption).
    pub undecodable: u64,
    /// Link faults (disconnections, protocol anomalies).
    pub faults: u64,
}

/// One vehicle's modem.
pub struct ModemLink {
    modem: Box<dyn Modem + Send>,
    me: VehicleId,
    started: Instant,
    label: String,
    /// Frames since the leader estimate last changed, and its hop count then ([`leader_turn`]).
    leader_sent: (Option<u8>, u64),
    /// The counts so far.
    pub counts: ModemCounts,
}

/// The step a frame carrying `field` (k mod 2¹⁶) was sent at, read at step k: the latest step ≤ k with
/// that field.
pub fn sent_step(field: u16, k: u64) -> u64 {
    k - (k.wrapping_sub(u64::from(field)) % (1 << 16)).min(k)
}

impl ModemLink {
    /// `modem` for vehicle `me`; `label` names it in messages (e.g. its URL).
    pub fn new(modem: Box<dyn Modem + Send>, me: VehicleId, label: impl Into<String>) -> Self {
        Self {
            modem,
            me,
            started: Instant::now(),
            label: label.into(),
            leader_sent: (None, 0),
            counts: ModemCounts::default(),
        }
    }

    fn now(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// The shares received since the last call, read at step k: (sender, send step, share).
    pub fn receive(&mut self, k: u64) -> Vec<(VehicleId, u64, Share)> {
        let mut got = Vec::new();
        let now = self.now();
        for event in self.modem.poll(now) {
            match event {
                ModemEvent::Received(r) => match frame::decode(&r.payload) {
                    Ok(f) if f.src != self.me => {
                        self.counts.received += 1;
                        got.push((f.src, sent_step(f.step, k), f.share));
                    }
                    Ok(_) => {}
                    Err(e) => {
                        self.counts.undecodable += 1;
                        eprintln!(
                            "warning: modem {}: a {}-byte frame from address {} is not a share frame ({e})",
                            self.label,
                            r.payload.len(),
                            r.src
                        );
                    }
                },
                ModemEvent::Delivered { .. } | ModemEvent::Sent { .. } => self.counts.accepted += 1,
                ModemEvent::Failed { reason, .. } => {
                    self.counts.failed += 1;
                    eprintln!("warning: modem {}: a share frame was not sent: {reason}", self.label);
                }
                ModemEvent::Connected { .. } => {}
                ModemEvent::Disconnected { fault, .. } | ModemEvent::Anomaly { fault, .. } => {
                    self.counts.faults += 1;
                    eprintln!("warning: modem {}: {fault}", self.label);
                }
            }
        }
        got
    }

    /// Broadcasts the share of step k as a standard frame fitted to the modem's payload.
    pub fn transmit(&mut self, k: u64, share: &Share) {
        let limit = self.modem.max_payload();
        let hops = share.leader.as_ref().map(|l| l.hops);
        if hops != self.leader_sent.0 {
            self.leader_sent = (hops, 0);
        }
        let turn = leader_turn(self.leader_sent.1);
        self.leader_sent.1 += 1;
        let me = self.me;
        let size = |s: &Share| frame::encode(me, k, s).map_or(usize::MAX, |b| b.len());
        let (fitted, _) = fit_to_payload(share.clone(), limit, turn, size);
        self.counts.sent += 1;
        let sent = frame::encode(me, k, &fitted)
            .map_err(|e| e.to_string())
            .and_then(|bytes| self.modem.send(self.now(), BROADCAST, &bytes).map_err(|e| e.to_string()));
        if let Err(e) = sent {
            self.counts.failed += 1;
            eprintln!("warning: modem {}: step {k}: the share frame was not sent: {e}", self.label);
        }
    }

    /// One line for the operator: the counts, and the frames still pending at the modem.
    pub fn report(&self) -> String {
        let c = self.counts;
        format!(
            "modem {}: {} share frames sent ({} accepted, {} failed, {} pending), {} received, {} undecodable, {} link faults",
            self.label,
            c.sent,
            c.accepted,
            c.failed,
            self.modem.pending(),
            c.received,
            c.undecodable,
            c.faults
        )
    }
}

#[cfg(test)]
mod tests {
    use super::sent_step;

    #[test]
    fn the_send_step_is_the_latest_with_the_frames_field() {
        assert_eq!(sent_step(7, 7), 7);
        assert_eq!(sent_step(6, 7), 6);
        assert_eq!(sent_step(65535, 65536), 65535);
        assert_eq!(sent_step(0, 65536 + 3), 65536);
        // A field from "the future" is a frame 2¹⁶ steps old (or, before step 2¹⁶, step 0 at the earliest).
        assert_eq!(sent_step(9, 65536 + 3), 9);
        assert_eq!(sent_step(9, 3), 0);
    }
}
