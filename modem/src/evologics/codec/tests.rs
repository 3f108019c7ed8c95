//! Tests of the codec: fixed byte vectors, split reads at every byte boundary, round trips.

use super::*;

fn parse_all(bytes: &[u8]) -> Vec<Result<Incoming, CodecError>> {
    let mut p = ReplyParser::new();
    p.push(bytes);
    std::iter::from_fn(|| p.next_item()).collect()
}

/// Feeds `bytes` split at `cut` (two pushes), taking items after each push.
fn parse_split(bytes: &[u8], cut: usize) -> Vec<Result<Incoming, CodecError>> {
    let mut p = ReplyParser::new();
    let mut out = Vec::new();
    for piece in [&bytes[..cut], &bytes[cut..]] {
        p.push(piece);
        out.extend(std::iter::from_fn(|| p.next_item()));
    }
    out
}

fn recvim(src: u8, dst: u8, flag: ImFlag, data: &[u8]) -> RecvFrame {
    RecvFrame {
        kind: RecvKind::Im,
        src,
        dst,
        flag: Some(flag),
        duration_us: Some(1250),
        timestamp_us: None,
        bitrate: None,
        propagation_us: None,
        rssi: -47,
        integrity: 183,
        velocity: 0.25,
        data: data.to_vec(),
    }
}

#[test]
fn sendim_encodes_to_the_documented_bytes() {
    let cmd = Command::SendIm { dst: 2, flag: ImFlag::Ack, data: b"hello".to_vec() };
    assert_eq!(cmd.encode(), b"AT*SENDIM,5,2,ack,hello\n");
    let tricky = Command::SendIm { dst: 255, flag: ImFlag::NoAck, data: b"a,b\r\nc".to_vec() };
    assert_eq!(tricky.encode(), b"AT*SENDIM,6,255,noack,a,b\r\nc\n");
    assert_eq!(tricky.summary(), "AT*SENDIM,6,255,noack,<6 bytes>");
    assert_eq!(Command::QueryAddress.encode(), b"AT?AL\n");
}

#[test]
fn recvim_with_commas_and_line_ends_in_its_data() {
    let bytes = b"RECVIM,6,1,2,ack,1250,-47,183,0.25,a,b\r\nc\r\n";
    let items = parse_all(bytes);
    assert_eq!(items, vec![Ok(Incoming::Notification(Notification::Recv(recvim(1, 2, ImFlag::Ack, b"a,b\r\nc"))))]);
    // Encoding gives the same bytes back.
    assert_eq!(recvim(1, 2, ImFlag::Ack, b"a,b\r\nc").encode(), bytes);
}

#[test]
fn data_that_looks_like_replies_is_data() {
    // The payload is "OK\r\nRECVIM," — 11 bytes — and must not be taken for a reply or a nested frame.
    let bytes = b"RECVIM,11,3,255,noack,900,-60,120,-1.50,OK\r\nRECVIM,\nOK\r\n";
    let items = parse_all(bytes);
    let mut frame = recvim(3, 255, ImFlag::NoAck, b"OK\r\nRECVIM,");
    frame.duration_us = Some(900);
    frame.rssi = -60;
    frame.integrity = 120;
    frame.velocity = -1.5;
    assert_eq!(items, vec![Ok(Incoming::Notification(Notification::Recv(frame))), Ok(Incoming::Reply(Reply::Ok))]);
}

/// A stream mixing every kind of item, with `\r\n` and bare `\n` line ends.
const STREAM: &[u8] = b"OK\r\nSENDSTART,2,im,1234,0\r\nRECVSTART\r\n\
RECVIM,6,1,2,ack,1250,-47,183,0.25,a,b\r\nc\r\nRECVEND,123456,1250,-47,183\r\n\
DELIVEREDIM,2\nFAILEDIM,7\r\n1\r\nBUSY delivering data to address 2\r\nERROR WRONG FORMAT\r\n\
USBLLONG,1.0,2.0,3,0.1,0.2,0.3,0.4,0.5,0.6,0.1,0.2,0.3,1200,-50,150,0.1\r\nFUTUREKIND,1,2\r\n\
[*]OK\r\nERROR EFAULT\r\n\r\nRECVPBM,3,4,1,800,-40,190,0.00,x\ny\r\n\
RECV,2,4,1,976,-41,191,667,0.00,\r\n\r\nRECVIM,p7,1,5,1,noack,10,-1,2,0.00,Z\r\n";

