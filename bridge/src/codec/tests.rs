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
    assert!(matches!(c.decode(&frame("00000917#00000BB8")), Err(DecodeError::WrongDlc { got: 4, expected: 8, .. })));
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
    assert_eq!(e.what, "timestamp must be (sec.usec) with 6 microsecond digits, within u64 µs");
    let max = parse_candump_line("(18446744073709.551615) vcan0 123#").unwrap();
    assert_eq!(max.0, u64::MAX);
    assert!(parse_candump_line("(18446744073709.551616) vcan0 123#").is_err());
}

#[test]
fn status_4_and_status_5_fixed_vectors() {
    let c = codec();
    // STATUS_4 (cmd 16 = 0x10) from node 0x17, big-endian int16s by hand: 25.5 °C / 0.1 = 255 = 00FF,
    // −3.0 / 0.1 = −30 = FFE2, 12.3 / 0.1 = 123 = 007B, 90° / 0.02 = 4500 = 1194.
    let (node, msg) = c.decode(&frame("00001017#00FFFFE2007B1194")).unwrap();
    assert_eq!(node, 0x17);
    let Message::Feedback(Feedback::Status4 { temp_fet, temp_motor, current_in, pid_pos }) = msg else {
        panic!("{msg:?}")
    };
    for (got, want) in [(temp_fet, 25.5), (temp_motor, -3.0), (current_in, 12.3), (pid_pos, 90.0)] {
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    }
    let back = c.encode_feedback(0x17, &Feedback::Status4 { temp_fet, temp_motor, current_in, pid_pos }).unwrap();
    assert_eq!(hex(&back), "00001017#00FFFFE2007B1194");
    // STATUS_5 (cmd 27 = 0x1B) from node 5: tachometer −2 = FFFFFFFE, 48.2 V / 0.1 = 482 = 01E2, reserved 0.
    let (node, msg) = c.decode(&frame("00001B05#FFFFFFFE01E20000")).unwrap();
    assert_eq!(node, 5);
    let Message::Feedback(Feedback::Status5 { tachometer, v_in }) = msg else { panic!("{msg:?}") };
    assert_eq!(tachometer, -2.0);
    assert!((v_in - 48.2).abs() < 1e-9);
    let back = c.encode_feedback(5, &Feedback::Status5 { tachometer, v_in }).unwrap();
    assert_eq!(hex(&back), "00001B05#FFFFFFFE01E20000");
    // Every signal by name, in DBC order.
    let (cmd, node, name, v) = c.decode_signals(&frame("00001B05#FFFFFFFE01E20000")).unwrap();
    assert_eq!((cmd, node, name), (cmd::STATUS_5, 5, "STATUS_5"));
    assert_eq!(v.iter().map(|(n, _)| *n).collect::<Vec<_>>(), ["tachometer", "v_in", "reserved"]);
    // Commands decode to commands.
    assert_eq!(c.decode(&frame("00000005#0000C350")).unwrap(), (5, Message::Command(Command::Duty(0.5))));
    assert_eq!(c.decode(&frame("00000305#FFFFF448")).unwrap(), (5, Message::Command(Command::Rpm(-3000.0))));
    assert_eq!(c.decode(&frame("00000117#0000C738")).unwrap(), (0x17, Message::Command(Command::Current(51.0))));
}

