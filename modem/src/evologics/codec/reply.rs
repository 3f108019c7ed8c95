//! The modem's output: replies and notifications, parsed incrementally by the driver (and encoded, for
//! tests; the simulator writes its lines with its own `sim::at`).

use std::fmt::Write as _;

use super::{CodecError, Frame, Framed, ImFlag, parse_addr, skip_rest_of_line, take_framed, take_line, text_line};

/// The synchronous answer to a command.
#[derive(Debug, Clone, PartialEq)]
pub enum Reply {
    /// `OK` (also `[*]OK`).
    Ok,
    /// `ERROR <reason>`: the command was refused.
    Error(String),
    /// `BUSY <reason>`: the modem cannot take the command now.
    Busy(String),
    /// Any other line: the value a query asked for (e.g. `1` for `AT?AL`).
    Value(String),
}

/// Which `RECV*` notification a received frame came in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RecvKind {
    /// `RECVIM,<len>,<src>,<dst>,<flag>,<duration>,<rssi>,<integrity>,<velocity>,<data>`: an instant message.
    Im,
    /// `RECVIMS,<len>,<src>,<dst>,<timestamp>,<duration>,<rssi>,<integrity>,<velocity>,<data>`: a synchronous
    /// instant message.
    Ims,
    /// `RECVPBM,<len>,<src>,<dst>,<duration>,<rssi>,<integrity>,<velocity>,<data>`: a piggy-back message.
    Pbm,
    /// `RECV,<len>,<src>,<dst>,<bitrate>,<rssi>,<integrity>,<propagation time>,<velocity>,<data>`: burst data.
    Burst,
}

impl RecvKind {
    fn keyword(self) -> &'static str {
        match self {
            RecvKind::Im => "RECVIM",
            RecvKind::Ims => "RECVIMS",
            RecvKind::Pbm => "RECVPBM",
            RecvKind::Burst => "RECV",
        }
    }

    /// Number of comma-separated fields before the data (the length field included, a `p<pid>` prefix not).
    fn header_fields(self) -> usize {
        match self {
            RecvKind::Pbm => 7,
            RecvKind::Im | RecvKind::Ims | RecvKind::Burst => 8,
        }
    }
}

/// The `RECV*` keywords with their comma, longest first where one is a prefix of another.
const RECV_PREFIXES: [(&[u8], RecvKind); 4] = [
    (b"RECVIMS,", RecvKind::Ims),
    (b"RECVIM,", RecvKind::Im),
    (b"RECVPBM,", RecvKind::Pbm),
    (b"RECV,", RecvKind::Burst),
];

/// A frame the modem received, as its `RECV*` notification reported it.
#[derive(Debug, Clone, PartialEq)]
pub struct RecvFrame {
    /// The notification it came in.
    pub kind: RecvKind,
    /// Sender's address.
    pub src: u8,
    /// Destination address (255: broadcast).
    pub dst: u8,
    /// The sender's delivery flag (`RECVIM` only).
    pub flag: Option<ImFlag>,
    /// Duration of the reception (µs) (not in `RECV`).
    pub duration_us: Option<u64>,
    /// Timestamp of a synchronous instant message (µs) (`RECVIMS` only).
    pub timestamp_us: Option<u64>,
    /// Bit rate [bit/s] (`RECV` only).
    pub bitrate: Option<u32>,
    /// Propagation time (µs) (`RECV` only).
    pub propagation_us: Option<u64>,
    /// Received signal strength (dB).
    pub rssi: i32,
    /// Signal integrity.
    pub integrity: u32,
    /// Relative velocity [m/s].
    pub velocity: f64,
    /// The payload, raw bytes.
    pub data: Vec<u8>,
}