fn stream_items() -> Vec<Result<Incoming, CodecError>> {
    let n = |x| Ok(Incoming::Notification(x));
    let other =
        |k: &str, line: &str, known| n(Notification::Other { keyword: k.to_string(), line: line.to_string(), known });
    let mut pbm = recvim(4, 1, ImFlag::NoAck, b"x\ny");
    pbm.kind = RecvKind::Pbm;
    pbm.flag = None;
    pbm.duration_us = Some(800);
    pbm.rssi = -40;
    pbm.integrity = 190;
    pbm.velocity = 0.0;
    let burst = RecvFrame {
        kind: RecvKind::Burst,
        src: 4,
        dst: 1,
        flag: None,
        duration_us: None,
        timestamp_us: None,
        bitrate: Some(976),
        propagation_us: Some(667),
        rssi: -41,
        integrity: 191,
        velocity: 0.0,
        data: b"\r\n".to_vec(),
    };
    let mut pid = recvim(5, 1, ImFlag::NoAck, b"Z");
    pid.duration_us = Some(10);
    pid.rssi = -1;
    pid.integrity = 2;
    pid.velocity = 0.0;
    vec![
        Ok(Incoming::Reply(Reply::Ok)),
        other("SENDSTART", "SENDSTART,2,im,1234,0", true),
        other("RECVSTART", "RECVSTART", true),
        n(Notification::Recv(recvim(1, 2, ImFlag::Ack, b"a,b\r\nc"))),
        other("RECVEND", "RECVEND,123456,1250,-47,183", true),
        n(Notification::DeliveredIm { dst: 2 }),
        n(Notification::FailedIm { dst: 7 }),
        Ok(Incoming::Reply(Reply::Value("1".into()))),
        Ok(Incoming::Reply(Reply::Busy("delivering data to address 2".into()))),
        Ok(Incoming::Reply(Reply::Error("WRONG FORMAT".into()))),
        other("USBLLONG", "USBLLONG,1.0,2.0,3,0.1,0.2,0.3,0.4,0.5,0.6,0.1,0.2,0.3,1200,-50,150,0.1", true),
        other("FUTUREKIND", "FUTUREKIND,1,2", false),
        Ok(Incoming::Reply(Reply::Ok)),
        n(Notification::AsyncError("EFAULT".into())),
        n(Notification::Recv(pbm)),
        n(Notification::Recv(burst)),
        n(Notification::Recv(pid)),
    ]
}

#[test]
fn a_mixed_stream_parses_in_order() {
    assert_eq!(parse_all(STREAM), stream_items());
}

#[test]
fn split_reads_at_every_byte_boundary_give_the_same_items() {
    let expected = stream_items();
    for cut in 0..=STREAM.len() {
        assert_eq!(parse_split(STREAM, cut), expected, "split at byte {cut}");
    }
    // And one byte at a time.
    let mut p = ReplyParser::new();
    let mut items = Vec::new();
    for b in STREAM {
        p.push(std::slice::from_ref(b));
        items.extend(std::iter::from_fn(|| p.next_item()));
    }
    assert_eq!(items, expected);
    assert_eq!(p.buffered(), 0);
}

#[test]
fn a_non_text_line_is_a_typed_error_naming_it_and_parsing_goes_on() {
    let items = parse_all(b"\x15\xfeOK?\r\nOK\r\n");
    assert_eq!(
        items,
        vec![
            Err(CodecError::NonText { line: "\\x15\\xfeOK?".into(), byte: 0x15, offset: 0 }),
            Ok(Incoming::Reply(Reply::Ok)),
        ]
    );
    let msg = items[0].as_ref().err().map(ToString::to_string).unwrap_or_default();
    assert!(msg.contains("\\x15\\xfeOK?") && msg.contains("0x15"), "{msg}");
}