#[test]
fn range_edges_are_exact() {
    let c = codec();
    // STATUS.current: int16 × 0.1, raw −32768 ..= 32767.
    let st = |current| c.encode_feedback(1, &Feedback::Status { erpm: 0.0, current, duty: 0.0 });
    assert_eq!(hex(&st(3276.7).unwrap()), "00000901#000000007FFF0000");
    assert_eq!(hex(&st(-3276.8).unwrap()), "00000901#0000000080000000");
    for bad in [3276.8, -3276.9] {
        let Err(EncodeError::OutOfRange { signal, value, min, max }) = st(bad) else { panic!("{bad}") };
        assert_eq!((signal.as_str(), value), ("current", bad));
        assert!((min + 3276.8).abs() < 1e-9 && (max - 3276.7).abs() < 1e-9, "{min} {max}");
    }
    assert_eq!(c.encode_signals(99, 1, &[]), Err(EncodeError::UnknownMessage(99)));
    assert!(matches!(
        c.encode_command(1, &Command::Rpm(f64::INFINITY)),
        Err(EncodeError::NotFinite { ref signal, .. }) if signal == "erpm"
    ));
    // Signals not given are zero.
    assert_eq!(hex(&c.encode_signals(cmd::STATUS, 2, &[("duty", -0.001)]).unwrap()), "00000902#000000000000FFFF");
    assert_eq!(hex(&c.encode_signals(cmd::STATUS, 2, &[("duty", 0.001)]).unwrap()), "00000902#0000000000000001");
}

/// The VESC profile is all big-endian; a little-endian (Intel) variant checks the other bit walk and the
/// unsigned range, against bytes written out by hand.
#[test]
fn little_endian_and_unsigned_signals() {
    let le = VESC_DBC.replace(
        " SG_ erpm : 7|32@0- (1,0) [-100000|100000] \"rpm\" VESC",
        " SG_ erpm : 0|32@1- (1,0) [-100000|100000] \"rpm\" VESC",
    );
    assert_ne!(le, VESC_DBC);
    let c = VescCodec::from_dbc(&le).unwrap();
    // −3000 = FFFFF448, least significant byte first.
    let f = c.encode_command(5, &Command::Rpm(-3000.0)).unwrap();
    assert_eq!(hex(&f), "00000305#48F4FFFF");
    assert_eq!(c.decode(&f).unwrap(), (5, Message::Command(Command::Rpm(-3000.0))));
    assert_eq!(c.decode(&frame("00000305#B80B0000")).unwrap(), (5, Message::Command(Command::Rpm(3000.0))));
    // A 12-bit little-endian unsigned field from bit 4: value 0xABC sits in bits 4..16.
    let u = le.replace("0|32@1-", "4|12@1+");
    let c = VescCodec::from_dbc(&u).unwrap();
    assert_eq!(hex(&c.encode_command(1, &Command::Rpm(f64::from(0xABC))).unwrap()), "00000301#C0AB0000");
    assert_eq!(c.decode(&frame("00000301#C0AB0000")).unwrap(), (1, Message::Command(Command::Rpm(f64::from(0xABC)))));
    assert_eq!(hex(&c.encode_command(1, &Command::Rpm(4095.0)).unwrap()), "00000301#F0FF0000");
    let Err(EncodeError::OutOfRange { min, max, .. }) = c.encode_command(1, &Command::Rpm(4096.0)) else { panic!() };
    assert_eq!((min, max), (0.0, 4095.0));
    assert!(matches!(c.encode_command(1, &Command::Rpm(-1.0)), Err(EncodeError::OutOfRange { .. })));
    // Big-endian unsigned 12 bits from bit 7 (MSB of byte 0): 0xABC = AB C0.
    let be = VESC_DBC.replace("7|32@0- (1,0) [-100000|100000] \"rpm\" VESC", "7|12@0+ (1,0) [0|4095] \"rpm\" VESC");
    let c = VescCodec::from_dbc(&be).unwrap();
    assert_eq!(hex(&c.encode_command(1, &Command::Rpm(f64::from(0xABC))).unwrap()), "00000301#ABC00000");
    assert_eq!(c.decode(&frame("00000301#ABC00000")).unwrap(), (1, Message::Command(Command::Rpm(f64::from(0xABC)))));
    // An offset: phys = raw · 2 − 10.
    let off = VESC_DBC.replace("SG_ erpm : 7|32@0- (1,0)", "SG_ erpm : 7|32@0- (2,-10)");
    let c = VescCodec::from_dbc(&off).unwrap();
    assert_eq!(hex(&c.encode_command(1, &Command::Rpm(0.0)).unwrap()), "00000301#00000005");
    assert_eq!(c.decode(&frame("00000301#00000005")).unwrap(), (1, Message::Command(Command::Rpm(0.0))));
    // Its physical range is raw · 2 − 10 over int32: [−2³² − 10, 2³² − 12].
    let Err(EncodeError::OutOfRange { min, max, .. }) = c.encode_command(1, &Command::Rpm(2f64.powi(32))) else {
        panic!()
    };
    assert_eq!((min, max), (-(2f64.powi(32)) - 10.0, 2f64.powi(32) - 12.0));
}

