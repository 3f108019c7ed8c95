//! Replays the committed fuzz corpora (`fuzz/corpus/<target>/`) through the fuzz targets' oracles, so a
//! stable `cargo test` exercises them without nightly or cargo-fuzz.

use auv_agents::fuzzing;
use auv_plant::fuzzing::{replay, utf8};
use std::path::PathBuf;

fn corpus(target: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fuzz/corpus").join(target)
}

#[test]
fn frame_corpus() {
    replay(&corpus("frame"), fuzzing::frame);
}

#[test]
fn link_profile_corpus() {
    replay(&corpus("link_profile"), |b| utf8(b, fuzzing::link_profile));
}
