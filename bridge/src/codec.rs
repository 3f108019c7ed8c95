//! The wire codec: CAN frames described by a DBC file (default `configs/can/vesc.dbc`, the VESC protocol).
//!
//! VESC uses 29-bit extended ids `cmd << 8 | node` with big-endian signals. The DBC lists each message
//! once, for node 0; the low byte of a received id is the controller (node) id. Encoding rounds to the
//! nearest raw value (never truncates) and rejects values that do not fit the signal; decoding rejects
//! standard ids, unknown commands and a wrong DLC, and counts every rejection.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};

use can_dbc::{ByteOrder, Dbc, MessageId, ValueType};

mod candump;
pub use candump::{CAN_ERR_FLAG, CandumpError, candump_line, parse_candump_line};
pub(crate) use candump::{from_socketcan, to_socketcan};

/// The default DBC profile, compiled in (the same text as `configs/can/vesc.dbc`).
pub const VESC_DBC: &str = include_str!("../../configs/can/vesc.dbc");

/// VESC command numbers (the id's bits 8..15).
pub mod cmd {
    /// SET_DUTY.
    pub const SET_DUTY: u8 = 0;
    /// SET_CURRENT.
    pub const SET_CURRENT: u8 = 1;
    /// SET_RPM.
    pub const SET_RPM: u8 = 3;
    /// STATUS.
    pub const STATUS: u8 = 9;
    /// STATUS_4.
    pub const STATUS_4: u8 = 16;
    /// STATUS_5.
    pub const STATUS_5: u8 = 27;
}

/// A classic CAN frame as the codec sees it (no socket types, so it is testable anywhere).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame {
    /// The identifier without flags (11 or 29 bits).
    pub id: u32,
    /// 29-bit identifier.
    pub extended: bool,
    /// Remote transmission request (no data).
    pub rtr: bool,
    /// An error frame (`id` holds the error class bits).
    pub error: bool,
    /// Data length code (0..=8).
    pub len: u8,
    /// Payload; bytes past `len` are zero.
    pub data: [u8; 8],
}

impl Frame {
    /// An extended data frame; `data` longer than 8 bytes is cut to 8.
    pub fn extended(id: u32, data: &[u8]) -> Self {
        let mut d = [0u8; 8];
        let len = data.len().min(8);
        d[..len].copy_from_slice(&data[..len]);
        Self { id: id & 0x1FFF_FFFF, extended: true, rtr: false, error: false, len: len as u8, data: d }
    }

    /// The payload bytes.
    pub fn payload(&self) -> &[u8] {
        &self.data[..usize::from(self.len.min(8))]
    }
}

/// Loading a DBC profile failed; the message names the message or signal and the fix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LoadError {
    /// The text is not a DBC file.
    #[error("DBC parse error: {0}")]
    Parse(String),
    /// A message the VESC profile needs is absent.
    #[error(
        "DBC has no message {0}: the VESC profile needs SET_DUTY, SET_CURRENT, SET_RPM, STATUS, STATUS_4, STATUS_5"
    )]
    MissingMessage(&'static str),
    /// A signal the VESC profile needs is absent.
    #[error("DBC message {message} has no signal {signal}")]
    MissingSignal {
        /// Message name.
        message: &'static str,
        /// Signal name.
        signal: &'static str,
    },
    /// A message is not a VESC id.
    #[error("DBC message {name} (id {id:#x}): VESC messages need an extended id cmd << 8 with node 0")]
    BadId {
        /// Message name.
        name: String,
        /// Raw id.
        id: u32,
    },
    /// A signal does not fit its message.
    #[error("DBC signal {message}.{signal}: {fix}")]
    BadSignal {
        /// Message name.
        message: String,
        /// Signal name.
        signal: String,
        /// What is wrong.
        fix: &'static str,
    },
}

