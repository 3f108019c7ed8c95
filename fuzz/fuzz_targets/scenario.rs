//! Scenario TOML: parse and resolve (auv_testbed::fuzzing::scenario).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _decoded = auv_plant::fuzzing::utf8(data, auv_testbed::fuzzing::scenario);
});
