//! Fuzzing oracles for this crate's decoders, shared by the cargo-fuzz targets (`fuzz/`) and the stable
//! corpus-replay tests. Each function takes arbitrary input, must never panic on it, and panics only when
//! an oracle fails: that is a bug. Each returns whether the input decoded.

use crate::codec::{Frame, Message, VescCodec, candump_line, parse_candump_line};
use crate::config::BridgeFile;
use nalgebra::Vector3;

/// The frame encoded by the first 14 bytes (missing ones are zero): id u32 big-endian, flags (bit 0
/// extended, 1 RTR, 2 error), DLC (any value, even > 8), 8 data bytes.
pub fn frame_from_bytes(bytes: &[u8]) -> Frame {
    let mut b = [0u8; 14];
    let n = bytes.len().min(14);
    b[..n].copy_from_slice(&bytes[..n]);
    let mut data = [0u8; 8];
    data.copy_from_slice(&b[6..14]);
    Frame {
        id: u32::from_be_bytes([b[0], b[1], b[2], b[3]]),
        extended: b[4] & 1 != 0,
        rtr: b[4] & 2 != 0,
        error: b[4] & 4 != 0,
        len: b[5],
        data,
    }
}

thread_local! {
    static CODEC: VescCodec = VescCodec::vesc_default().unwrap_or_else(|e| panic!("built-in DBC: {e}"));
}

/// The VESC codec on an arbitrary frame: exactly one counter moves per decode, and a frame that decodes
/// re-encodes (by signals and as a typed message) to a frame that decodes to the same values. True when
/// the frame decoded.
pub fn vesc(bytes: &[u8]) -> bool {
    let f = frame_from_bytes(bytes);
    CODEC.with(|c| {
        let total = |c: &VescCodec| {
            let s = c.stats();
            s.ok + s.unknown_id + s.wrong_dlc + s.not_data
        };
        let before = total(c);
        let r = c.decode_signals(&f);
        assert_eq!(total(c), before + 1, "a decode must move exactly one counter");
        let Ok((cmd, node, name, values)) = r else { return false };
        let re = c.encode_signals(cmd, node, &values).unwrap_or_else(|e| panic!("{name} does not re-encode: {e}"));
        assert_eq!((re.id, re.len, re.extended), (f.id & 0x1FFF_FFFF, f.len, true), "{name}: frame header changed");
        let back = c.decode_signals(&re).unwrap_or_else(|e| panic!("re-encoded {name} rejected: {e}"));
        assert_eq!(back, (cmd, node, name, values.clone()), "{name}: signal round trip changed the values");
        let (n, msg) = c.decode(&f).unwrap_or_else(|e| panic!("{name}: signals decode but the message does not: {e}"));
        let typed = match msg {
            Message::Command(m) => c.encode_command(n, &m),
            Message::Feedback(m) => c.encode_feedback(n, &m),
        };
        let typed = typed.unwrap_or_else(|e| panic!("{name}: typed message does not re-encode: {e}"));
        assert_eq!(c.decode(&typed), Ok((n, msg)), "{name}: typed round trip changed the message");
        true
    })
}

/// A candump line that parses re-formats to a line that parses to the same (time, interface, frame), and
/// formatting that gives the same line again. True when the line parsed.
pub fn candump(text: &str) -> bool {
    let Ok((t, iface, frame)) = parse_candump_line(text) else { return false };
    let line = candump_line(t, &iface, &frame);
    let back = parse_candump_line(&line).unwrap_or_else(|e| panic!("re-formatted line rejected: {e}"));
    assert_eq!(back, (t, iface.clone(), frame), "candump round trip changed the frame");
    assert_eq!(candump_line(back.0, &back.1, &back.2), line, "candump formatting is not a fixed point");
    true
}

/// A bridge config that parses and validates drives its curves and, when its layout has full rank, an
/// allocation whose thrusts stay finite and inside each thruster's range. True when the file parsed and
/// validated.
pub fn bridge_config(text: &str) -> bool {
    let Ok(file) = BridgeFile::parse(text) else { return false };
    for c in &file.curve {
        for p in &c.points {
            let _ = (c.command(p[0]), c.thrust(p[1]));
        }
    }
    let Ok(a) = file.allocation() else { return true };
    let taus = [[0.0, 0.0, 0.0], [400.0, 0.0, 0.0], [0.0, -400.0, 0.0], [0.0, 0.0, 100.0], [1e9, -1e9, 1e9]];
    for tau in taus.map(Vector3::from) {
        let r = a.allocate(&tau);
        assert!((0.0..=1.0).contains(&r.scale), "τ {tau:?}: scale {}", r.scale);
        for (f, t) in r.thrust.iter().zip(&file.thruster) {
            assert!(*f >= t.min && *f <= t.max, "τ {tau:?}: thrust {f} outside [{}, {}]", t.min, t.max);
        }
    }
    true
}
