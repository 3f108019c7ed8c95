//! The EvoLogics S2C AT protocol, sans I/O: commands encoded to bytes, and incremental parsers that turn a
//! byte stream (in pieces of any size) into replies and notifications, or into commands.
//!
//! Framing: a line ends in `\r\n` (a bare `\n` is accepted). The data field of `RECVIM`, `RECVIMS`, `RECVPBM`,
//! `RECV` and `AT*SENDIM` is raw bytes that may contain `,`, `\r` and `\n`: those are framed by their length
//! field, never by separators. Anything else must be printable ASCII; a line that is not gives
//! [`CodecError::NonText`], and the parser carries on after it.
//!
//! - `command`: [`Command`] (encoded by the driver) and [`CommandParser`] (commands read back; the
//!   simulator does not use it: it reads commands with its own `sim::at`, so the two sides stay independent).
//! - `reply`: [`Reply`], [`Notification`], [`Incoming`] and [`ReplyParser`] (the driver's side).
//! - here: what both share — the limits, [`ImFlag`], [`CodecError`], [`escape`] and the line and
//!   length-field framing.

mod command;
mod reply;
#[cfg(test)]
mod tests;

pub use command::{COMMAND_EOL, Command, CommandParser};
pub use reply::{Incoming, Notification, RecvFrame, RecvKind, Reply, ReplyParser};

/// Largest payload of an instant message (bytes).
pub const MAX_IM_PAYLOAD: usize = 64;
/// Longest line the reply parser waits for before giving up on finding its end (bytes).
pub const MAX_LINE: usize = 1024;
/// Largest length field accepted in a `RECV*` line (burst data is at most 1024 bytes) (bytes).
pub const MAX_DATA: usize = 2048;
/// Longest header (the fields before the data) of a `RECV*` or `AT*SENDIM` line (bytes).
const MAX_HEADER: usize = 160;
/// How much of an offending line an error quotes (bytes).
const QUOTE: usize = 160;

/// The delivery flag of an instant message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ImFlag {
    /// `ack`: the destination acknowledges, the sender's modem reports `DELIVEREDIM` or `FAILEDIM`.
    Ack,
    /// `noack`: no acknowledgement.
    NoAck,
    /// `force`: sent even while the modem is busy, no acknowledgement.
    Force,
}

impl ImFlag {
    /// The flag as the protocol writes it.
    pub fn as_str(self) -> &'static str {
        match self {
            ImFlag::Ack => "ack",
            ImFlag::NoAck => "noack",
            ImFlag::Force => "force",
        }
    }

    fn parse(s: &str) -> Option<ImFlag> {
        match s {
            "ack" => Some(ImFlag::Ack),
            "noack" => Some(ImFlag::NoAck),
            "force" => Some(ImFlag::Force),
            _ => None,
        }
    }
}

/// Input the parsers cannot understand. Each names the offending line (non-printable bytes escaped, quoted up
/// to 160 bytes); the parser has consumed it and carries on with what follows.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CodecError {
    /// A line (outside a length-framed data field) holds a byte that is not printable ASCII.
    #[error("line \"{line}\" holds the non-text byte 0x{byte:02x} at offset {offset}")]
    NonText {
        /// The line.
        line: String,
        /// The byte.
        byte: u8,
        /// Its offset in the line.
        offset: usize,
    },
    /// A field does not parse.
    #[error("{keyword} line \"{line}\": field `{field}` is \"{value}\", not {expected}")]
    BadField {
        /// The line's keyword.
        keyword: &'static str,
        /// The line.
        line: String,
        /// The field's name.
        field: &'static str,
        /// What it holds.
        value: String,
        /// What it should hold.
        expected: &'static str,
    },
    /// A length-framed line ends (or holds a non-text byte) before all the fields before its data.
    #[error("{keyword} line \"{line}\" ends before its {fields} fields before the data")]
    TruncatedHeader {
        /// The line's keyword.
        keyword: &'static str,
        /// The line.
        line: String,
        /// How many fields were expected.
        fields: usize,
    },
    /// The data bytes a length field announces are not followed by the end of line.
    #[error("{keyword} line \"{line}\": its {len} data bytes are followed by \"{found}\", not the end of line")]
    MissingTerminator {
        /// The line's keyword.
        keyword: &'static str,
        /// The line.
        line: String,
        /// The length field.
        len: usize,
        /// What follows the data.
        found: String,
    },
    /// Too many bytes without an end of line.
    #[error("{len} bytes without an end of line (limit {max}), starting \"{start}\"")]
    Overlong {
        /// The first bytes.
        start: String,
        /// How many bytes were discarded.
        len: usize,
        /// The limit.
        max: usize,
    },
    /// (Command parser) a line that does not start with `AT`.
    #[error("line \"{line}\" is not an AT command")]
    NotACommand {
        /// The line.
        line: String,
    },
}

