//! # auv-modem
//!
//! The boundary between the testbed and an acoustic modem: the [`Modem`] trait and its event and error types,
//! with no dependencies at all (build with `default-features = false`), so that a pure, deterministic channel
//! emulator can implement it as well as a real driver.
//!
//! With the default feature `tcp`:
//! - [`evologics`]: a driver for the EvoLogics S2C AT command interface over TCP
//!   ([`evologics::EvoLogicsModem`]), its sans-I/O codec ([`evologics::codec`]), the `evologics://HOST:PORT`
//!   URL form and a loopback simulator of several modems ([`evologics::sim`]).
//!
//! ## Contract
//!
//! Time is passed in explicitly (`now`, seconds of the caller's clock) and nothing blocks. Nothing is lost
//! silently: every frame accepted by [`Modem::send`] later yields exactly one terminal event from
//! [`Modem::poll`] ([`ModemEvent::Delivered`], [`ModemEvent::Sent`] or [`ModemEvent::Failed`] with a
//! [`FailReason`]) or is still counted by [`Modem::pending`]; a protocol problem becomes an event that names
//! the offending line ([`LinkFault`]).

#![warn(missing_docs)]

use std::fmt;

#[cfg(feature = "evologics")]
pub mod evologics;

/// The destination that addresses every other modem in range (the EvoLogics S2C broadcast address; an
/// implementation for a modem with another broadcast address maps it).
pub const BROADCAST: u16 = 255;

/// Names one frame given to [`Modem::send`]; the events about that frame carry it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FrameId(pub u64);

impl fmt::Display for FrameId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "frame #{}", self.0)
    }
}

/// What the modem reported about a received frame, where it reports it (`None`: not reported).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RxMeta {
    /// Received signal strength [dB re the modem's reference].
    pub rssi_db: Option<f64>,
    /// Signal integrity (EvoLogics: a dimensionless quality figure, higher is better).
    pub integrity: Option<f64>,
    /// One-way acoustic propagation time (s).
    pub propagation_time_s: Option<f64>,
    /// Relative velocity of the sender along the line of sight [m/s].
    pub relative_velocity_mps: Option<f64>,
    /// Duration of the reception (s).
    pub duration_s: Option<f64>,
    /// Whether the sender asked for a delivery acknowledgement.
    pub ack_requested: Option<bool>,
}

/// A frame received from another modem.
#[derive(Debug, Clone, PartialEq)]
pub struct Received {
    /// Acoustic address of the sender.
    pub src: u16,
    /// Destination the sender named ([`BROADCAST`] for all).
    pub dst: u16,
    /// Time of reception [s, the caller's clock].
    pub at: f64,
    /// The payload, byte for byte.
    pub payload: Vec<u8>,
    /// Reception metadata.
    pub meta: RxMeta,
}

/// A problem on the link between the host and the modem (not on the acoustic channel).
#[derive(Debug, Clone, PartialEq)]
pub enum LinkFault {
    /// Could not open the connection to the modem.
    ConnectFailed {
        /// Where the connection was tried, e.g. `evologics://10.0.0.2:9200`.
        endpoint: String,
        /// The operating system's or the timeout's words.
        detail: String,
    },
    /// The connection was closed or broke.
    Closed {
        /// What was seen (end of stream, the I/O error).
        detail: String,
    },
    /// A line from the modem could not be understood, or is not a valid reply to the command in flight.
    Garbled {
        /// The offending line, with non-printable bytes escaped.
        line: String,
        /// Why it was refused.
        detail: String,
    },
    /// The modem did not answer a command in time.
    ReplyTimeout {
        /// The command, with its data elided.
        command: String,
        /// How long the driver waited (s).
        waited_s: f64,
    },
    /// A line that is well formed but arrived when nothing explains it (no command in flight, or a delivery
    /// report that matches no frame); the connection is kept.
    Unexpected {
        /// The line.
        line: String,
        /// Why it is unexpected.
        detail: String,
    },
    /// The modem reported an error of its own, not the answer to a command (e.g. `ERROR EFAULT`).
    ModemError {
        /// The line.
        line: String,
    },
}

