//! The EvoLogics S2C modem's output as the driver parses it: split-invariance and the re-encoding fixed
//! point (auv_modem::evologics::fuzzing::at_reply).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _decoded = auv_modem::evologics::fuzzing::at_reply(data);
});