/// Encoding a value failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EncodeError {
    /// The value does not fit the signal's raw range.
    #[error("{signal} = {value} does not fit the signal (range {min} ..= {max})")]
    OutOfRange {
        /// Signal name.
        signal: String,
        /// Physical value.
        value: f64,
        /// Smallest physical value.
        min: f64,
        /// Largest physical value.
        max: f64,
    },
    /// NaN or infinite.
    #[error("{signal} = {value}: must be finite")]
    NotFinite {
        /// Signal name.
        signal: String,
        /// Value.
        value: f64,
    },
    /// The command number has no message in the DBC.
    #[error("command {0}: no such message in the DBC profile")]
    UnknownMessage(u8),
}

/// A received frame was rejected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// An 11-bit id (VESC uses only 29-bit ids).
    #[error("standard id {0:#05x}: the VESC profile uses 29-bit ids only")]
    StandardId(u32),
    /// An id whose command is not in the DBC.
    #[error("unknown id {0:#010x}: no DBC message for command {1}")]
    UnknownId(u32, u32),
    /// The DLC does not match the DBC.
    #[error("{message} from node {node}: DLC {got}, expected {expected}")]
    WrongDlc {
        /// Message name.
        message: String,
        /// Node id.
        node: u8,
        /// DLC on the bus.
        got: u8,
        /// DLC in the DBC.
        expected: u8,
    },
    /// An error or remote frame (not data).
    #[error("not a data frame")]
    NotData,
}

/// Counters of decoded and rejected frames.
#[derive(Debug, Default)]
pub struct DecodeCounters {
    /// Frames decoded.
    pub ok: AtomicU64,
    /// Standard or unknown ids.
    pub unknown_id: AtomicU64,
    /// Wrong DLC.
    pub wrong_dlc: AtomicU64,
    /// Error or remote frames passed to the decoder.
    pub not_data: AtomicU64,
}

/// A snapshot of [`DecodeCounters`].
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct DecodeStats {
    /// Frames decoded.
    pub ok: u64,
    /// Standard or unknown ids.
    pub unknown_id: u64,
    /// Wrong DLC.
    pub wrong_dlc: u64,
    /// Error or remote frames.
    pub not_data: u64,
}

#[derive(Debug, Clone)]
struct SignalDef {
    name: String,
    start_bit: u32,
    size: u32,
    big_endian: bool,
    signed: bool,
    factor: f64,
    offset: f64,
}

impl SignalDef {
    fn raw_range(&self) -> (i64, i64) {
        if self.signed {
            (-(1i64 << (self.size - 1)), (1i64 << (self.size - 1)) - 1)
        } else {
            (0, ((1u64 << self.size) - 1) as i64)
        }
    }

    fn phys_range(&self) -> (f64, f64) {
        let (lo, hi) = self.raw_range();
        let (a, b) = (lo as f64 * self.factor + self.offset, hi as f64 * self.factor + self.offset);
        (a.min(b), a.max(b))
    }

    /// Bit positions (byte·8 + bit) from the value's MSB to its LSB.
    fn bit_positions(&self) -> Vec<u32> {
        let mut out = Vec::with_capacity(self.size as usize);
        if self.big_endian {
            let mut pos = self.start_bit;
            for _ in 0..self.size {
                out.push(pos);
                pos = if pos.is_multiple_of(8) { pos + 15 } else { pos - 1 };
            }
        } else {
            for i in (0..self.size).rev() {
                out.push(self.start_bit + i);
            }
        }
        out
    }

    fn encode_into(&self, value: f64, data: &mut [u8; 8]) -> Result<(), EncodeError> {
        if !value.is_finite() {
            return Err(EncodeError::NotFinite { signal: self.name.clone(), value });
        }
        let raw = ((value - self.offset) / self.factor).round();
        let (lo, hi) = self.raw_range();
        if raw < lo as f64 || raw > hi as f64 {
            let (min, max) = self.phys_range();
            return Err(EncodeError::OutOfRange { signal: self.name.clone(), value, min, max });
        }
        let bits = raw as i64 as u64;
        for (k, pos) in self.bit_positions().into_iter().enumerate() {
            let bit = (bits >> (self.size as usize - 1 - k)) & 1;
            let (byte, b) = ((pos / 8) as usize, pos % 8);
            if bit == 1 {
                data[byte] |= 1 << b;
            } else {
                data[byte] &= !(1 << b);
            }
        }
        Ok(())
    }