impl fmt::Display for LinkFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LinkFault::ConnectFailed { endpoint, detail } => write!(f, "could not connect to {endpoint}: {detail}"),
            LinkFault::Closed { detail } => write!(f, "connection to the modem lost: {detail}"),
            LinkFault::Garbled { line, detail } => write!(f, "garbled line from the modem \"{line}\": {detail}"),
            LinkFault::ReplyTimeout { command, waited_s } => {
                write!(f, "no reply to {command} within {waited_s} s")
            }
            LinkFault::Unexpected { line, detail } => write!(f, "unexpected line from the modem \"{line}\": {detail}"),
            LinkFault::ModemError { line } => write!(f, "the modem reported \"{line}\""),
        }
    }
}

/// Why a frame was not (known to be) delivered.
#[derive(Debug, Clone, PartialEq)]
pub enum FailReason {
    /// The modem transmitted the frame but the destination never acknowledged it (EvoLogics `FAILEDIM`).
    NotAcknowledged,
    /// The modem cancelled the transmission (EvoLogics `CANCELEDIM`).
    Canceled,
    /// The modem refused the command (EvoLogics `ERROR ...`); sending the same bytes again would be refused
    /// again.
    Rejected {
        /// The modem's reply line.
        reply: String,
    },
    /// The modem kept answering busy (EvoLogics `BUSY ...`) until the retry bound.
    Busy {
        /// How many busy replies the frame got.
        replies: u32,
        /// The last busy reply line.
        reply: String,
    },
    /// The frame could not be handed to the modem: the link failed while its command was in flight, this many
    /// times.
    GaveUp {
        /// Attempts made (each ended by a link fault).
        attempts: u32,
        /// The fault that ended the last attempt.
        last: LinkFault,
    },
    /// The modem accepted the frame, but its delivery report did not come in time (e.g. the connection was
    /// lost and the report with it, or the modem restarted): the outcome is unknown.
    ReportTimeout {
        /// How long the driver waited (s).
        waited_s: f64,
    },
}

impl fmt::Display for FailReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FailReason::NotAcknowledged => write!(f, "not acknowledged by the destination"),
            FailReason::Canceled => write!(f, "cancelled by the modem"),
            FailReason::Rejected { reply } => write!(f, "refused by the modem: \"{reply}\""),
            FailReason::Busy { replies, reply } => write!(f, "modem busy {replies} times (last: \"{reply}\")"),
            FailReason::GaveUp { attempts, last } => write!(f, "given up after {attempts} attempts: {last}"),
            FailReason::ReportTimeout { waited_s } => {
                write!(f, "accepted by the modem, but no delivery report within {waited_s} s: outcome unknown")
            }
        }
    }
}

/// Something that happened at the modem, returned in order by [`Modem::poll`].
#[derive(Debug, Clone, PartialEq)]
pub enum ModemEvent {
    /// A frame arrived.
    Received(Received),
    /// The destination acknowledged the frame (terminal).
    Delivered {
        /// The frame.
        id: FrameId,
        /// When the acknowledgement was reported [s, the caller's clock].
        at: f64,
    },
    /// The modem accepted the frame for transmission and no acknowledgement was asked for (broadcast, or
    /// acknowledgements off): nothing more will be known (terminal).
    Sent {
        /// The frame.
        id: FrameId,
        /// When the modem accepted it [s, the caller's clock].
        at: f64,
    },
    /// The frame was not (known to be) delivered (terminal).
    Failed {
        /// The frame.
        id: FrameId,
        /// When this became known [s, the caller's clock].
        at: f64,
        /// Why.
        reason: FailReason,
    },
    /// The link to the modem is up and the modem's address is known (first connection and every reconnection).
    Connected {
        /// When [s, the caller's clock].
        at: f64,
        /// The modem's own address as it reported it.
        address: u16,
    },
    /// The link to the modem went down (or could not be brought up); the implementation keeps reconnecting and
    /// frames not yet accepted by the modem wait.
    Disconnected {
        /// When [s, the caller's clock].
        at: f64,
        /// Why.
        fault: LinkFault,
    },
    /// A protocol oddity that did not cost the connection (named, never silently dropped).
    Anomaly {
        /// When [s, the caller's clock].
        at: f64,
        /// What.
        fault: LinkFault,
    },
}

impl ModemEvent {
    /// When the event happened [s, the caller's clock].
    pub fn at(&self) -> f64 {
        match self {
            ModemEvent::Received(r) => r.at,
            ModemEvent::Delivered { at, .. }
            | ModemEvent::Sent { at, .. }
            | ModemEvent::Failed { at, .. }
            | ModemEvent::Connected { at, .. }
            | ModemEvent::Disconnected { at, .. }
            | ModemEvent::Anomaly { at, .. } => *at,
        }
    }

