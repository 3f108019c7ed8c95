//! The wire codec: CAN frames described by a DBC file (default `configs/can/vesc.dbc`, the VESC protocol).
//!
//! VESC uses 29-bit extended ids `cmd << 8 | node` with big-endian signals. The DBC lists each message
//! once, for node 0; the low byte of a received id is the controller (node) id. Encoding rounds to the
//! nearest raw value (never truncates) and rejects values that do not fit the signal; decoding rejects
//! standard ids, unknown commands and a wrong DLC, and counts every rejection.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::atomic::{AtomicU64, Ordering};

use can_dbc::{ByteOrder, Dbc, MessageId, ValueType};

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

/// CAN_ERR_FLAG, as candump prints it in error frames' ids.
pub const CAN_ERR_FLAG: u32 = 0x2000_0000;

/// Formats one frame as a candump log line: `(sec.usec) iface ID#DATA`.
pub fn candump_line(t_us: u64, iface: &str, frame: &Frame) -> String {
    let mut s = format!("({}.{:06}) {iface} ", t_us / 1_000_000, t_us % 1_000_000);
    if frame.error {
        let _ = write!(s, "{:08X}#", (frame.id & 0x1FFF_FFFF) | CAN_ERR_FLAG);
    } else if frame.extended {
        let _ = write!(s, "{:08X}#", frame.id & 0x1FFF_FFFF);
    } else {
        let _ = write!(s, "{:03X}#", frame.id & 0x7FF);
    }
    if frame.rtr {
        s.push('R');
    } else {
        for b in frame.payload() {
            let _ = write!(s, "{b:02X}");
        }
    }
    s
}

/// A candump log line that could not be parsed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("candump line {line:?}: {what}")]
pub struct CandumpError {
    /// The line.
    pub line: String,
    /// What is wrong.
    pub what: &'static str,
}