    fn decode(&self, data: &[u8; 8]) -> f64 {
        let mut bits: u64 = 0;
        for pos in self.bit_positions() {
            let (byte, b) = ((pos / 8) as usize, pos % 8);
            bits = (bits << 1) | u64::from((data[byte] >> b) & 1);
        }
        let raw = if self.signed && self.size < 64 && bits >> (self.size - 1) & 1 == 1 {
            (bits | !((1u64 << self.size) - 1)) as i64
        } else {
            bits as i64
        };
        raw as f64 * self.factor + self.offset
    }
}

#[derive(Debug, Clone)]
struct MessageDef {
    name: String,
    dlc: u8,
    signals: Vec<SignalDef>,
}

/// A motor command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// SET_DUTY: duty cycle −1..1.
    Duty(f64),
    /// SET_CURRENT: motor current [A].
    Current(f64),
    /// SET_RPM: electrical rpm.
    Rpm(f64),
}

/// Feedback from a controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Feedback {
    /// STATUS.
    Status {
        /// Electrical rpm.
        erpm: f64,
        /// Motor current [A].
        current: f64,
        /// Duty cycle.
        duty: f64,
    },
    /// STATUS_4.
    Status4 {
        /// MOSFET temperature [°C].
        temp_fet: f64,
        /// Motor temperature [°C].
        temp_motor: f64,
        /// Input current [A].
        current_in: f64,
        /// PID position [deg].
        pid_pos: f64,
    },
    /// STATUS_5.
    Status5 {
        /// Tachometer count.
        tachometer: f64,
        /// Input voltage [V].
        v_in: f64,
    },
}

/// A decoded frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    /// A command (as the ECU sees it).
    Command(Command),
    /// Feedback (as the bridge sees it).
    Feedback(Feedback),
}