#[test]
fn bad_fields_are_typed_errors_naming_field_and_line() {
    let items =
        parse_all(b"RECVIM,1,x,2,ack,1,-1,1,0.0,Q\r\nDELIVEREDIM,abc\r\nRECVIM,1,1,2,maybe,1,-1,1,0.0,Q\r\nOK\r\n");
    assert_eq!(items.len(), 4);
    match &items[0] {
        Err(CodecError::BadField { keyword: "RECVIM", field: "source", value, line, .. }) => {
            assert_eq!(value, "x");
            assert!(line.starts_with("RECVIM,1,x,2"), "{line}");
        }
        other => panic!("expected a bad source field, got {other:?}"),
    }
    assert!(matches!(&items[1], Err(CodecError::BadField { keyword: "DELIVEREDIM", field: "destination", .. })));
    assert!(matches!(&items[2], Err(CodecError::BadField { field: "flag", .. })));
    assert_eq!(items[3], Ok(Incoming::Reply(Reply::Ok)));
}

#[test]
fn a_wrong_length_field_is_caught_and_the_parser_resynchronises() {
    // Length 3, but 5 data bytes follow: the byte after the 3rd is not an end of line.
    let items = parse_all(b"RECVIM,3,1,2,noack,1,-1,1,0.0,abcde\r\nOK\r\n");
    assert!(
        matches!(&items[0], Err(CodecError::MissingTerminator { keyword: "RECVIM", len: 3, found, .. }) if found.starts_with("de")),
        "{items:?}"
    );
    assert_eq!(items[1], Ok(Incoming::Reply(Reply::Ok)));
    // A header cut by an end of line.
    let items = parse_all(b"RECVIM,3,1,2\r\nOK\r\n");
    assert!(matches!(&items[0], Err(CodecError::TruncatedHeader { keyword: "RECVIM", .. })), "{items:?}");
    assert_eq!(items[1], Ok(Incoming::Reply(Reply::Ok)));
    // An absurd length.
    let items = parse_all(b"RECVIM,99999,1,2,ack,1,-1,1,0.0,x\r\nOK\r\n");
    assert!(matches!(&items[0], Err(CodecError::BadField { field: "length", .. })), "{items:?}");
    assert_eq!(items[1], Ok(Incoming::Reply(Reply::Ok)));
}

#[test]
fn an_overlong_line_is_reported_and_dropped() {
    let mut p = ReplyParser::new();
    p.push(&vec![b'A'; MAX_LINE + 1]);
    assert!(matches!(p.next_item(), Some(Err(CodecError::Overlong { len, .. })) if len == MAX_LINE + 1));
    // The rest of the overlong line is dropped when it arrives, not read as a line of its own.
    p.push(b"AOK");
    assert_eq!(p.next_item(), None);
    p.push(b"\r\nOK\r\n");
    assert_eq!(p.next_item(), Some(Ok(Incoming::Reply(Reply::Ok))));
    assert_eq!(p.next_item(), None);
}

/// A line broken before its end arrived (a header longer than the limit, here) is dropped to its end
/// whether the bytes come at once or one by one: the tail is never read as a line of its own (the byte-wise
/// reader used to resynchronise mid-line and report the tail as a value).
#[test]
fn a_line_broken_before_its_end_is_dropped_to_its_end_however_it_arrives() {
    let mut stream = b"RECVIM,".to_vec();
    stream.extend(std::iter::repeat_n(b'7', 200));
    stream.extend_from_slice(b"tail\r\nOK\r\n");
    let whole = parse_all(&stream);
    let mut p = ReplyParser::new();
    let mut split = Vec::new();
    for b in &stream {
        p.push(std::slice::from_ref(b));
        split.extend(std::iter::from_fn(|| p.next_item()));
    }
    assert_eq!(whole.len(), 2, "{whole:?}");
    assert!(matches!(whole[0], Err(CodecError::TruncatedHeader { .. })), "{whole:?}");
    assert_eq!(whole[1], Ok(Incoming::Reply(Reply::Ok)));
    assert_eq!(split.len(), 2, "{split:?}");
    assert!(matches!(split[0], Err(CodecError::TruncatedHeader { .. })), "{split:?}");
    assert_eq!(split[1], Ok(Incoming::Reply(Reply::Ok)));
}

