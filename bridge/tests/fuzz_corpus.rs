//! Replays the committed fuzz corpora (`fuzz/corpus/<target>/`) through the fuzz targets' oracles, so a
//! stable `cargo test` exercises them without nightly or cargo-fuzz.

use auv_bridge::fuzzing;
use auv_plant::fuzzing::{replay, utf8};
use std::path::PathBuf;

fn corpus(target: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fuzz/corpus").join(target)
}

#[test]
fn vesc_corpus() {
    replay(&corpus("vesc"), fuzzing::vesc);
}

#[test]
fn candump_corpus() {
    replay(&corpus("candump"), |b| utf8(b, fuzzing::candump));
}

#[test]
fn bridge_config_corpus() {
    replay(&corpus("bridge_config"), |b| utf8(b, fuzzing::bridge_config));
}
