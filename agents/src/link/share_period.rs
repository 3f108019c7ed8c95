//! A profile's or scenario's share period: seconds, or `"slot"` (once per own TDMA slot), with the TOML
//! reading that names what it expects.

use serde::{Deserialize, Serialize};

/// How often a vehicle offers its share to its modem: every `Seconds(p)`, or `Slot`: once in each of its TDMA
/// slots, at the last step before the slot begins, so the share on air is at most one sampling time old
/// whatever the cycle. In TOML: a number, or the word `"slot"`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SharePeriod {
    /// A period [s].
    Seconds(f64),
    /// Once per own TDMA slot.
    Slot,
}

impl std::fmt::Display for SharePeriod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Seconds(p) => write!(f, "{p} s"),
            Self::Slot => f.write_str("\"slot\""),
        }
    }
}

impl Serialize for SharePeriod {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Self::Seconds(p) => s.serialize_f64(*p),
            Self::Slot => s.serialize_str("slot"),
        }
    }
}

impl<'de> Deserialize<'de> for SharePeriod {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = SharePeriod;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a share period in seconds or \"slot\" (once per own TDMA slot)")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<SharePeriod, E> {
                Ok(SharePeriod::Seconds(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<SharePeriod, E> {
                Ok(SharePeriod::Seconds(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<SharePeriod, E> {
                Ok(SharePeriod::Seconds(v as f64))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<SharePeriod, E> {
                match v {
                    "slot" => Ok(SharePeriod::Slot),
                    _ => Err(E::invalid_value(serde::de::Unexpected::Str(v), &self)),
                }
            }
        }
        d.deserialize_any(V)
    }
}