impl CodecError {
    /// The offending line (escaped, possibly cut).
    pub fn line(&self) -> &str {
        match self {
            CodecError::NonText { line, .. }
            | CodecError::BadField { line, .. }
            | CodecError::TruncatedHeader { line, .. }
            | CodecError::MissingTerminator { line, .. }
            | CodecError::NotACommand { line } => line,
            CodecError::Overlong { start, .. } => start,
        }
    }
}

/// The bytes as text: printable ASCII as is, everything else escaped (`\r`, `\n`, `\x15`), cut at 160 bytes.
pub fn escape(bytes: &[u8]) -> String {
    let cut = bytes.len() > QUOTE;
    let mut s = bytes[..bytes.len().min(QUOTE)].escape_ascii().to_string();
    if cut {
        s.push('…');
    }
    s
}

fn printable(b: u8) -> bool {
    (0x20..=0x7e).contains(&b) || b == b'\t'
}

/// Where the first non-printable byte is, if any.
fn first_non_text(bytes: &[u8]) -> Option<(usize, u8)> {
    bytes.iter().copied().enumerate().find(|&(_, b)| !printable(b))
}

/// A length-framed item found at the start of a buffer.
struct Framed {
    /// The header fields (text), the `p<pid>` prefix excluded.
    fields: Vec<String>,
    /// The data.
    data: Vec<u8>,
    /// The bytes of the whole item, for error messages.
    quoted: String,
}

/// Outcome of looking for a length-framed item.
enum Frame {
    /// Not all of it is in the buffer yet.
    Incomplete,
    /// Found (and consumed).
    Done(Framed),
    /// Broken (and consumed); `true` when the consumed bytes reached the end of the broken line, `false`
    /// when the buffer ended first (the parser then discards the rest of that line as it arrives).
    Broken(CodecError, bool),
}

/// Looks for `<keyword>[p<pid>,]<f1>,…,<fn>,<data><eol>` at the start of `buf`, where `f1` is the data
/// length and `n` = `fields`. Consumes what it returns.
fn take_framed(buf: &mut Vec<u8>, prefix_len: usize, keyword: &'static str, fields: usize) -> Frame {
    let mut found: Vec<(usize, usize)> = Vec::with_capacity(fields + 1);
    let mut needed = fields;
    let mut start = prefix_len;
    let mut pos = prefix_len;
    let data_start = loop {
        if pos >= buf.len() {
            if pos - prefix_len > MAX_HEADER {
                let quoted = escape(buf);
                let ended = discard_line(buf, 0);
                return Frame::Broken(CodecError::TruncatedHeader { keyword, line: quoted, fields }, ended);
            }
            return Frame::Incomplete;
        }
        let b = buf[pos];
        if b == b',' {
            found.push((start, pos));
            if found.len() == 1 && buf.get(start) == Some(&b'p') {
                needed += 1;
            }
            start = pos + 1;
            if found.len() == needed {
                break pos + 1;
            }
        } else if !printable(b) || pos - prefix_len > MAX_HEADER {
            let quoted = escape(&buf[..=pos]);
            let ended = discard_line(buf, pos);
            return Frame::Broken(CodecError::TruncatedHeader { keyword, line: quoted, fields }, ended);
        }
        pos += 1;
    };
    let mut texts: Vec<String> = found.iter().map(|&(a, b)| String::from_utf8_lossy(&buf[a..b]).into_owned()).collect();
    if needed > fields {
        texts.remove(0);
    }
    let header_quote = escape(&buf[..data_start]);
    let len = match texts[0].parse::<usize>() {
        Ok(len) if len <= MAX_DATA => len,
        _ => {
            let value = texts[0].clone();
            let ended = discard_line(buf, data_start);
            return Frame::Broken(
                CodecError::BadField {
                    keyword,
                    line: header_quote,
                    field: "length",
                    value,
                    expected: "a number of bytes up to 2048",
                },
                ended,
            );
        }
    };
    let end = data_start + len;
    match buf.get(end) {
        None => Frame::Incomplete,
        Some(b'\n') => finish(buf, data_start, end, end + 1, texts),
        Some(b'\r') => match buf.get(end + 1) {
            None => Frame::Incomplete,
            Some(b'\n') => finish(buf, data_start, end, end + 2, texts),
            Some(_) => missing_terminator(buf, keyword, len, end),
        },
        Some(_) => missing_terminator(buf, keyword, len, end),
    }
}

