//! Link profile TOML: parse, validate, build a channel (auv_agents::fuzzing::link_profile).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _decoded = auv_plant::fuzzing::utf8(data, auv_agents::fuzzing::link_profile);
});
