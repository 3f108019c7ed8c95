//! candump log lines: parse, re-format and re-parse (auv_bridge::fuzzing::candump).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _decoded = auv_plant::fuzzing::utf8(data, auv_bridge::fuzzing::candump);
});