/// Overlapping signals: encoding walks the DBC's signals in order and the later one's bits win, cleared bits
/// included (SET_RPM's erpm = −1 sets all 32 bits, then an 8-bit erpm_hi = 0 over its top byte clears them).
#[test]
fn a_later_signal_overwrites_an_earlier_ones_bits() {
    let erpm = " SG_ erpm : 7|32@0- (1,0) [-100000|100000] \"rpm\" VESC\n";
    assert!(VESC_DBC.contains(erpm));
    let text = VESC_DBC.replace(erpm, &format!("{erpm} SG_ erpm_hi : 7|8@0+ (1,0) [0|255] \"\" VESC\n"));
    let c = VescCodec::from_dbc(&text).unwrap();
    assert_eq!(hex(&c.encode_command(1, &Command::Rpm(-1.0)).unwrap()), "00000301#00FFFFFF");
    let f = c.encode_signals(cmd::SET_RPM, 1, &[("erpm", -1.0), ("erpm_hi", 0xA5 as f64)]).unwrap();
    assert_eq!(hex(&f), "00000301#A5FFFFFF");
}

#[test]
fn every_bad_profile_is_named() {
    let bad = |from: &str, to: &str| {
        let text = VESC_DBC.replace(from, to);
        assert_ne!(text, VESC_DBC, "{from}");
        VescCodec::from_dbc(&text).unwrap_err()
    };
    // A node byte in the id, and a standard id.
    assert_eq!(
        bad("BO_ 2147484416 SET_RPM", "BO_ 2147484417 SET_RPM"),
        LoadError::BadId { name: "SET_RPM".into(), id: 0x301 }
    );
    assert_eq!(
        bad("BO_ 2147484416 SET_RPM", "BO_ 768 SET_RPM"),
        LoadError::BadId { name: "SET_RPM".into(), id: 0x300 }
    );
    let fix = |e: LoadError| match e {
        LoadError::BadSignal { fix, .. } => fix,
        other => panic!("{other}"),
    };
    assert_eq!(fix(bad("SET_RPM: 4", "SET_RPM: 9")), "message size must be 0..=8 bytes (classic CAN)");
    assert_eq!(
        fix(bad(
            "erpm : 7|32@0- (1,0) [-100000|100000] \"rpm\" VESC",
            "erpm : 7|33@0- (1,0) [-100000|100000] \"rpm\" VESC"
        )),
        "size must be 1..=32 bits"
    );
    assert_eq!(
        fix(bad(
            "erpm : 7|32@0- (1,0) [-100000|100000] \"rpm\" VESC",
            "erpm : 7|0@0- (1,0) [-100000|100000] \"rpm\" VESC"
        )),
        "size must be 1..=32 bits"
    );
    assert_eq!(
        fix(bad(
            "SG_ erpm : 7|32@0- (1,0) [-100000|100000] \"rpm\" VESC",
            "SG_ erpm : 7|32@0- (0,0) [-100000|100000] \"rpm\" VESC"
        )),
        "factor must be finite and non-zero, offset finite"
    );
    // Bits past the end: big-endian 32 bits from bit 15 need 5 bytes; little-endian 32 bits from bit 1 too.
    assert_eq!(
        fix(bad(
            "erpm : 7|32@0- (1,0) [-100000|100000] \"rpm\" VESC",
            "erpm : 15|32@0- (1,0) [-100000|100000] \"rpm\" VESC"
        )),
        "signal bits extend past the message length"
    );
    assert_eq!(
        fix(bad(
            "erpm : 7|32@0- (1,0) [-100000|100000] \"rpm\" VESC",
            "erpm : 1|32@1- (1,0) [-100000|100000] \"rpm\" VESC"
        )),
        "signal bits extend past the message length"
    );
    // Exactly filling the message is fine (little-endian 32 bits from bit 0, big-endian 8 bits ending at bit 24).
    assert!(
        VescCodec::from_dbc(&VESC_DBC.replace(
            "erpm : 7|32@0- (1,0) [-100000|100000] \"rpm\" VESC",
            "erpm : 0|32@1- (1,0) [-100000|100000] \"rpm\" VESC"
        ))
        .is_ok()
    );
    assert!(
        VescCodec::from_dbc(&VESC_DBC.replace(
            "erpm : 7|32@0- (1,0) [-100000|100000] \"rpm\" VESC",
            "erpm : 31|8@0- (1,0) [-100000|100000] \"rpm\" VESC"
        ))
        .is_ok()
    );
    // Big-endian from bit 32 of a 4-byte message: the first bit is already one past the end.
    assert_eq!(
        fix(bad(
            "erpm : 7|32@0- (1,0) [-100000|100000] \"rpm\" VESC",
            "erpm : 32|1@0- (1,0) [-100000|100000] \"rpm\" VESC"
        )),
        "signal bits extend past the message length"
    );
    // A required message under another name at the same command.
    assert_eq!(bad("SET_DUTY", "SET_DUTZ"), LoadError::MissingMessage("SET_DUTY"));
}

