//! Fuzzing oracles for the decoders of this crate and of every schema on the wire, shared by the
//! cargo-fuzz targets (`fuzz/`) and the stable corpus-replay tests. Each function takes arbitrary input,
//! must never panic on it, and panics only when an oracle fails: that is a bug.

use crate::config::Scenario;
use crate::net::messages::{SummaryMsg, TxMsg};
use auv_plant::fuzzing::{wire_plant, wire_schema};

/// Every message schema of the runtime (plant, bridge, units) on the same bytes: whatever decodes
/// round-trips (see [`wire_schema`]).
pub fn wire(bytes: &[u8]) {
    wire_plant(bytes);
    wire_schema::<auv_bridge::msg::ThrustMsg>(bytes);
    wire_schema::<TxMsg>(bytes);
    wire_schema::<SummaryMsg>(bytes);
}

/// A scenario file: parsing, and for one that parses, validation and derivation of the run's inputs
/// ([`Scenario::resolve`]). A link profile named by file path is not opened (the fuzzer must not read
/// arbitrary files); the built-in names are resolved.
pub fn scenario(text: &str) {
    let Ok(s) = Scenario::parse(text) else { return };
    if !crate::links::BUILT_IN.iter().any(|(n, _)| *n == s.links.profile) {
        return;
    }
    if let Ok(r) = s.resolve(None) {
        assert_eq!(r.ids.len(), r.initial.len(), "one initial state per vehicle");
        assert!(r.steps >= 2, "a resolved run has at least two steps");
    }
}
