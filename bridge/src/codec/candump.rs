//! candump log lines, `(sec.usec) iface ID#DATA`: one [`Frame`] formatted or parsed per line.

use std::fmt::Write as _;

use super::Frame;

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