impl RecvFrame {
    /// The notification's bytes, `\r\n` included (the velocity with two decimals, as the modem writes it).
    pub fn encode(&self) -> Vec<u8> {
        let n = |v: Option<u64>| v.unwrap_or(0);
        let mut head = format!("{},{},{},{}", self.kind.keyword(), self.data.len(), self.src, self.dst);
        let _ = match self.kind {
            RecvKind::Im => write!(
                head,
                ",{},{},{},{},{:.2},",
                self.flag.unwrap_or(ImFlag::NoAck).as_str(),
                n(self.duration_us),
                self.rssi,
                self.integrity,
                self.velocity
            ),
            RecvKind::Ims => write!(
                head,
                ",{},{},{},{},{:.2},",
                n(self.timestamp_us),
                n(self.duration_us),
                self.rssi,
                self.integrity,
                self.velocity
            ),
            RecvKind::Pbm => {
                write!(head, ",{},{},{},{:.2},", n(self.duration_us), self.rssi, self.integrity, self.velocity)
            }
            RecvKind::Burst => write!(
                head,
                ",{},{},{},{},{:.2},",
                self.bitrate.unwrap_or(0),
                self.rssi,
                self.integrity,
                n(self.propagation_us),
                self.velocity
            ),
        };
        let mut out = head.into_bytes();
        out.extend_from_slice(&self.data);
        out.extend_from_slice(b"\r\n");
        out
    }
}

/// An asynchronous line from the modem.
#[derive(Debug, Clone, PartialEq)]
pub enum Notification {
    /// A frame arrived (`RECVIM`, `RECVIMS`, `RECVPBM`, `RECV`).
    Recv(RecvFrame),
    /// `DELIVEREDIM,<dst>`: the instant message to `dst` was acknowledged.
    DeliveredIm {
        /// Its destination.
        dst: u8,
    },
    /// `FAILEDIM,<dst>`: the instant message to `dst` was not acknowledged.
    FailedIm {
        /// Its destination.
        dst: u8,
    },
    /// `CANCELEDIM,<dst>`: the instant message to `dst` was cancelled.
    CanceledIm {
        /// Its destination.
        dst: u8,
    },
    /// `ERROR EFAULT` or `ERROR OVERLOAD`: an error of the modem's own, not an answer to a command.
    AsyncError(String),
    /// Another notification, recognised (`SENDSTART`, `SENDEND`, `RECVSTART`, `RECVEND`, `USBLLONG`, …) or an
    /// unknown `KEYWORD,...` line; not interpreted.
    Other {
        /// The keyword (the text before the first `,`).
        keyword: String,
        /// The whole line.
        line: String,
        /// Whether the keyword is one the protocol documents.
        known: bool,
    },
}

/// One item of the modem's output.
#[derive(Debug, Clone, PartialEq)]
pub enum Incoming {
    /// The answer to the command in flight.
    Reply(Reply),
    /// An asynchronous notification.
    Notification(Notification),
}

impl Incoming {
    /// The bytes the modem writes for this item, `\r\n` included.
    pub fn encode(&self) -> Vec<u8> {
        let line = match self {
            Incoming::Reply(Reply::Ok) => "OK".to_string(),
            Incoming::Reply(Reply::Error(r)) => format!("ERROR {r}"),
            Incoming::Reply(Reply::Busy(r)) => format!("BUSY {r}"),
            Incoming::Reply(Reply::Value(v)) => v.clone(),
            Incoming::Notification(Notification::Recv(f)) => return f.encode(),
            Incoming::Notification(Notification::DeliveredIm { dst }) => format!("DELIVEREDIM,{dst}"),
            Incoming::Notification(Notification::FailedIm { dst }) => format!("FAILEDIM,{dst}"),
            Incoming::Notification(Notification::CanceledIm { dst }) => format!("CANCELEDIM,{dst}"),
            Incoming::Notification(Notification::AsyncError(r)) => format!("ERROR {r}"),
            Incoming::Notification(Notification::Other { line, .. }) => line.clone(),
        };
        let mut out = line.into_bytes();
        out.extend_from_slice(b"\r\n");
        out
    }
}

