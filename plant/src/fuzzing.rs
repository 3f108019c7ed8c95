//! Fuzzing oracles for this crate's decoders, shared by the cargo-fuzz targets (`fuzz/`) and the stable
//! corpus-replay tests. Each function takes arbitrary input, must never panic on it, and panics only when
//! an oracle (a round trip) fails: that is a bug. Each returns whether the input decoded, so that a replay
//! can tell a corpus whose inputs are all rejected (which would check nothing) from one that is exercised.

use crate::wire::{self, ClockMsg, CommandMsg, MeasurementMsg, Schema, SummaryAckMsg, TeamId, TruthMsg};
use std::fmt::Debug;

/// The team every fuzzed message is decoded against (the seeds use it).
pub fn team() -> TeamId {
    TeamId::new("t1").unwrap_or_else(|e| unreachable!("{e}"))
}

/// Decodes `bytes` as schema `B`; a message that decodes must re-encode to bytes that decode to the same
/// header and body, also with the sender pinned, and re-encoding that must give the same bytes again.
/// True when the bytes decoded.
pub fn wire_schema<B: Schema + PartialEq + Debug>(bytes: &[u8]) -> bool {
    let team = team();
    let Ok((h, b)) = wire::decode::<B>(bytes, &team, None) else { return false };
    let again = wire::encode(h.clone(), &b);
    let (h2, b2) = match wire::decode::<B>(&again, &team, Some(h.src)) {
        Ok(m) => m,
        Err(e) => panic!("schema {}: re-encoded message rejected: {e}", B::SCHEMA),
    };
    assert_eq!((&h2, &b2), (&h, &b), "schema {}: round trip changed the message", B::SCHEMA);
    assert_eq!(wire::encode(h2, &b2), again, "schema {}: encoding is not a fixed point", B::SCHEMA);
    true
}

/// Every schema of [`wire`] on the same bytes (a receiver knows the schema from the key, not the payload);
/// true when one of them decoded.
pub fn wire_plant(bytes: &[u8]) -> bool {
    [
        wire_schema::<MeasurementMsg>(bytes),
        wire_schema::<CommandMsg>(bytes),
        wire_schema::<ClockMsg>(bytes),
        wire_schema::<TruthMsg>(bytes),
        wire_schema::<SummaryAckMsg>(bytes),
    ]
    .contains(&true)
}

/// Runs `check` on every file of the corpus directory `dir` and returns how many there were; panics
/// naming the file whose check failed. A replay must not pass vacuously: it also panics when the directory
/// holds no `seed-*` file (the hand-made valid inputs, `tests/fuzz_corpus.rs`'s `write_seeds`), or when a
/// `seed-*` file does not decode (`check` returns false): a decoder that rejected everything would
/// otherwise pass every replay.
pub fn replay(dir: &std::path::Path, check: impl Fn(&[u8]) -> bool) -> usize {
    let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("corpus {}: {e}", dir.display()));
    let mut files: Vec<_> = entries.filter_map(Result::ok).map(|e| e.path()).filter(|p| p.is_file()).collect();
    files.sort();
    let mut seeds = 0;
    for p in &files {
        let bytes = std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let Ok(decoded) = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| check(&bytes))) else {
            panic!("corpus file {} fails its fuzz oracle (message above)", p.display());
        };
        if p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with("seed-")) {
            seeds += 1;
            assert!(decoded, "seed {} does not decode: a seed is a valid input, so its decoder is broken", p.display());
        }
    }
    assert!(!files.is_empty(), "corpus {} holds no file", dir.display());
    assert!(
        seeds > 0,
        "corpus {} holds no seed-* file (cargo test --test fuzz_corpus -- --ignored write_seeds)",
        dir.display()
    );
    files.len()
}

/// `check` on `bytes` when they are UTF-8 (the text decoders' targets skip anything else: not decoded).
pub fn utf8(bytes: &[u8], check: impl Fn(&str) -> bool) -> bool {
    std::str::from_utf8(bytes).is_ok_and(check)
}
