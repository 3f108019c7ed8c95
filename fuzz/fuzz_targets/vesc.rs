//! The VESC CAN codec on an arbitrary frame built from the bytes (auv_bridge::fuzzing::vesc).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _decoded = auv_bridge::fuzzing::vesc(data);
});
