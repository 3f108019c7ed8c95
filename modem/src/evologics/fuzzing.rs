//! Fuzzing oracle of the driver's AT reply parser ([`ReplyParser`]), shared by the cargo-fuzz target
//! `at_reply` (`fuzz/`) and the stable corpus replay (`tests/fuzz_corpus.rs` of the root crate). It takes
//! arbitrary bytes, must never panic on them, and panics only when an oracle fails: that is a bug.

use super::codec::{Incoming, MAX_LINE, Notification, ReplyParser};

/// Every item (or error) the parser takes off `bytes`, fed in pieces of `piece` bytes.
fn items(bytes: &[u8], piece: usize) -> Vec<Result<Incoming, String>> {
    let mut p = ReplyParser::new();
    let mut out = Vec::new();
    for chunk in bytes.chunks(piece.max(1)) {
        p.push(chunk);
        while let Some(item) = p.next_item() {
            out.push(item.map_err(|e| e.to_string()));
        }
    }
    out
}

/// The modem's output as the driver reads it: the items do not depend on how the bytes were split (whole,
/// or one byte at a time, as TCP may deliver them); and every item re-encodes
/// ([`Incoming::encode`]) to bytes that parse to exactly one item whose encoding is the same again (a fixed
/// point: the encoder rounds the velocity to two decimals and drops a `p<pid>` prefix, so the first round
/// may change the item). True when at least one item decoded.
pub fn at_reply(bytes: &[u8]) -> bool {
    let whole = items(bytes, bytes.len());
    // Past MAX_LINE bytes without an end of line, a piecewise reader gives up on a line that the whole
    // buffer would end: the one documented way the split can matter.
    if bytes.len() <= MAX_LINE {
        let split = items(bytes, 1);
        let ok = |v: &[Result<Incoming, String>]| -> Vec<String> {
            v.iter().filter_map(|i| i.as_ref().ok()).map(|i| format!("{i:?}")).collect()
        };
        assert_eq!(ok(&split), ok(&whole), "byte-by-byte parsing gave other items than the whole input");
        let errors = |v: &[Result<Incoming, String>]| v.iter().filter(|i| i.is_err()).count();
        assert_eq!(errors(&split), errors(&whole), "byte-by-byte parsing gave another number of errors");
    }
    for item in whole.iter().filter_map(|i| i.as_ref().ok()) {
        // A finite speed beyond ~1e140 m/s written with two decimals exceeds the parser's header limit.
        if let Incoming::Notification(Notification::Recv(f)) = item
            && f.velocity.abs() > 1e100
        {
            continue;
        }
        let once = item.encode();
        let again = items(&once, once.len());
        match &again[..] {
            [Ok(back)] => assert_eq!(back.encode(), once, "{item:?}: re-encoding is not a fixed point"),
            other => panic!("{item:?} encodes to {:?}, which parses to {other:?}", once.escape_ascii().to_string()),
        }
    }
    whole.iter().any(Result::is_ok)
}

#[cfg(test)]
mod tests {
    use super::at_reply;

    #[test]
    fn the_oracle_accepts_modem_output_and_reports_what_decoded() {
        assert!(at_reply(b"OK\r\nRECVIM,3,1,2,ack,42,-50,180,0.25,a\nb\r\nDELIVEREDIM,2\r\n"));
        assert!(!at_reply(b"\x15\xfe\r\n"), "a non-text line decodes to nothing");
        assert!(!at_reply(b""));
    }

    /// A header longer than the parser's limit followed by more of the same line: the byte-wise reader must
    /// drop the tail as the whole-buffer reader does (it used to report it as a value line).
    #[test]
    fn a_line_broken_before_its_end_reads_the_same_whole_and_byte_by_byte() {
        let mut input = b"RECVPBM,".to_vec();
        input.extend(std::iter::repeat_n(b'1', 180));
        input.extend_from_slice(b"tail\r\nFAILEDIM,3\r\n");
        assert!(at_reply(&input));
    }
}
