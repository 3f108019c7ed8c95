//! Commands to the modem: encoded by the driver, and parsed back incrementally (the simulator has its own
//! parser, `sim::at`).

use super::{CodecError, Frame, Framed, ImFlag, parse_addr, skip_rest_of_line, take_framed, take_line, text_line};

/// A command to the modem.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// `AT*SENDIM,<len>,<dst>,<flag>,<data>`: send an instant message.
    SendIm {
        /// Destination address (255: broadcast).
        dst: u8,
        /// Delivery flag.
        flag: ImFlag,
        /// The payload, raw bytes.
        data: Vec<u8>,
    },
    /// `AT?AL`: ask the modem's own address.
    QueryAddress,
    /// Any other command, the whole line without its end (e.g. `AT?S`).
    Other(String),
}

/// The end of line the driver writes after a command.
pub const COMMAND_EOL: &[u8] = b"\n";

impl Command {
    /// The bytes to write, end of line included.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::new();
        match self {
            Command::SendIm { dst, flag, data } => {
                out.extend_from_slice(format!("AT*SENDIM,{},{dst},{},", data.len(), flag.as_str()).as_bytes());
                out.extend_from_slice(data);
            }
            Command::QueryAddress => out.extend_from_slice(b"AT?AL"),
            Command::Other(line) => out.extend_from_slice(line.as_bytes()),
        }
        out.extend_from_slice(COMMAND_EOL);
        out
    }

    /// The command for messages: its data replaced by its length.
    pub fn summary(&self) -> String {
        match self {
            Command::SendIm { dst, flag, data } => {
                format!("AT*SENDIM,{},{dst},{},<{} bytes>", data.len(), flag.as_str(), data.len())
            }
            Command::QueryAddress => "AT?AL".to_string(),
            Command::Other(line) => line.clone(),
        }
    }
}

/// Incremental parser of commands written to a modem.
///
/// `AT*SENDIM` is framed by its length field; every other command is one line starting with `AT`.
#[derive(Debug, Default, Clone)]
pub struct CommandParser {
    buf: Vec<u8>,
    /// The rest of a line an error consumed in part is still to come, and is dropped.
    skip: bool,
}

const SENDIM_PREFIX: &[u8] = b"AT*SENDIM,";

impl CommandParser {
    /// An empty parser.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends bytes written by the host.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete command, an error for a garbled one (consumed), or `None` when more bytes are needed.
    pub fn next_item(&mut self) -> Option<Result<Command, CodecError>> {
        loop {
            if !skip_rest_of_line(&mut self.buf, &mut self.skip) || self.buf.is_empty() {
                return None;
            }
            if self.buf.starts_with(SENDIM_PREFIX) {
                return match take_framed(&mut self.buf, SENDIM_PREFIX.len(), "AT*SENDIM", 3) {
                    Frame::Incomplete => None,
                    Frame::Broken(e, ended) => {
                        self.skip = !ended;
                        Some(Err(e))
                    }
                    Frame::Done(framed) => Some(sendim(framed)),
                };
            }
            if SENDIM_PREFIX.starts_with(&self.buf) {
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
            return Some(text_line(&line).and_then(|s| {
                if s == "AT?AL" {
                    Ok(Command::QueryAddress)
                } else if s.starts_with("AT") {
                    Ok(Command::Other(s.to_string()))
                } else {
                    Err(CodecError::NotACommand { line: s.to_string() })
                }
            }));
        }
    }
}

fn sendim(framed: Framed) -> Result<Command, CodecError> {
    let k = "AT*SENDIM";
    let q = framed.quoted.as_str();
    let dst = parse_addr(k, q, "destination", &framed.fields[1])?;
    let flag = ImFlag::parse(&framed.fields[2]).ok_or_else(|| CodecError::BadField {
        keyword: k,
        line: q.to_string(),
        field: "flag",
        value: framed.fields[2].clone(),
        expected: "ack, noack or force",
    })?;
    Ok(Command::SendIm { dst, flag, data: framed.data })
}
