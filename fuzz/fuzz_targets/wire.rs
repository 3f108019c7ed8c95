//! The CBOR wire envelope, every message schema: decode, and re-encode what decodes (auv_testbed::fuzzing::wire).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _decoded = auv_testbed::fuzzing::wire(data);
});
