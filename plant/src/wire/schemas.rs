//! Every message body's schema number, in one table: a body changes its number whenever its shape
//! changes, and a number is never reused (the retired ones are listed so that they are not).

/// [`super::MeasurementMsg`].
pub const MEASUREMENT: u16 = 1;
/// [`super::CommandMsg`].
pub const COMMAND: u16 = 2;
/// The runtime's modem transmission, `TxMsg` of the launcher (`src/runtime/net/messages.rs`).
pub const TX: u16 = 3;
/// [`super::ClockMsg`].
pub const CLOCK: u16 = 4;
/// [`super::TruthMsg`].
pub const TRUTH: u16 = 5;
/// The CAN bridge's `ThrustMsg` (`bridge/src/msg.rs`).
pub const THRUST: u16 = 9;
/// [`super::SummaryAckMsg`].
pub const SUMMARY_ACK: u16 = 10;
/// A unit's end-of-run `SummaryMsg` (`src/runtime/net/messages.rs`): its statistics as one `UnitStats`.
pub const SUMMARY: u16 = 12;
/// The channel's delivery bundle for one receiver, `RxMsg` of the launcher (`src/runtime/net/messages.rs`).
pub const RX: u16 = 13;
/// The channel's per-packet outcomes of a step, `LinkEventsMsg` of the launcher.
pub const LINK_EVENTS: u16 = 14;
/// A unit's answer to the plant's config-agreement query, `ConfigDigestMsg` of the launcher.
pub const CONFIG_DIGEST: u16 = 15;
/// A fault estimate as a unit's controller took it, `FdiMsg` of the launcher.
pub const FDI: u16 = 16;
/// The CAN frames of one bridge period, `CanFramesMsg` of the bridge.
pub const CAN_FRAMES: u16 = 17;
/// Numbers of earlier shapes, never to be used again: 6 (the thrust report before schema 9), 7, 8 and
/// 11 (earlier summary layouts; 11 spelled its statistics out field by field).
pub const RETIRED: [u16; 4] = [6, 7, 8, 11];
/// Every number in use, by name.
pub const IN_USE: [(&str, u16); 13] = [
    ("measurement", MEASUREMENT),
    ("command", COMMAND),
    ("tx", TX),
    ("clock", CLOCK),
    ("truth", TRUTH),
    ("thrust", THRUST),
    ("summary_ack", SUMMARY_ACK),
    ("summary", SUMMARY),
    ("rx", RX),
    ("link_events", LINK_EVENTS),
    ("config_digest", CONFIG_DIGEST),
    ("fdi", FDI),
    ("can_frames", CAN_FRAMES),
];

#[cfg(test)]
mod tests {
    #[test]
    fn schema_numbers_are_unique_and_never_retired_ones() {
        let mut seen = std::collections::BTreeMap::new();
        for (name, n) in super::IN_USE {
            if let Some(other) = seen.insert(n, name) {
                panic!("schema {n} is used by both {other} and {name}");
            }
            assert!(!super::RETIRED.contains(&n), "schema {n} ({name}) was retired");
        }
    }
}