#[test]
fn every_rejection_is_counted_once() {
    let c = codec();
    assert_eq!(c.stats(), DecodeStats::default());
    let rtr = Frame { rtr: true, ..Frame::extended(0x917, &[0; 8]) };
    assert_eq!(c.decode(&rtr), Err(DecodeError::NotData));
    assert_eq!(c.stats(), DecodeStats { not_data: 1, ..DecodeStats::default() });
    assert_eq!(c.decode_signals(&frame("123#")).unwrap_err(), DecodeError::StandardId(0x123));
    assert_eq!(c.stats(), DecodeStats { not_data: 1, unknown_id: 1, ..DecodeStats::default() });
    assert!(matches!(
        c.decode(&frame("00000117#0000C73800")),
        Err(DecodeError::WrongDlc { got: 5, expected: 4, node: 0x17, ref message }) if message == "SET_CURRENT"
    ));
    assert_eq!(c.stats(), DecodeStats { not_data: 1, unknown_id: 1, wrong_dlc: 1, ok: 0 });
    c.decode(&frame("00000117#0000C738")).unwrap();
    c.decode(&frame("00000117#0000C738")).unwrap();
    assert_eq!(c.stats(), DecodeStats { not_data: 1, unknown_id: 1, wrong_dlc: 1, ok: 2 });
}

#[test]
fn frames_cut_and_mask() {
    let f = Frame::extended(0xFFFF_FFFF, &[1, 2, 3, 4, 5, 6, 7, 8, 9, 10]);
    assert_eq!((f.id, f.len, f.extended, f.rtr, f.error), (0x1FFF_FFFF, 8, true, false, false));
    assert_eq!(f.payload(), &[1, 2, 3, 4, 5, 6, 7, 8]);
    let g = Frame::extended(0x42, &[9, 8]);
    assert_eq!((g.payload(), g.data), (&[9u8, 8][..], [9, 8, 0, 0, 0, 0, 0, 0]));
}