#[test]
fn an_incomplete_frame_waits_for_more() {
    let mut p = ReplyParser::new();
    p.push(b"RECVIM,4,1,2,ack,1,-1,1,0.0,ab\r");
    assert_eq!(p.next_item(), None);
    p.push(b"\n");
    assert_eq!(p.next_item(), None, "2 of 4 data bytes plus \\r\\n is not the end");
    p.push(b"\r\n");
    match p.next_item() {
        Some(Ok(Incoming::Notification(Notification::Recv(f)))) => assert_eq!(f.data, b"ab\r\n"),
        other => panic!("expected a frame, got {other:?}"),
    }
}

#[test]
fn replies_round_trip() {
    let items = [
        Incoming::Reply(Reply::Ok),
        Incoming::Reply(Reply::Error("WRONG FORMAT".into())),
        Incoming::Reply(Reply::Busy("BACKOFF STATE".into())),
        Incoming::Reply(Reply::Value("17".into())),
        Incoming::Notification(Notification::DeliveredIm { dst: 3 }),
        Incoming::Notification(Notification::FailedIm { dst: 4 }),
        Incoming::Notification(Notification::CanceledIm { dst: 5 }),
        Incoming::Notification(Notification::Recv(recvim(9, 8, ImFlag::Force, &[0, 255, b'\n', b',', 13]))),
    ];
    let bytes: Vec<u8> = items.iter().flat_map(Incoming::encode).collect();
    let parsed: Vec<_> = parse_all(&bytes).into_iter().collect::<Result<_, _>>().unwrap_or_default();
    assert_eq!(parsed, items);
}

fn commands(bytes: &[u8], cut: usize) -> Vec<Result<Command, CodecError>> {
    let mut p = CommandParser::new();
    let mut out = Vec::new();
    for piece in [&bytes[..cut], &bytes[cut..]] {
        p.push(piece);
        out.extend(std::iter::from_fn(|| p.next_item()));
    }
    out
}

#[test]
fn commands_round_trip_at_every_split() {
    let cmds = vec![
        Command::QueryAddress,
        Command::SendIm { dst: 2, flag: ImFlag::Ack, data: b"x,\r\nAT?AL\n".to_vec() },
        Command::Other("AT?S".into()),
        Command::SendIm { dst: 255, flag: ImFlag::NoAck, data: vec![0, 1, 2, b'\r'] },
    ];
    let bytes: Vec<u8> = cmds.iter().flat_map(Command::encode).collect();
    let expected: Vec<Result<Command, CodecError>> = cmds.into_iter().map(Ok).collect();
    for cut in 0..=bytes.len() {
        assert_eq!(commands(&bytes, cut), expected, "split at byte {cut}");
    }
    // `\r\n` after the data is accepted too.
    assert_eq!(
        commands(b"AT*SENDIM,1,3,noack,Q\r\n", 0),
        vec![Ok(Command::SendIm { dst: 3, flag: ImFlag::NoAck, data: b"Q".to_vec() })]
    );
}

#[test]
fn garbled_commands_are_typed_errors() {
    let out = commands(b"HELLO\r\nAT*SENDIM,2,300,ack,ab\nAT*SENDIM,1,2,ack,abc\nAT?AL\n", 0);
    assert!(matches!(&out[0], Err(CodecError::NotACommand { line }) if line == "HELLO"), "{out:?}");
    assert!(matches!(&out[1], Err(CodecError::BadField { field: "destination", value, .. }) if value == "300"));
    assert!(matches!(&out[2], Err(CodecError::MissingTerminator { len: 1, .. })), "{out:?}");
    assert_eq!(out[3], Ok(Command::QueryAddress));
}
