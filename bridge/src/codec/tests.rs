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
