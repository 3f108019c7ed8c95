//! The simulated modem's own side of the S2C AT protocol: the host's commands parsed and the modem's lines
//! written, from the grammar of the EvoLogics S2C AT command reference, sharing nothing with the driver's
//! [`super::super::codec`]. A framing bug the driver and the simulator shared would pass every test of one
//! against the other; two independent readings of the grammar have to agree instead.
//!
//! What the simulator understands from the host (a command ends in `\n`, a `\r` before it is dropped):
//!
//! - `AT*SENDIM,<length>,<destination>,<flag>,<data>`: an instant message; `<length>` decimal bytes of raw
//!   `<data>` (any byte, `,` `\r` `\n` included) follow the third comma, then the end of line. `<flag>` is
//!   `ack`, `noack` or `force`; `<destination>` 0..=255 (255: broadcast).
//! - `AT?AL`: the modem's own address.
//! - any other line starting `AT`: a command the simulator does not implement.
//!
//! What it writes (each line ends in `\r\n`): `OK`, `ERROR <reason>`, `BUSY <reason>`, the address,
//! `RECVIM,<length>,<source>,<destination>,<flag>,<duration µs>,<rssi dB>,<integrity>,<velocity m/s>,<data>`,
//! `DELIVEREDIM,<destination>`, `FAILEDIM,<destination>` and the `SENDSTART`/`SENDEND`/`RECVSTART`/`RECVEND`
//! notifications.

/// Largest instant-message payload of the S2C modems (bytes).
pub const IM_PAYLOAD_MAX: usize = 64;

/// The command keyword of an instant message, with the comma that ends it.
const SENDIM: &[u8] = b"AT*SENDIM,";

/// Longest `<length>,<destination>,<flag>,` a well-formed command can have (`64,255,noack,`), with room.
const SENDIM_HEADER_MAX: usize = 24;

/// Longest other command line kept before it is refused whole.
const LINE_MAX: usize = 512;

/// The delivery flag of an instant message, as the host wrote it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flag {
    /// `ack`.
    Ack,
    /// `noack`.
    NoAck,
    /// `force`.
    Force,
}

impl Flag {
    fn word(self) -> &'static str {
        match self {
            Flag::Ack => "ack",
            Flag::NoAck => "noack",
            Flag::Force => "force",
        }
    }
}

/// One command from the host.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum HostCommand {
    /// `AT*SENDIM`.
    SendIm {
        /// Destination address.
        dst: u8,
        /// Delivery flag.
        flag: Flag,
        /// Payload.
        data: Vec<u8>,
    },
    /// `AT?AL`.
    QueryAddress,
    /// Another `AT` command.
    Unsupported,
    /// Not a command the grammar allows (garbled, a bad field, no `AT`).
    Malformed,
}

/// Reads the host's byte stream, in pieces of any size, into commands.
#[derive(Debug, Default)]
pub struct HostReader {
    buf: Vec<u8>,
}

impl HostReader {
    /// Appends bytes the host wrote.
    pub fn feed(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete command (consumed), or `None` until more bytes arrive.
    pub fn next_command(&mut self) -> Option<HostCommand> {
        loop {
            if self.buf.is_empty() || (self.buf.len() < SENDIM.len() && SENDIM.starts_with(&self.buf)) {
                return None;
            }
            if self.buf.starts_with(SENDIM) {
                return self.sendim();
            }
            let Some(end) = self.buf.iter().position(|&b| b == b'\n') else {
                if self.buf.len() > LINE_MAX {
                    self.buf.clear();
                    return Some(HostCommand::Malformed);
                }
                return None;
            };
            let mut line: Vec<u8> = self.buf.drain(..=end).collect();
            line.pop();
            if line.last() == Some(&b'\r') {
                line.pop();
            }
            match line.as_slice() {
                [] => continue,
                b"AT?AL" => return Some(HostCommand::QueryAddress),
                l if l.starts_with(b"AT") && l.iter().all(|b| (0x20..0x7f).contains(b)) => {
                    return Some(HostCommand::Unsupported);
                }
                _ => return Some(HostCommand::Malformed),
            }
        }
    }

    /// `AT*SENDIM,…` at the start of the buffer.
    fn sendim(&mut self) -> Option<HostCommand> {
        let rest = &self.buf[SENDIM.len()..];
        // The three header fields: the data starts after the third comma.
        let mut commas = Vec::with_capacity(3);
        for (i, &b) in rest.iter().enumerate().take(SENDIM_HEADER_MAX) {
            if b == b',' {
                commas.push(i);
                if commas.len() == 3 {
                    break;
                }
            } else if b == b'\n' {
                return Some(self.refuse_line());
            }
        }
        if commas.len() < 3 {
            return if rest.len() >= SENDIM_HEADER_MAX { Some(self.refuse_line()) } else { None };
        }
        let text = |a: usize, b: usize| std::str::from_utf8(&rest[a..b]).ok();
        let length = decimal(text(0, commas[0]));
        let dst = decimal(text(commas[0] + 1, commas[1])).and_then(|n| u8::try_from(n).ok());
        let flag = match text(commas[1] + 1, commas[2]) {
            Some("ack") => Some(Flag::Ack),
            Some("noack") => Some(Flag::NoAck),
            Some("force") => Some(Flag::Force),
            _ => None,
        };
        let (Some(length), Some(dst), Some(flag)) = (length, dst, flag) else {
            return Some(self.refuse_line());
        };
        let start = SENDIM.len() + commas[2] + 1;
        let end = start + length;
        let eol = match (self.buf.get(end), self.buf.get(end + 1)) {
            (None, _) | (Some(b'\r'), None) => return None,
            (Some(b'\n'), _) => 1,
            (Some(b'\r'), Some(b'\n')) => 2,
            _ => {
                // The announced length does not end at the end of line: refuse the command up to the next
                // end of line after the announced data.
                self.buf.drain(..end);
                return Some(self.refuse_line());
            }
        };
        let data = self.buf[start..end].to_vec();
        self.buf.drain(..end + eol);
        Some(HostCommand::SendIm { dst, flag, data })
    }

    /// Drops everything up to and including the next `\n` (all of it if there is none yet).
    fn refuse_line(&mut self) -> HostCommand {
        match self.buf.iter().position(|&b| b == b'\n') {
            Some(i) => drop(self.buf.drain(..=i)),
            None => self.buf.clear(),
        }
        HostCommand::Malformed
    }
}

/// A field of decimal digits only (no sign, no blank), as a number.
fn decimal(s: Option<&str>) -> Option<usize> {
    s.filter(|s| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit())).and_then(|s| s.parse().ok())
}

