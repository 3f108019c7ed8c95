//! Acoustic share and command frames: decode, and re-encode what decodes (auv_agents::fuzzing::frame).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _decoded = auv_agents::fuzzing::frame(data);
});