#[test]
fn candump_formats_and_rejects_exactly() {
    // Leading zeros of the microseconds; standard ids masked to 11 bits, extended to 29, error ids flagged.
    let std =
        Frame { id: 0xFFFF, extended: false, rtr: false, error: false, len: 1, data: [0xAB, 0, 0, 0, 0, 0, 0, 0] };
    assert_eq!(candump_line(42, "can1", &std), "(0.000042) can1 7FF#AB");
    let ext = Frame { id: 0xFFFF_FFFF, ..Frame::extended(0, &[]) };
    assert_eq!(candump_line(3_000_001, "can1", &ext), "(3.000001) can1 1FFFFFFF#");
    let err = Frame { id: 0x40, extended: true, rtr: false, error: true, len: 8, data: [0; 8] };
    assert_eq!(candump_line(0, "can0", &err), "(0.000000) can0 20000040#0000000000000000");
    let rtr = Frame { rtr: true, ..Frame::extended(0x117, &[1, 2]) };
    // A remote frame's length follows the R, as can-utils writes it (`#R` alone is length 0).
    assert_eq!(candump_line(0, "can0", &rtr), "(0.000000) can0 00000117#R2");
    assert_eq!(parse_candump_line("(0.000000) can0 00000117#R2").unwrap().2, Frame { data: [0; 8], ..rtr });
    // Parsing: eight data bytes are the maximum; every failure names its reason.
    let (t, i, f) = parse_candump_line("(12.000345) vcan7 1FFFFFFF#0102030405060708").unwrap();
    assert_eq!((t, i.as_str()), (12_000_345, "vcan7"));
    assert_eq!((f.id, f.extended, f.error, f.len, f.data), (0x1FFF_FFFF, true, false, 8, [1, 2, 3, 4, 5, 6, 7, 8]));
    let what = |l: &str| parse_candump_line(l).unwrap_err().what;
    let time = "timestamp must be (sec.usec) with 6 microsecond digits, within u64 µs";
    let field = "a line is (sec.usec) iface ID#DATA: a field is missing";
    let body = "frame must be ID#DATA: a 3-digit (11-bit) or 8-digit (29-bit) hex id, 0..8 data bytes as hex pairs, or #R[len]";
    assert_eq!(what(""), "empty line");
    assert_eq!(what("  "), "empty line");
    for l in [
        "1.000000 can0 123#",
        "(1000000) can0 123#",
        "(1.00000) can0 123#",
        "(x.000000) can0 123#",
        "(1.00000x) can0 123#",
    ] {
        assert_eq!(what(l), time, "{l}");
    }
    assert_eq!(what("(1.000000)"), field);
    assert_eq!(what("(1.000000) can0"), field);
    for l in ["123", "12G#", "800#", "0123#", "123#010203040506070809", "123#012", "123#0G", "123#R9"] {
        assert_eq!(what(&format!("(1.000000) can0 {l}")), body, "{l}");
    }
    // candump -x's direction field is read and dropped; anything else after the frame is refused.
    assert_eq!(parse_candump_line("(1.000000) can0 123#01 T").unwrap().2, frame("123#01"));
    assert_eq!(parse_candump_line("(1.000000) can0 123#01 R").unwrap().2, frame("123#01"));
    assert_eq!(what("(1.000000) can0 123# extra"), "the field after the frame must be R or T (candump -x) or nothing");
    assert_eq!(what("(1.000000) can0 123# R extra"), "trailing text after the frame and its direction");
    assert_eq!(what("(1.000000) can0 123#\n(2.000000) can0 124#"), "more than one line");
    assert_eq!(what("(1.000000) can0 123##1AABB"), "a CAN FD frame: the bridge speaks classic CAN only");
    // An error flag with a 29-bit class keeps the class bits.
    let e = parse_candump_line("(1.000000) can0 3FFFFFFF#").unwrap().2;
    assert_eq!((e.id, e.error, e.extended), (0x1FFF_FFFF, true, true));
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