/// A line of text as the modem writes it.
pub fn line(text: &str) -> Vec<u8> {
    let mut out = Vec::with_capacity(text.len() + 2);
    out.extend_from_slice(text.as_bytes());
    out.extend_from_slice(b"\r\n");
    out
}

/// The `RECVIM` notification of a received instant message.
pub struct RecvIm<'a> {
    /// Sender.
    pub src: u8,
    /// Destination (255: broadcast).
    pub dst: u8,
    /// The sender's flag.
    pub flag: Flag,
    /// Reception duration (µs).
    pub duration_us: u64,
    /// RSSI (dB).
    pub rssi: i32,
    /// Signal integrity.
    pub integrity: u32,
    /// Relative velocity (m/s).
    pub velocity: f64,
    /// Payload.
    pub data: &'a [u8],
}

impl RecvIm<'_> {
    /// Its bytes: nine header fields, the raw data, `\r\n`.
    pub fn bytes(&self) -> Vec<u8> {
        let head = format!(
            "RECVIM,{},{},{},{},{},{},{},{:.2},",
            self.data.len(),
            self.src,
            self.dst,
            self.flag.word(),
            self.duration_us,
            self.rssi,
            self.integrity,
            self.velocity
        );
        let mut out = head.into_bytes();
        out.extend_from_slice(self.data);
        out.extend_from_slice(b"\r\n");
        out
    }
}

/// `DELIVEREDIM,<dst>` (acknowledged) or `FAILEDIM,<dst>` (not).
pub fn delivery_report(dst: u8, delivered: bool) -> Vec<u8> {
    line(&format!("{},{dst}", if delivered { "DELIVEREDIM" } else { "FAILEDIM" }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all(bytes: &[u8]) -> Vec<HostCommand> {
        let mut r = HostReader::default();
        r.feed(bytes);
        std::iter::from_fn(|| r.next_command()).collect()
    }

    #[test]
    fn commands_parse_from_the_grammar_in_pieces_of_any_size() {
        let stream = b"AT?AL\nAT*SENDIM,4,2,ack,a,\r\n\r\nAT?S\r\nAT*SENDIM,0,255,noack,\nhello\n";
        let want = vec![
            HostCommand::QueryAddress,
            HostCommand::SendIm { dst: 2, flag: Flag::Ack, data: b"a,\r\n".to_vec() },
            HostCommand::Unsupported,
            HostCommand::SendIm { dst: 255, flag: Flag::NoAck, data: Vec::new() },
            HostCommand::Malformed,
        ];
        assert_eq!(all(stream), want);
        for piece in [1, 2, 3, 7] {
            let mut r = HostReader::default();
            let mut got = Vec::new();
            for chunk in stream.chunks(piece) {
                r.feed(chunk);
                got.extend(std::iter::from_fn(|| r.next_command()));
            }
            assert_eq!(got, want, "pieces of {piece}");
        }
    }

    #[test]
    fn malformed_commands_are_refused_and_the_next_one_parses() {
        for bad in [
            &b"AT*SENDIM,x,2,ack,\n"[..],
            b"AT*SENDIM,1,256,ack,z\n",
            b"AT*SENDIM,1,2,maybe,z\n",
            b"AT*SENDIM,1,2,ack,zz\n",
            b"AT*SENDIM,1,2\n",
            b"AT*SENDIM,-1,2,ack,\n",
            b"AT\x15?AL\n",
            b"OK\n",
        ] {
            let mut stream = bad.to_vec();
            stream.extend_from_slice(b"AT?AL\n");
            assert_eq!(
                all(&stream),
                vec![HostCommand::Malformed, HostCommand::QueryAddress],
                "{:?}",
                bad.escape_ascii()
            );
        }
    }

    #[test]
    fn lines_are_written_as_the_grammar_says() {
        let r = RecvIm {
            src: 3,
            dst: 1,
            flag: Flag::Ack,
            duration_us: 420,
            rssi: -50,
            integrity: 180,
            velocity: 0.0,
            data: b"x,\n",
        };
        assert_eq!(r.bytes(), b"RECVIM,3,3,1,ack,420,-50,180,0.00,x,\n\r\n");
        assert_eq!(delivery_report(4, true), b"DELIVEREDIM,4\r\n");
        assert_eq!(delivery_report(4, false), b"FAILEDIM,4\r\n");
        assert_eq!(line("OK"), b"OK\r\n");
    }
}
