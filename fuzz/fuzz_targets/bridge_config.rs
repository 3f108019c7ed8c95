//! The bridge config TOML: parse, validate, build the allocation (auv_bridge::fuzzing::bridge_config).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _decoded = auv_plant::fuzzing::utf8(data, auv_bridge::fuzzing::bridge_config);
});