/// Notification keywords the protocol documents that the driver does not interpret.
const KNOWN_ASYNC: [&str; 14] = [
    "RECVSTART",
    "RECVEND",
    "RECVFAILED",
    "RECVSRV",
    "BITRATE",
    "RADDR",
    "SRCLEVEL",
    "PHYON",
    "PHYOFF",
    "ECLK",
    "RTO",
    "DROPCNT",
    "STATUS",
    "EXPIREDIMS",
];

/// Keyword families (by prefix): `SENDSTART`, `SENDEND`, `USBLLONG`, `USBLANGLES`, `DELIVERED`, …
const KNOWN_ASYNC_PREFIXES: [&str; 6] = ["SEND", "USBL", "DELIVERED", "FAILED", "EXPIRED", "CANCELED"];

fn is_keyword(s: &str) -> bool {
    let mut chars = s.chars();
    chars.next().is_some_and(|c| c.is_ascii_uppercase())
        && chars.all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_')
}

/// Parses one text line of the modem's output.
fn parse_reply_line(line: &str) -> Result<Incoming, CodecError> {
    let s = line.strip_prefix("[*]").unwrap_or(line);
    if s == "OK" {
        return Ok(Incoming::Reply(Reply::Ok));
    }
    if s == "ERROR" || s.starts_with("ERROR ") {
        let reason = s["ERROR".len()..].trim().to_string();
        if reason == "EFAULT" || reason == "OVERLOAD" {
            return Ok(Incoming::Notification(Notification::AsyncError(reason)));
        }
        return Ok(Incoming::Reply(Reply::Error(reason)));
    }
    if s == "BUSY" || s.starts_with("BUSY ") {
        return Ok(Incoming::Reply(Reply::Busy(s["BUSY".len()..].trim().to_string())));
    }
    for (keyword, make) in [
        ("DELIVEREDIM", (|dst| Notification::DeliveredIm { dst }) as fn(u8) -> Notification),
        ("FAILEDIM", |dst| Notification::FailedIm { dst }),
        ("CANCELEDIM", |dst| Notification::CanceledIm { dst }),
    ] {
        if let Some(rest) = s.strip_prefix(keyword).and_then(|r| r.strip_prefix(',')) {
            return Ok(Incoming::Notification(make(parse_addr(keyword, line, "destination", rest)?)));
        }
    }
    let keyword = s.split([',', ' ']).next().unwrap_or("");
    let known = KNOWN_ASYNC.contains(&keyword) || KNOWN_ASYNC_PREFIXES.iter().any(|p| keyword.starts_with(p));
    if known && is_keyword(keyword) {
        return Ok(Incoming::Notification(Notification::Other {
            keyword: keyword.to_string(),
            line: line.to_string(),
            known: true,
        }));
    }
    if is_keyword(keyword) && s[keyword.len()..].starts_with(',') {
        return Ok(Incoming::Notification(Notification::Other {
            keyword: keyword.to_string(),
            line: line.to_string(),
            known: false,
        }));
    }
    Ok(Incoming::Reply(Reply::Value(s.to_string())))
}

fn field<T: std::str::FromStr>(
    keyword: &'static str,
    line: &str,
    name: &'static str,
    value: &str,
    expected: &'static str,
) -> Result<T, CodecError> {
    value.parse::<T>().map_err(|_| CodecError::BadField {
        keyword,
        line: line.to_string(),
        field: name,
        value: value.to_string(),
        expected,
    })
}