/// Parses a candump log line into (time [µs], interface, frame).
pub fn parse_candump_line(line: &str) -> Result<(u64, String, Frame), CandumpError> {
    let err = |what| CandumpError { line: line.to_string(), what };
    let mut parts = line.split_whitespace();
    let ts = parts.next().ok_or(err("empty line"))?;
    let ts = ts.strip_prefix('(').and_then(|t| t.strip_suffix(')')).ok_or(err("timestamp must be (sec.usec)"))?;
    let (sec, usec) = ts.split_once('.').ok_or(err("timestamp must be (sec.usec)"))?;
    if usec.len() != 6 {
        return Err(err("timestamp needs 6 microsecond digits"));
    }
    let sec: u64 = sec.parse().map_err(|_| err("bad seconds"))?;
    let usec: u64 = usec.parse().map_err(|_| err("bad microseconds"))?;
    let iface = parts.next().ok_or(err("missing interface"))?.to_string();
    let body = parts.next().ok_or(err("missing ID#DATA"))?;
    if parts.next().is_some() {
        return Err(err("trailing text"));
    }
    let (id_s, data_s) = body.split_once('#').ok_or(err("missing '#'"))?;
    let id = u32::from_str_radix(id_s, 16).map_err(|_| err("id is not hex"))?;
    let (extended, error, id) = match id_s.len() {
        3 if id <= 0x7FF => (false, false, id),
        8 if id & CAN_ERR_FLAG != 0 => (true, true, id & 0x1FFF_FFFF),
        8 if id <= 0x1FFF_FFFF => (true, false, id),
        _ => return Err(err("id must be 3 hex digits (11-bit) or 8 (29-bit)")),
    };
    let mut frame = Frame { id, extended, rtr: false, error, len: 0, data: [0; 8] };
    if data_s.starts_with('R') {
        frame.rtr = true;
    } else {
        if data_s.len() % 2 != 0 || data_s.len() > 16 {
            return Err(err("data must be 0..8 bytes of two hex digits"));
        }
        for (i, chunk) in data_s.as_bytes().chunks(2).enumerate() {
            let hex = std::str::from_utf8(chunk).map_err(|_| err("data is not hex"))?;
            frame.data[i] = u8::from_str_radix(hex, 16).map_err(|_| err("data is not hex"))?;
        }
        frame.len = (data_s.len() / 2) as u8;
    }
    // Seconds beyond u64::MAX µs (≈ 5.8e5 years) would overflow: reject them rather than wrap.
    let t = sec.checked_mul(1_000_000).and_then(|us| us.checked_add(usec)).ok_or(err("timestamp out of range"))?;
    Ok((t, iface, frame))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn codec() -> VescCodec {
        VescCodec::vesc_default().unwrap()
    }

    fn hex(f: &Frame) -> String {
        candump_line(0, "x", f).split_once(' ').unwrap().1.split_once(' ').unwrap().1.to_string()
    }

    fn frame(line: &str) -> Frame {
        parse_candump_line(&format!("(0.000000) can0 {line}")).unwrap().2
    }

    #[test]
    fn the_file_matches_the_compiled_profile() {
        let on_disk = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/can/vesc.dbc")).unwrap();
        assert_eq!(on_disk, VESC_DBC);
    }

    #[test]
    fn set_current_fixed_vector() {
        let f = codec().encode_command(23, &Command::Current(51.0)).unwrap();
        assert_eq!(hex(&f), "00000117#0000C738");
        let f = codec().encode_command(23, &Command::Current(-1.5)).unwrap();
        assert_eq!(hex(&f), "00000117#FFFFFA24");
    }

    #[test]
    fn duty_and_rpm_fixed_vectors() {
        let c = codec();
        assert_eq!(hex(&c.encode_command(5, &Command::Duty(0.5)).unwrap()), "00000005#0000C350");
        assert_eq!(hex(&c.encode_command(5, &Command::Rpm(-3000.0)).unwrap()), "00000305#FFFFF448");
    }

    #[test]
    fn status_fixed_vector() {
        let c = codec();
        let (node, msg) = c.decode(&frame("00000917#00000BB8006401F4")).unwrap();
        assert_eq!(node, 23);
        let Message::Feedback(Feedback::Status { erpm, current, duty }) = msg else { panic!("{msg:?}") };
        assert_eq!(erpm, 3000.0);
        assert!((current - 10.0).abs() < 1e-12);
        assert!((duty - 0.5).abs() < 1e-12);
        let back = c.encode_feedback(23, &Feedback::Status { erpm, current, duty }).unwrap();
        assert_eq!(hex(&back), "00000917#00000BB8006401F4");
        // Negative values sign-extend.
        let (_, msg) = c.decode(&frame("00000917#FFFFF448FF9CFE0C")).unwrap();
        assert_eq!(msg, Message::Feedback(Feedback::Status { erpm: -3000.0, current: -10.0, duty: -0.5 }));
    }

    #[test]
    fn encoding_rounds_not_truncates() {
        let c = codec();
        // 0.0019996 A = 1.9996 mA → 2, truncation would give 1.
        assert_eq!(hex(&c.encode_command(1, &Command::Current(0.0019996)).unwrap()), "00000101#00000002");
        assert_eq!(hex(&c.encode_command(1, &Command::Current(-0.0019996)).unwrap()), "00000101#FFFFFFFE");
        // 0.29 · 10 = 2.9 (in f64 2.8999…) → 3.
        let f = c.encode_feedback(1, &Feedback::Status { erpm: 0.0, current: 0.29, duty: 0.0019996 }).unwrap();
        assert_eq!(hex(&f), "00000901#0000000000030002");
    }

    #[test]
    fn out_of_range_and_nan_are_errors() {
        let c = codec();
        assert!(matches!(c.encode_command(1, &Command::Current(3e6)), Err(EncodeError::OutOfRange { .. })));
        assert!(matches!(c.encode_command(1, &Command::Duty(f64::NAN)), Err(EncodeError::NotFinite { .. })));
        let e = c.encode_feedback(1, &Feedback::Status { erpm: 0.0, current: 4000.0, duty: 0.0 }).unwrap_err();
        assert!(e.to_string().contains("current"), "{e}");
    }

    #[test]
    fn rejections_are_typed_and_counted() {
        let c = codec();
        assert!(matches!(
            c.decode(&frame("00000917#00000BB8")),
            Err(DecodeError::WrongDlc { got: 4, expected: 8, .. })
        ));
        assert!(matches!(c.decode(&frame("00000517#00000000")), Err(DecodeError::UnknownId(0x517, 5))));
        assert!(matches!(c.decode(&frame("123#0011")), Err(DecodeError::StandardId(0x123))));
        assert!(matches!(c.decode(&frame("00010017#00000000")), Err(DecodeError::UnknownId(..))));
        assert!(matches!(c.decode(&frame("20000004#0000000000000000")), Err(DecodeError::NotData)));
        c.decode(&frame("00000917#00000BB8006401F4")).unwrap();
        assert_eq!(c.stats(), DecodeStats { ok: 1, unknown_id: 3, wrong_dlc: 1, not_data: 1 });
    }

    #[test]
    fn bad_dbc_profiles_are_named() {
        assert!(matches!(VescCodec::from_dbc("nonsense"), Err(LoadError::Parse(_))));
        let no_rpm = VESC_DBC.replace("SET_RPM", "SET_RPX");
        assert_eq!(VescCodec::from_dbc(&no_rpm).unwrap_err(), LoadError::MissingMessage("SET_RPM"));
        let bad_sig = VESC_DBC.replace("SG_ v_in", "SG_ v_inx");
        assert!(matches!(VescCodec::from_dbc(&bad_sig), Err(LoadError::MissingSignal { signal: "v_in", .. })));
        let too_long = VESC_DBC.replace(" SG_ reserved : 55|16@0-", " SG_ reserved : 63|16@0-");
        assert!(matches!(VescCodec::from_dbc(&too_long), Err(LoadError::BadSignal { .. })));
    }

    #[test]
    fn candump_lines() {
        let f = Frame::extended(0x117, &[0, 0, 0xC7, 0x38]);
        let line = candump_line(1_700_000_000_123_456, "can0", &f);
        assert_eq!(line, "(1700000000.123456) can0 00000117#0000C738");
        assert_eq!(parse_candump_line(&line).unwrap(), (1_700_000_000_123_456, "can0".to_string(), f));
        let std = parse_candump_line("(0.000001) vcan0 7FF#").unwrap().2;
        assert!(!std.extended && std.len == 0);
        assert_eq!(candump_line(1, "vcan0", &std), "(0.000001) vcan0 7FF#");
        let rtr = parse_candump_line("(0.000001) vcan0 123#R").unwrap().2;
        assert!(rtr.rtr);
        assert_eq!(candump_line(1, "vcan0", &rtr), "(0.000001) vcan0 123#R");
        let e = parse_candump_line("(5.000000) can0 20000040#0000000000000000").unwrap().2;
        assert!(e.error && e.id == 0x40);
        for bad in ["", "(1.5) can0 123#", "(1.000000) can0", "(1.000000) can0 1234#00", "(1.000000) can0 123#0", "x"] {
            assert!(parse_candump_line(bad).is_err(), "{bad}");
        }
        // Regression (found by fuzzing): seconds whose µs overflow u64 were a multiply-overflow panic.
        let e = parse_candump_line("(170000012000615.120000) vcan0 123#0102").unwrap_err();
        assert_eq!(e.what, "timestamp out of range");
        let max = parse_candump_line("(18446744073709.551615) vcan0 123#").unwrap();
        assert_eq!(max.0, u64::MAX);
        assert!(parse_candump_line("(18446744073709.551616) vcan0 123#").is_err());
    }

    proptest! {
        #[test]
        fn current_round_trips_within_half_lsb(a in -2000.0..2000.0f64, node in 0u8..=255) {
            let c = codec();
            let f = c.encode_command(node, &Command::Current(a)).unwrap();
            let (n, m) = c.decode(&f).unwrap();
            prop_assert_eq!(n, node);
            let Message::Command(Command::Current(back)) = m else { panic!() };
            prop_assert!((back - a).abs() <= 0.0005 + 1e-9);
        }

        #[test]
        fn status_round_trips(erpm in -1e5..1e5f64, cur in -3000.0..3000.0f64, duty in -1.0..1.0f64) {
            let c = codec();
            let f = c.encode_feedback(9, &Feedback::Status { erpm, current: cur, duty }).unwrap();
            let (_, Message::Feedback(Feedback::Status { erpm: e, current: i, duty: d })) = c.decode(&f).unwrap() else {
                panic!()
            };
            prop_assert!((e - erpm).abs() <= 0.5 && (i - cur).abs() <= 0.05 + 1e-9 && (d - duty).abs() <= 0.0005 + 1e-9);
        }

        #[test]
        fn candump_round_trips(id in 0u32..0x2000_0000, data in proptest::collection::vec(any::<u8>(), 0..=8), t in 0u64..1u64 << 50) {
            let f = Frame::extended(id, &data);
            let (t2, i, f2) = parse_candump_line(&candump_line(t, "vcan0", &f)).unwrap();
            prop_assert_eq!((t2, i.as_str(), f2), (t, "vcan0", f));
        }
    }
}