    /// The frame whose fate this event settles, if it is a terminal event.
    pub fn terminal(&self) -> Option<FrameId> {
        match self {
            ModemEvent::Delivered { id, .. } | ModemEvent::Sent { id, .. } | ModemEvent::Failed { id, .. } => Some(*id),
            _ => None,
        }
    }
}

/// Why [`Modem::send`] refused a frame (nothing was queued).
#[derive(Debug, Clone, PartialEq)]
pub enum ModemError {
    /// The payload is longer than [`Modem::max_payload`].
    PayloadTooLarge {
        /// Its length (bytes).
        len: usize,
        /// The limit (bytes).
        max: usize,
    },
    /// The payload is empty.
    EmptyPayload,
    /// The destination is not an address this modem can name.
    InvalidAddress {
        /// The address given.
        dst: u16,
        /// The highest address this modem can name.
        max: u16,
    },
    /// Too many frames are pending.
    QueueFull {
        /// The bound.
        capacity: usize,
    },
    /// `now` is NaN or infinite.
    InvalidTime(f64),
    /// The modem's driver has stopped (its runtime was shut down).
    Closed,
}

impl fmt::Display for ModemError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ModemError::PayloadTooLarge { len, max } => {
                write!(f, "payload of {len} bytes exceeds the modem's {max} bytes per frame: split or compact it")
            }
            ModemError::EmptyPayload => write!(f, "empty payload: a frame carries at least one byte"),
            ModemError::InvalidAddress { dst, max } => {
                write!(f, "destination {dst} is not an address (0..={max}; {BROADCAST} is broadcast)")
            }
            ModemError::QueueFull { capacity } => {
                write!(f, "{capacity} frames are already pending: poll the modem and send less often")
            }
            ModemError::InvalidTime(t) => write!(f, "time {t} is not a finite number of seconds"),
            ModemError::Closed => write!(f, "the modem driver has stopped (its runtime was shut down)"),
        }
    }
}

impl std::error::Error for ModemError {}

/// The boundary between the testbed and an acoustic modem.
///
/// Synchronous and non-blocking: a pure channel emulator implements it directly, a real driver by handing
/// frames to, and collecting events from, a background task. Time is the caller's clock, passed in.
pub trait Modem {
    /// This modem's own acoustic address.
    fn address(&self) -> u16;

    /// Queues a frame for transmission at time `now` [s, the caller's clock] to `dst` ([`BROADCAST`] for all).
    /// Returns an id that later events name; the frame then yields exactly one terminal event.
    fn send(&mut self, now: f64, dst: u16, payload: &[u8]) -> Result<FrameId, ModemError>;

    /// Everything that happened up to `now`, in order: frames received, delivery confirmations and failures of
    /// sent frames, connection events.
    fn poll(&mut self, now: f64) -> Vec<ModemEvent>;

    /// Largest payload per frame (bytes) (64 for EvoLogics instant messages).
    fn max_payload(&self) -> usize;

    /// Frames accepted by [`Modem::send`] whose terminal event [`Modem::poll`] has not returned yet.
    fn pending(&self) -> usize;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terminal_events_name_their_frame() {
        let id = FrameId(7);
        assert_eq!(ModemEvent::Delivered { id, at: 1.0 }.terminal(), Some(id));
        assert_eq!(ModemEvent::Sent { id, at: 1.0 }.terminal(), Some(id));
        let failed = ModemEvent::Failed { id, at: 2.5, reason: FailReason::NotAcknowledged };
        assert_eq!(failed.terminal(), Some(id));
        assert_eq!(failed.at(), 2.5);
        assert_eq!(ModemEvent::Connected { at: 0.0, address: 1 }.terminal(), None);
    }

    #[test]
    fn errors_name_the_fix() {
        let e = ModemError::PayloadTooLarge { len: 70, max: 64 };
        assert!(e.to_string().contains("70") && e.to_string().contains("64"));
        let r = FailReason::GaveUp {
            attempts: 3,
            last: LinkFault::ReplyTimeout { command: "AT*SENDIM,5,2,ack,…".into(), waited_s: 5.0 },
        };
        assert!(r.to_string().contains("3 attempts") && r.to_string().contains("AT*SENDIM"));
    }
}