/// Every signal of a decoded frame: (command, node, message name, (signal, physical value)…).
pub type DecodedSignals<'a> = (u8, u8, &'a str, Vec<(&'a str, f64)>);

/// The DBC-driven VESC codec. Decoding takes `&self`; rejection counters are atomic.
#[derive(Debug)]
pub struct VescCodec {
    messages: BTreeMap<u8, MessageDef>,
    counters: DecodeCounters,
}

const REQUIRED: [(&str, u8, &[&str]); 6] = [
    ("SET_DUTY", cmd::SET_DUTY, &["duty"]),
    ("SET_CURRENT", cmd::SET_CURRENT, &["current"]),
    ("SET_RPM", cmd::SET_RPM, &["erpm"]),
    ("STATUS", cmd::STATUS, &["erpm", "current", "duty"]),
    ("STATUS_4", cmd::STATUS_4, &["temp_fet", "temp_motor", "current_in", "pid_pos"]),
    ("STATUS_5", cmd::STATUS_5, &["tachometer", "v_in"]),
];

impl VescCodec {
    /// The compiled-in default profile.
    pub fn vesc_default() -> Result<Self, LoadError> {
        Self::from_dbc(VESC_DBC)
    }

    /// Loads a profile from DBC text; every message must be a VESC id `cmd << 8` and the VESC messages and
    /// signals must be present.
    pub fn from_dbc(text: &str) -> Result<Self, LoadError> {
        let dbc = Dbc::try_from(text).map_err(|e| LoadError::Parse(e.to_string()))?;
        let mut messages = BTreeMap::new();
        for m in &dbc.messages {
            let id = match m.id {
                MessageId::Extended(id) if id & !0xFF00 == 0 => id,
                other => return Err(LoadError::BadId { name: m.name.clone(), id: other.raw() & 0x1FFF_FFFF }),
            };
            let dlc = u8::try_from(m.size).ok().filter(|d| *d <= 8).ok_or_else(|| LoadError::BadSignal {
                message: m.name.clone(),
                signal: String::new(),
                fix: "message size must be 0..=8 bytes (classic CAN)",
            })?;
            let mut signals = Vec::new();
            for s in &m.signals {
                let bad = |fix| LoadError::BadSignal { message: m.name.clone(), signal: s.name.clone(), fix };
                if s.size == 0 || s.size > 32 {
                    return Err(bad("size must be 1..=32 bits"));
                }
                if !s.factor.is_finite() || s.factor == 0.0 || !s.offset.is_finite() {
                    return Err(bad("factor must be finite and non-zero, offset finite"));
                }
                let def = SignalDef {
                    name: s.name.clone(),
                    start_bit: u32::try_from(s.start_bit).map_err(|_| bad("start bit out of range"))?,
                    size: s.size as u32,
                    big_endian: s.byte_order == ByteOrder::BigEndian,
                    signed: s.value_type == ValueType::Signed,
                    factor: s.factor,
                    offset: s.offset,
                };
                // Every bit must lie inside the message (also guards against underflow in big-endian walks).
                let fits = if def.big_endian {
                    let mut pos = i64::from(def.start_bit);
                    let mut ok = true;
                    for _ in 0..def.size {
                        ok &= pos >= 0 && pos < i64::from(dlc) * 8;
                        pos = if pos % 8 == 0 { pos + 15 } else { pos - 1 };
                    }
                    ok
                } else {
                    def.start_bit + def.size <= u32::from(dlc) * 8
                };
                if !fits {
                    return Err(bad("signal bits extend past the message length"));
                }
                signals.push(def);
            }
            messages.insert(((id >> 8) & 0xFF) as u8, MessageDef { name: m.name.clone(), dlc, signals });
        }
        for (name, c, sigs) in REQUIRED {
            let m = messages.get(&c).filter(|m| m.name == name).ok_or(LoadError::MissingMessage(name))?;
            for s in sigs {
                if !m.signals.iter().any(|d| d.name == *s) {
                    return Err(LoadError::MissingSignal { message: name, signal: s });
                }
            }
        }
        Ok(Self { messages, counters: DecodeCounters::default() })
    }

    /// Encodes the named signals of command `cmd` for `node`; signals not given are zero.
    pub fn encode_signals(&self, cmd: u8, node: u8, values: &[(&str, f64)]) -> Result<Frame, EncodeError> {
        let m = self.messages.get(&cmd).ok_or(EncodeError::UnknownMessage(cmd))?;
        let mut data = [0u8; 8];
        for s in &m.signals {
            let v = values.iter().find(|(n, _)| *n == s.name).map_or(0.0, |(_, v)| *v);
            s.encode_into(v, &mut data)?;
        }
        Ok(Frame::extended(u32::from(cmd) << 8 | u32::from(node), &data[..usize::from(m.dlc)]))
    }

    /// Encodes a motor command.
    pub fn encode_command(&self, node: u8, command: &Command) -> Result<Frame, EncodeError> {
        match *command {
            Command::Duty(d) => self.encode_signals(cmd::SET_DUTY, node, &[("duty", d)]),
            Command::Current(a) => self.encode_signals(cmd::SET_CURRENT, node, &[("current", a)]),
            Command::Rpm(r) => self.encode_signals(cmd::SET_RPM, node, &[("erpm", r)]),
        }
    }

    /// Encodes feedback (used by the ECU simulator).
    pub fn encode_feedback(&self, node: u8, feedback: &Feedback) -> Result<Frame, EncodeError> {
        match *feedback {
            Feedback::Status { erpm, current, duty } => {
                self.encode_signals(cmd::STATUS, node, &[("erpm", erpm), ("current", current), ("duty", duty)])
            }
            Feedback::Status4 { temp_fet, temp_motor, current_in, pid_pos } => self.encode_signals(
                cmd::STATUS_4,
                node,
                &[("temp_fet", temp_fet), ("temp_motor", temp_motor), ("current_in", current_in), ("pid_pos", pid_pos)],
            ),
            Feedback::Status5 { tachometer, v_in } => {
                self.encode_signals(cmd::STATUS_5, node, &[("tachometer", tachometer), ("v_in", v_in)])
            }
        }
    }

    /// Decodes every signal of a frame: (command, node, message name, signals). Counts rejections.
    pub fn decode_signals(&self, frame: &Frame) -> Result<DecodedSignals<'_>, DecodeError> {
        let r = self.decode_inner(frame);
        let c = &self.counters;
        match &r {
            Ok(_) => c.ok.fetch_add(1, Ordering::Relaxed),
            Err(DecodeError::StandardId(_) | DecodeError::UnknownId(..)) => {
                c.unknown_id.fetch_add(1, Ordering::Relaxed)
            }
            Err(DecodeError::WrongDlc { .. }) => c.wrong_dlc.fetch_add(1, Ordering::Relaxed),
            Err(DecodeError::NotData) => c.not_data.fetch_add(1, Ordering::Relaxed),
        };
        r
    }

    fn decode_inner(&self, frame: &Frame) -> Result<DecodedSignals<'_>, DecodeError> {
        if frame.error || frame.rtr {
            return Err(DecodeError::NotData);
        }
        if !frame.extended {
            return Err(DecodeError::StandardId(frame.id));
        }
        let id = frame.id & 0x1FFF_FFFF;
        let c = id >> 8;
        let node = (id & 0xFF) as u8;
        let m = u8::try_from(c).ok().and_then(|c| self.messages.get(&c)).ok_or(DecodeError::UnknownId(id, c))?;
        if frame.len != m.dlc {
            return Err(DecodeError::WrongDlc { message: m.name.clone(), node, got: frame.len, expected: m.dlc });
        }
        let values = m.signals.iter().map(|s| (s.name.as_str(), s.decode(&frame.data))).collect();
        Ok((c as u8, node, m.name.as_str(), values))
    }

    /// Decodes a frame into a typed message and its node id. Counts rejections.
    pub fn decode(&self, frame: &Frame) -> Result<(u8, Message), DecodeError> {
        let (c, node, _, v) = self.decode_signals(frame)?;
        let g = |n: &str| v.iter().find(|(s, _)| *s == n).map_or(0.0, |(_, x)| *x);
        let msg = match c {
            cmd::SET_DUTY => Message::Command(Command::Duty(g("duty"))),
            cmd::SET_CURRENT => Message::Command(Command::Current(g("current"))),
            cmd::SET_RPM => Message::Command(Command::Rpm(g("erpm"))),
            cmd::STATUS => {
                Message::Feedback(Feedback::Status { erpm: g("erpm"), current: g("current"), duty: g("duty") })
            }
            cmd::STATUS_4 => Message::Feedback(Feedback::Status4 {
                temp_fet: g("temp_fet"),
                temp_motor: g("temp_motor"),
                current_in: g("current_in"),
                pid_pos: g("pid_pos"),
            }),
            cmd::STATUS_5 => Message::Feedback(Feedback::Status5 { tachometer: g("tachometer"), v_in: g("v_in") }),
            other => return Err(DecodeError::UnknownId(frame.id, u32::from(other))),
        };
        Ok((node, msg))
    }

    /// Counters of decoded and rejected frames.
    pub fn stats(&self) -> DecodeStats {
        let c = &self.counters;
        DecodeStats {
            ok: c.ok.load(Ordering::Relaxed),
            unknown_id: c.unknown_id.load(Ordering::Relaxed),
            wrong_dlc: c.wrong_dlc.load(Ordering::Relaxed),
            not_data: c.not_data.load(Ordering::Relaxed),
        }
    }
}

#[cfg(test)]
mod tests;
