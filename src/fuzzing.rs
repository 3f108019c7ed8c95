//! Fuzzing oracles for the decoders of this crate and of every schema on the wire, shared by the
//! cargo-fuzz targets (`fuzz/`) and the stable corpus-replay tests. Each function takes arbitrary input,
//! must never panic on it, and panics only when an oracle fails: that is a bug. Each returns whether the
//! input decoded (see [`auv_plant::fuzzing::replay`]).

use crate::config::Scenario;
use crate::runtime::net::digest::ConfigDigestMsg;
use crate::runtime::net::messages::{FdiMsg, LinkEventsMsg, RxMsg, SummaryMsg, TxMsg};
use auv_bridge::msg::{CanFramesMsg, ThrustMsg};
use auv_plant::fuzzing::{wire_plant, wire_schema};

/// Every message schema of the runtime (plant, bridge, channel, units) on the same bytes: whatever decodes
/// round-trips (see [`wire_schema`]); true when one of them decoded.
pub fn wire(bytes: &[u8]) -> bool {
    [
        wire_plant(bytes),
        wire_schema::<ThrustMsg>(bytes),
        wire_schema::<CanFramesMsg>(bytes),
        wire_schema::<TxMsg>(bytes),
        wire_schema::<RxMsg>(bytes),
        wire_schema::<LinkEventsMsg>(bytes),
        wire_schema::<FdiMsg>(bytes),
        wire_schema::<SummaryMsg>(bytes),
        wire_schema::<ConfigDigestMsg>(bytes),
    ]
    .contains(&true)
}

/// A scenario file: parsing, and for one that parses, validation and derivation of the run's inputs
/// ([`Scenario::resolve`]). A link profile named by file path is not opened (the fuzzer must not read
/// arbitrary files); the built-in names are resolved. True when the file parsed.
pub fn scenario(text: &str) -> bool {
    let Ok(s) = Scenario::parse(text) else { return false };
    if !crate::links::BUILT_IN.iter().any(|(n, _)| *n == s.links.profile) {
        return true;
    }
    if let Ok(r) = s.resolve(None) {
        assert_eq!(r.ids.len(), r.initial.len(), "one initial state per vehicle");
        assert!(r.steps >= 2, "a resolved run has at least two steps");
    }
    true
}