/// Interprets the header fields of a `RECV*` item (`f[0]` is the length, already checked).
fn recv_frame(kind: RecvKind, framed: Framed) -> Result<RecvFrame, CodecError> {
    let k = kind.keyword();
    let q = framed.quoted.as_str();
    let f = &framed.fields;
    let src = parse_addr(k, q, "source", &f[1])?;
    let dst = parse_addr(k, q, "destination", &f[2])?;
    let us = "a whole number of microseconds";
    let (flag, timestamp_us, duration_us, bitrate, propagation_us, rest) = match kind {
        RecvKind::Im => {
            let flag = ImFlag::parse(&f[3]).ok_or_else(|| CodecError::BadField {
                keyword: k,
                line: q.to_string(),
                field: "flag",
                value: f[3].clone(),
                expected: "ack, noack or force",
            })?;
            (Some(flag), None, Some(field::<u64>(k, q, "duration", &f[4], us)?), None, None, &f[5..])
        }
        RecvKind::Ims => {
            let ts = field::<u64>(k, q, "timestamp", &f[3], us)?;
            (None, Some(ts), Some(field::<u64>(k, q, "duration", &f[4], us)?), None, None, &f[5..])
        }
        RecvKind::Pbm => (None, None, Some(field::<u64>(k, q, "duration", &f[3], us)?), None, None, &f[4..]),
        RecvKind::Burst => {
            let bitrate = field::<u32>(k, q, "bitrate", &f[3], "a bit rate in bit/s")?;
            (None, None, None, Some(bitrate), None, &f[4..])
        }
    };
    let rssi = field::<i32>(k, q, "rssi", &rest[0], "a whole number of dB")?;
    let integrity = field::<u32>(k, q, "integrity", &rest[1], "a whole number")?;
    let (propagation_us, vel) = match kind {
        RecvKind::Burst => (Some(field::<u64>(k, q, "propagation time", &rest[2], us)?), &rest[3]),
        _ => (propagation_us, &rest[2]),
    };
    let velocity = field::<f64>(k, q, "velocity", vel, "a speed in m/s")?;
    if !velocity.is_finite() {
        return Err(CodecError::BadField {
            keyword: k,
            line: q.to_string(),
            field: "velocity",
            value: vel.clone(),
            expected: "a finite speed in m/s",
        });
    }
    Ok(RecvFrame {
        kind,
        src,
        dst,
        flag,
        duration_us,
        timestamp_us,
        bitrate,
        propagation_us,
        rssi,
        integrity,
        velocity,
        data: framed.data,
    })
}

/// Incremental parser of the modem's output into [`Incoming`] items.
///
/// Feed bytes with [`ReplyParser::push`] as they arrive (in pieces of any size), then take items with
/// [`ReplyParser::next_item`] until it returns `None`. Blank lines are skipped.
#[derive(Debug, Default, Clone)]
pub struct ReplyParser {
    buf: Vec<u8>,
    /// The rest of a line an error consumed in part is still to come, and is dropped.
    skip: bool,
}

impl ReplyParser {
    /// An empty parser.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends bytes read from the modem.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// Bytes held that do not yet form a complete item.
    pub fn buffered(&self) -> usize {
        self.buf.len()
    }

    /// The next complete item, an error for a garbled one (consumed; parsing carries on after it), or `None`
    /// when more bytes are needed.
    pub fn next_item(&mut self) -> Option<Result<Incoming, CodecError>> {
        loop {
            if !skip_rest_of_line(&mut self.buf, &mut self.skip) || self.buf.is_empty() {
                return None;
            }
            for (prefix, kind) in RECV_PREFIXES {
                if self.buf.starts_with(prefix) {
                    return match take_framed(&mut self.buf, prefix.len(), kind.keyword(), kind.header_fields()) {
                        Frame::Incomplete => None,
                        Frame::Broken(e, ended) => {
                            self.skip = !ended;
                            Some(Err(e))
                        }
                        Frame::Done(framed) => {
                            Some(recv_frame(kind, framed).map(|f| Incoming::Notification(Notification::Recv(f))))
                        }
                    };
                }
            }
            if RECV_PREFIXES.iter().any(|(prefix, _)| prefix.starts_with(&self.buf)) {
                return None;
            }
            let line = match take_line(&mut self.buf)? {
                Ok(line) => line,
                Err(e) => {
                    self.skip = true;
                    return Some(Err(e));
                }
            };
            if line.is_empty() {
                continue;
            }
            return Some(text_line(&line).and_then(parse_reply_line));
        }
    }
}
