//! Fuzzing oracles for this crate's decoders, shared by the cargo-fuzz targets (`fuzz/`) and the stable
//! corpus-replay tests. Each function takes arbitrary input, must never panic on it, and panics only when
//! an oracle fails: that is a bug. Each returns whether the input decoded.

use crate::link::{AcousticChannel, LinkProfile, frame};
use auv_plant::VehicleId;

/// Acoustic share frames and command frames, on the same bytes.
///
/// A share frame that decodes must re-encode; the re-encoded frame decodes to the same share and is a fixed
/// point of encode ∘ decode (the encoder may merge equal plan runs, so it need not equal the input). A
/// command frame that decodes must re-encode to exactly the input bytes. True when either decoded.
pub fn frame(bytes: &[u8]) -> bool {
    let share = frame::decode(bytes);
    if let Ok(f) = &share {
        let f = f.clone();
        let again = frame::encode(f.src, u64::from(f.step), &f.share)
            .unwrap_or_else(|e| panic!("decoded share frame does not re-encode: {e}"));
        assert!(again.len() <= bytes.len(), "re-encoding grew the frame");
        let back = frame::decode(&again).unwrap_or_else(|e| panic!("re-encoded share frame rejected: {e}"));
        assert_eq!(back, f, "share frame round trip changed the frame");
        let third = frame::encode(back.src, u64::from(back.step), &back.share);
        assert_eq!(third.as_ref(), Ok(&again), "share frame encoding is not a fixed point");
    }
    let commands = frame::decode_commands(bytes);
    if let Ok((src, step, commands)) = &commands {
        let again = frame::encode_commands(*src, u64::from(*step), commands)
            .unwrap_or_else(|e| panic!("decoded command frame does not re-encode: {e}"));
        assert_eq!(again, bytes, "command frame round trip changed the bytes");
    }
    share.is_ok() || commands.is_ok()
}

/// A link profile that parses and validates must be usable: the channel accepts it for a team holding every
/// vehicle it names (exactly the TDMA slot owners when it lists them), and the derived figures are
/// well-formed. True when the profile parsed and validated.
pub fn link_profile(text: &str) -> bool {
    let Ok(p) = LinkProfile::from_toml_str(text) else { return false };
    let named: Vec<VehicleId> = p
        .links
        .iter()
        .flat_map(|l| [l.src, l.dst])
        .chain(p.outages.iter().flat_map(|o| o.src.into_iter().chain(o.dst)))
        .collect();
    let base = match p.tdma.as_ref().and_then(|t| t.order.clone()) {
        Some(order) => order,
        None => (1..=3).filter_map(|i| VehicleId::new(i).ok()).chain(named.iter().copied()).collect(),
    };
    let mut ids: Vec<VehicleId> = Vec::new();
    for v in base {
        if !ids.contains(&v) {
            ids.push(v);
        }
    }
    for a in &ids {
        for b in &ids {
            let l = p.link(*a, *b);
            assert!(l.processing_s.is_finite() && l.processing_s >= 0.0, "link {a} → {b}: {l:?}");
            assert!(l.range_m > 0.0, "link {a} → {b}: {l:?}");
        }
    }
    if let Some(n) = p.payload_limit() {
        assert!(n >= 1, "payload limit 0");
        let a = p.max_airtime().unwrap_or_else(|| panic!("no airtime for the payload limit {n}"));
        assert!(a >= 0.0, "negative airtime {a}");
    }
    // A vehicle named by an override or outage but owning no TDMA slot is a team-dependent error.
    let complete = named.iter().all(|v| ids.contains(v));
    if let (true, Err(e)) = (complete, AcousticChannel::new(p, &ids, 1)) {
        panic!("validated profile rejected by the channel for team {ids:?}: {e}");
    }
    true
}