fn finish(buf: &mut Vec<u8>, data_start: usize, end: usize, consumed: usize, fields: Vec<String>) -> Frame {
    let quoted = escape(&buf[..end]);
    let data = buf[data_start..end].to_vec();
    buf.drain(..consumed);
    Frame::Done(Framed { fields, data, quoted })
}

fn missing_terminator(buf: &mut Vec<u8>, keyword: &'static str, len: usize, end: usize) -> Frame {
    let found_end = (end + 8).min(buf.len());
    let found = escape(&buf[end..found_end]);
    let line = escape(&buf[..end]);
    let ended = discard_line(buf, end);
    Frame::Broken(CodecError::MissingTerminator { keyword, line, len, found }, ended)
}

/// Drops the buffer up to and including the first `\n` at or after `from` (all of it if there is none);
/// true when it found that `\n` (false: the rest of the line is still to come).
fn discard_line(buf: &mut Vec<u8>, from: usize) -> bool {
    let from = from.min(buf.len());
    match buf[from..].iter().position(|&b| b == b'\n') {
        Some(i) => {
            buf.drain(..from + i + 1);
            true
        }
        None => {
            buf.clear();
            false
        }
    }
}

/// After an error that consumed a line only in part (its end had not arrived), drops the rest of that line
/// as it arrives: false while the end is still missing (the buffer is then empty).
fn skip_rest_of_line(buf: &mut Vec<u8>, skipping: &mut bool) -> bool {
    if *skipping {
        if !discard_line(buf, 0) {
            return false;
        }
        *skipping = false;
    }
    true
}

/// Takes the next `\n`-terminated line (without `\r\n`/`\n`) off the buffer, or reports an overlong one.
fn take_line(buf: &mut Vec<u8>) -> Option<Result<Vec<u8>, CodecError>> {
    match buf.iter().position(|&b| b == b'\n') {
        Some(i) => {
            let mut line: Vec<u8> = buf.drain(..=i).collect();
            line.pop();
            if line.last() == Some(&b'\r') {
                line.pop();
            }
            Some(Ok(line))
        }
        None if buf.len() > MAX_LINE => {
            let start = escape(&buf[..buf.len().min(40)]);
            let len = buf.len();
            buf.clear();
            Some(Err(CodecError::Overlong { start, len, max: MAX_LINE }))
        }
        None => None,
    }
}

/// Checks that a line is text and returns it as a `&str`.
fn text_line(line: &[u8]) -> Result<&str, CodecError> {
    if let Some((offset, byte)) = first_non_text(line) {
        return Err(CodecError::NonText { line: escape(line), byte, offset });
    }
    // Printable ASCII only, so this cannot fail.
    std::str::from_utf8(line).map_err(|_| CodecError::NonText { line: escape(line), byte: 0, offset: 0 })
}

fn parse_addr(keyword: &'static str, line: &str, field: &'static str, value: &str) -> Result<u8, CodecError> {
    value.parse::<u8>().map_err(|_| CodecError::BadField {
        keyword,
        line: line.to_string(),
        field,
        value: value.to_string(),
        expected: "an address 0..=255",
    })
}
