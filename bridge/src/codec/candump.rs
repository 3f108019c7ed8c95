//! candump log lines, `(sec.usec) iface ID#DATA`, read and written by socketcan's `dump` module: the
//! `candump -L` spelling of can-utils, which `canplayer` replays. One [`Frame`] per line; the conversions
//! between the codec's socket-free [`Frame`] and socketcan's frame types live here too, for the bus I/O.
//!
//! The bridge speaks classic CAN only: a CAN FD line parses (the format allows it) but is refused here with
//! its own reason. A candump `-x` direction field (`R`/`T`) is accepted and dropped; anything after it is
//! refused, since socketcan's reader would ignore it.

use socketcan::dump::{CanDumpRecord, ParseError, Reader};
use socketcan::{
    CanAnyFrame, CanErrorFrame, CanFrame, EmbeddedFrame, ExtendedId, Frame as _, Id, StandardId, id::CAN_ERR_MASK,
};

use super::Frame;

/// CAN_ERR_FLAG, as candump prints it in error frames' ids.
pub const CAN_ERR_FLAG: u32 = socketcan::id::CAN_ERR_FLAG;

/// The socketcan frame of a codec frame; `None` if the id does not fit its width (11 or 29 bits) or the
/// frame cannot be built.
pub(crate) fn to_socketcan(f: &Frame) -> Option<CanFrame> {
    if f.error {
        return CanErrorFrame::new_error(f.id & CAN_ERR_MASK, f.payload()).ok().map(CanFrame::Error);
    }
    let id =
        if f.extended { Id::Extended(ExtendedId::new(f.id)?) } else { Id::Standard(StandardId::new(f.id as u16)?) };
    if f.rtr { CanFrame::new_remote(id, usize::from(f.len)) } else { CanFrame::new(id, f.payload()) }
}

/// The codec frame of a socketcan frame. An error frame keeps its class bits in `id` and counts as
/// extended (its id is printed with eight digits).
pub(crate) fn from_socketcan(f: &CanFrame) -> Frame {
    let mut data = [0u8; 8];
    let payload = f.data();
    let len = payload.len().min(8);
    data[..len].copy_from_slice(&payload[..len]);
    let (id, error) = match f {
        CanFrame::Error(e) => (e.error_bits(), true),
        _ => (f.raw_id(), false),
    };
    let rtr = matches!(f, CanFrame::Remote(_));
    Frame {
        id,
        extended: f.is_extended() || error,
        rtr,
        error,
        len: if rtr { f.dlc().min(8) as u8 } else { len as u8 },
        data,
    }
}

/// Formats one frame as a candump log line: `(sec.usec) iface ID#DATA`. The id is cut to its width (11 or
/// 29 bits) first, so every frame has a line; a remote frame carries its length as `#R<len>` when it is not
/// zero, as candump writes it.
pub fn candump_line(t_us: u64, iface: &str, frame: &Frame) -> String {
    let mask = if frame.extended || frame.error { CAN_ERR_MASK } else { 0x7FF };
    let masked = Frame { id: frame.id & mask, ..*frame };
    let Some(frame) = to_socketcan(&masked) else {
        // Unreachable with the id masked and `len` ≤ 8 (the payload is cut to 8 bytes), but a line that
        // names the frame is better than a panic.
        return format!(
            "({}.{:06}) {iface} <frame id {:#x} unrepresentable>",
            t_us / 1_000_000,
            t_us % 1_000_000,
            masked.id
        );
    };
    CanDumpRecord { t_us, device: iface.to_string(), frame: CanAnyFrame::from(frame), direction: None }.to_string()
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

/// Why socketcan's reader refused a line, in words that say what a line must look like.
fn reason(e: &ParseError) -> &'static str {
    match e {
        ParseError::InvalidTimestamp => "timestamp must be (sec.usec) with 6 microsecond digits, within u64 µs",
        ParseError::UnexpectedEndOfLine => "a line is (sec.usec) iface ID#DATA: a field is missing",
        ParseError::InvalidDeviceName => "bad interface name",
        ParseError::InvalidFrameDirection => "the field after the frame must be R or T (candump -x) or nothing",
        ParseError::InvalidCanFrame | ParseError::ConstructionError(_) => {
            "frame must be ID#DATA: a 3-digit (11-bit) or 8-digit (29-bit) hex id, 0..8 data bytes as hex pairs, or #R[len]"
        }
        ParseError::Io(_) => "not text",
    }
}

/// Parses a candump log line into (time [µs], interface, frame).
pub fn parse_candump_line(line: &str) -> Result<(u64, String, Frame), CandumpError> {
    let err = |what| CandumpError { line: line.to_string(), what };
    let text = line.trim();
    if text.is_empty() {
        return Err(err("empty line"));
    }
    // socketcan's reader reads a line as four fields and ignores the rest: refuse a fifth here, and a line
    // break inside (two records in one line would lose the second).
    if text.contains(['\n', '\r']) {
        return Err(err("more than one line"));
    }
    if text.split(' ').count() > 4 {
        return Err(err("trailing text after the frame and its direction"));
    }
    let record = match Reader::from_reader(text.as_bytes()).next_record() {
        Ok(Some(r)) => r,
        Ok(None) => return Err(err("empty line")),
        Err(e) => return Err(err(reason(&e))),
    };
    let frame = match &record.frame {
        CanAnyFrame::Normal(f) => CanFrame::Data(*f),
        CanAnyFrame::Remote(f) => CanFrame::Remote(*f),
        CanAnyFrame::Error(f) => CanFrame::Error(*f),
        CanAnyFrame::Fd(_) => return Err(err("a CAN FD frame: the bridge speaks classic CAN only")),
    };
    Ok((record.t_us, record.device, from_socketcan(&frame)))
}
