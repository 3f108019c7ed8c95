//! The wire contract between roles (ARCHITECTURE §3): key expressions, the versioned CBOR message header
//! and strict decoding.
//!
//! Keys are `auvtb/<team>/<role>/<id>/<stream>`; `team` and vehicle ids are validated newtypes, so no
//! string from a config or a message can form a wildcard or a malformed key. Payloads are CBOR maps with
//! short keys (they matter on a 64-byte modem):
//!
//! ```text
//! { "h": { "v": schema, "team": "t1", "src": 3, "seq": 17, "k": 42, "t": 8.4 }, "b": <body> }
//! ```
//!
//! Decoding is strict: an unknown schema, a different team or source than expected, a non-finite number or
//! a vector of the wrong size rejects the message with a [`DecodeError`]; it never panics.

use crate::ids::VehicleId;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Deserializer, Serialize};
use std::fmt;

/// Identifier of a team: 1–32 characters of `[a-z0-9_-]`, so it can never break a key expression.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize)]
#[serde(transparent)]
pub struct TeamId(String);

/// Why a team id was rejected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("team id {0:?} is invalid: use 1 to 32 characters of a-z, 0-9, '_' or '-'")]
pub struct InvalidTeamId(pub String);

impl TeamId {
    /// Validates `s`.
    pub fn new(s: &str) -> Result<Self, InvalidTeamId> {
        let ok = !s.is_empty()
            && s.len() <= 32
            && s.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_' || b == b'-');
        if ok { Ok(Self(s.to_string())) } else { Err(InvalidTeamId(s.to_string())) }
    }

    /// The id as text.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for TeamId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl<'de> Deserialize<'de> for TeamId {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        Self::new(&s).map_err(serde::de::Error::custom)
    }
}

pub mod keys;

/// Message header, first in every payload.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Header {
    /// Schema number of the body (see [`Schema`]).
    pub v: u16,
    /// Team.
    pub team: TeamId,
    /// Sender (0 = plant or central unit).
    pub src: u16,
    /// Per-sender sequence number.
    pub seq: u64,
    /// Simulation step k.
    pub k: u64,
    /// Simulation time k·T_s [s].
    pub t: f64,
}

pub mod schemas;

/// A body type with its schema number and its own checks.
pub trait Schema: Serialize + DeserializeOwned {
    /// Schema number in the header.
    const SCHEMA: u16;
    /// Checks sizes and finiteness after decoding.
    fn check(&self) -> Result<(), DecodeError>;
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Envelope<B> {
    h: Header,
    b: B,
}

/// Why a message was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// Not CBOR of the expected shape.
    #[error("malformed message: {0}")]
    Malformed(String),
    /// The header's schema is not the expected one.
    #[error("unexpected schema {got} (expected {expected})")]
    Schema {
        /// Found.
        got: u16,
        /// Expected.
        expected: u16,
    },
    /// From another team.
    #[error("message of team {got:?}, expected {expected:?}")]
    Team {
        /// Found.
        got: String,
        /// Expected.
        expected: String,
    },
    /// From another sender than the key says.
    #[error("message claims source {got}, expected {expected}")]
    Source {
        /// Found.
        got: u16,
        /// Expected.
        expected: u16,
    },
    /// A NaN or infinity.
    #[error("non-finite number in {0}")]
    NonFinite(&'static str),
    /// A vector of the wrong length.
    #[error("{field} has {got} entries, expected {expected}")]
    Size {
        /// Field.
        field: &'static str,
        /// Found.
        got: usize,
        /// Expected.
        expected: usize,
    },
    /// A value out of its range.
    #[error("{0}")]
    Range(String),
}

/// Checks that every number is finite.
pub fn check_finite(field: &'static str, v: &[f64]) -> Result<(), DecodeError> {
    if v.iter().all(|x| x.is_finite()) { Ok(()) } else { Err(DecodeError::NonFinite(field)) }
}

/// Encodes `body` with `header` (whose schema is set from the body type).
pub fn encode<B: Schema>(mut header: Header, body: &B) -> Vec<u8> {
    header.v = B::SCHEMA;
    // Serialising plain data into a Vec cannot fail except on allocation failure.
    cbor4ii::serde::to_vec(Vec::new(), &Envelope { h: header, b: body }).unwrap_or_default()
}

/// Decodes and validates a message expected from `team` and, if given, sender `src`.
pub fn decode<B: Schema>(bytes: &[u8], team: &TeamId, src: Option<u16>) -> Result<(Header, B), DecodeError> {
    // Header first, so a message of another schema or team is reported as such, not as a shape mismatch.
    let probe: Envelope<serde::de::IgnoredAny> =
        cbor4ii::serde::from_slice(bytes).map_err(|e| DecodeError::Malformed(e.to_string()))?;
    check_header::<B>(&probe.h, team, src)?;
    let env: Envelope<B> = cbor4ii::serde::from_slice(bytes).map_err(|e| DecodeError::Malformed(e.to_string()))?;
    env.b.check()?;
    Ok((env.h, env.b))
}

/// The header of any message, whatever its body: for tools that handle every schema alike (the
/// recorder). The time must be finite; nothing else is checked.
pub fn peek_header(bytes: &[u8]) -> Result<Header, DecodeError> {
    let probe: Envelope<serde::de::IgnoredAny> =
        cbor4ii::serde::from_slice(bytes).map_err(|e| DecodeError::Malformed(e.to_string()))?;
    if !probe.h.t.is_finite() {
        return Err(DecodeError::NonFinite("header.t"));
    }
    Ok(probe.h)
}

fn check_header<B: Schema>(h: &Header, team: &TeamId, src: Option<u16>) -> Result<(), DecodeError> {
    if h.v != B::SCHEMA {
        return Err(DecodeError::Schema { got: h.v, expected: B::SCHEMA });
    }
    if &h.team != team {
        return Err(DecodeError::Team { got: h.team.0.clone(), expected: team.0.clone() });
    }
    if let Some(s) = src
        && h.src != s
    {
        return Err(DecodeError::Source { got: h.src, expected: s });
    }
    if !h.t.is_finite() {
        return Err(DecodeError::NonFinite("header.t"));
    }
    Ok(())
}

/// A vehicle's measured state (plant → agent), schema 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasurementMsg {
    /// [p_x, p_y, p_ψ, v_u, v_v, v_r].
    pub x: Vec<f64>,
}

impl Schema for MeasurementMsg {
    const SCHEMA: u16 = schemas::MEASUREMENT;
    fn check(&self) -> Result<(), DecodeError> {
        size("x", &self.x, 6)?;
        check_finite("x", &self.x)
    }
}

/// A command τ for one vehicle (agent or central → plant), schema 2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandMsg {
    /// Vehicle commanded.
    pub id: u16,
    /// [τ_u, τ_v, τ_r].
    pub tau: Vec<f64>,
}

impl Schema for CommandMsg {
    const SCHEMA: u16 = schemas::COMMAND;
    fn check(&self) -> Result<(), DecodeError> {
        VehicleId::new(i64::from(self.id)).map_err(|e| DecodeError::Range(e.to_string()))?;
        size("tau", &self.tau, 3)?;
        check_finite("tau", &self.tau)
    }
}

/// The plant's clock tick (plant → all), schema 4: step k is ready to be decided.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClockMsg {
    /// Whether this is the last step (roles may shut down after it).
    pub last: bool,
}

impl Schema for ClockMsg {
    const SCHEMA: u16 = schemas::CLOCK;
    fn check(&self) -> Result<(), DecodeError> {
        Ok(())
    }
}

/// Ground-truth poses of the team (plant → link emulation), schema 5.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthMsg {
    /// Vehicle ids, in team order.
    pub ids: Vec<u16>,
    /// Flattened [p_x, p_y] per vehicle.
    pub xy: Vec<f64>,
}

impl Schema for TruthMsg {
    const SCHEMA: u16 = schemas::TRUTH;
    fn check(&self) -> Result<(), DecodeError> {
        size("xy", &self.xy, 2 * self.ids.len())?;
        check_finite("xy", &self.xy)
    }
}

/// The plant's acknowledgement of end-of-run summaries (plant → units), schema 10: every unit whose summary
/// the plant holds, as `"<role>/<id>"` (e.g. `"agent/3"`, `"central/0"`). A unit repeats its summary until it
/// sees itself here, so a summary is never lost to a session closed before its data left.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SummaryAckMsg {
    /// Units whose summary arrived.
    pub units: Vec<String>,
}

impl SummaryAckMsg {
    /// The label of a unit in [`SummaryAckMsg::units`].
    pub fn label(role: keys::Role, id: u16) -> String {
        format!("{role}/{id}")
    }
}

impl Schema for SummaryAckMsg {
    const SCHEMA: u16 = schemas::SUMMARY_ACK;
    fn check(&self) -> Result<(), DecodeError> {
        if self.units.len() > 65_536 {
            return Err(DecodeError::Size { field: "units", got: self.units.len(), expected: 65_536 });
        }
        match self.units.iter().find(|u| u.len() > 64) {
            Some(u) => Err(DecodeError::Range(format!("units: label of {} bytes (at most 64)", u.len()))),
            None => Ok(()),
        }
    }
}

fn size(field: &'static str, v: &[f64], expected: usize) -> Result<(), DecodeError> {
    if v.len() == expected { Ok(()) } else { Err(DecodeError::Size { field, got: v.len(), expected }) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn header(team: &str, src: u16) -> Header {
        Header { v: 0, team: TeamId::new(team).unwrap(), src, seq: 3, k: 42, t: 8.4 }
    }

    #[test]
    fn team_ids_cannot_break_keys() {
        for bad in ["", "a/b", "*", "**", "a$b", "A", "x?", &"a".repeat(33)] {
            assert!(TeamId::new(bad).is_err(), "{bad}");
        }
        let t = TeamId::new("t1").unwrap();
        assert_eq!(keys::measurement(&t, VehicleId::new(3).unwrap()), "auvtb/t1/plant/3/measurement");
        assert_eq!(keys::link_rx(&t, VehicleId::new(2).unwrap()), "auvtb/t1/link/2/rx");
    }

    #[test]
    fn fixed_bytes_of_a_command() {
        let t = TeamId::new("t1").unwrap();
        let bytes = encode(header("t1", 2), &CommandMsg { id: 2, tau: vec![170.0, 0.0, -1.5] });
        let (h, c): (Header, CommandMsg) = decode(&bytes, &t, Some(2)).unwrap();
        assert_eq!(h.v, 2);
        assert_eq!(c.tau, vec![170.0, 0.0, -1.5]);
        // RFC 8949 by hand: a2 (map 2) 61 'h' a6 (map 6) 61 'v' 02 | 64 'team' 62 't1' | 63 'src' 02 |
        // 63 'seq' 03 | 61 'k' 18 2a | 61 't' fb 8.4 | 61 'b' a2 62 'id' 02 63 'tau' 83 fb 170.0 fb 0.0 fb −1.5
        let want = "a26168a6617602647465616d62743163737263026373657103616b182a6174fb4020cccccccccccd6162\
                    a2626964026374617583fb4065400000000000fb0000000000000000fbbff8000000000000";
        let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(hex, want.replace(' ', ""));
        assert_eq!(bytes.len(), 79);
    }

    #[test]
    fn peek_header_reads_any_schema_and_refuses_what_is_not_a_message() {
        let bytes = encode(header("t1", 2), &CommandMsg { id: 2, tau: vec![170.0, 0.0, -1.5] });
        let h = peek_header(&bytes).unwrap();
        assert_eq!((h.v, h.src, h.seq, h.k, h.t), (2, 2, 3, 42, 8.4));
        let clock = encode(header("t9", 0), &ClockMsg { last: true });
        assert_eq!(peek_header(&clock).unwrap().v, schemas::CLOCK);
        assert!(matches!(peek_header(b"\xa0"), Err(DecodeError::Malformed(_))));
        assert!(matches!(peek_header(&bytes[..10]), Err(DecodeError::Malformed(_))));
        let mut nan = header("t1", 2);
        nan.t = f64::NAN;
        let bytes = encode(nan, &ClockMsg { last: false });
        assert_eq!(peek_header(&bytes), Err(DecodeError::NonFinite("header.t")));
    }

    #[test]
    fn strict_decoding_rejects() {
        let t = TeamId::new("t1").unwrap();
        let ok = encode(header("t1", 2), &CommandMsg { id: 2, tau: vec![1.0, 2.0, 3.0] });
        assert!(matches!(decode::<MeasurementMsg>(&ok, &t, Some(2)), Err(DecodeError::Schema { .. })));
        assert!(matches!(decode::<CommandMsg>(&ok, &TeamId::new("t2").unwrap(), None), Err(DecodeError::Team { .. })));
        assert!(matches!(decode::<CommandMsg>(&ok, &t, Some(3)), Err(DecodeError::Source { .. })));
        let nan = encode(header("t1", 2), &CommandMsg { id: 2, tau: vec![f64::NAN, 2.0, 3.0] });
        assert!(matches!(decode::<CommandMsg>(&nan, &t, None), Err(DecodeError::NonFinite(_))));
        let short = encode(header("t1", 2), &CommandMsg { id: 2, tau: vec![1.0] });
        assert!(matches!(decode::<CommandMsg>(&short, &t, None), Err(DecodeError::Size { .. })));
        let zero = encode(header("t1", 2), &CommandMsg { id: 0, tau: vec![1.0, 2.0, 3.0] });
        assert!(matches!(decode::<CommandMsg>(&zero, &t, None), Err(DecodeError::Range(_))));
        assert!(matches!(decode::<CommandMsg>(&ok[..ok.len() - 3], &t, None), Err(DecodeError::Malformed(_))));
    }

    #[test]
    fn team_id_text_display_and_strict_deserialisation() {
        let t = TeamId::new("team_7-a").unwrap();
        assert_eq!(t.as_str(), "team_7-a");
        assert_eq!(t.to_string(), "team_7-a");
        assert!(TeamId::new(&"a".repeat(32)).is_ok());
        // CBOR text "t1" is 62 74 31; "A" (61 41) is not a valid team id and must not deserialise.
        let ok: TeamId = cbor4ii::serde::from_slice(&[0x62, 0x74, 0x31]).unwrap();
        assert_eq!(ok, TeamId::new("t1").unwrap());
        assert!(cbor4ii::serde::from_slice::<TeamId>(&[0x61, 0x41]).is_err());
    }

    #[test]
    fn header_time_must_be_finite() {
        let t = TeamId::new("t1").unwrap();
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let h = Header { v: 0, team: t.clone(), src: 1, seq: 0, k: 0, t: bad };
            let bytes = encode(h, &ClockMsg { last: false });
            assert_eq!(decode::<ClockMsg>(&bytes, &t, Some(1)), Err(DecodeError::NonFinite("header.t")));
        }
        let bytes = encode(header("t1", 1), &ClockMsg { last: true });
        let (h, c) = decode::<ClockMsg>(&bytes, &t, Some(1)).unwrap();
        assert_eq!((h.v, h.src, h.t, c.last), (schemas::CLOCK, 1, 8.4, true));
        // src None accepts any sender; Some(s) only s.
        assert!(decode::<ClockMsg>(&bytes, &t, None).is_ok());
        assert_eq!(decode::<ClockMsg>(&bytes, &t, Some(2)), Err(DecodeError::Source { got: 1, expected: 2 }));
        let other = TeamId::new("t2").unwrap();
        assert_eq!(
            decode::<ClockMsg>(&bytes, &other, None),
            Err(DecodeError::Team { got: "t1".into(), expected: "t2".into() })
        );
    }

    #[test]
    fn truth_needs_two_coordinates_per_vehicle() {
        let t = TeamId::new("t1").unwrap();
        let msg = |ids: Vec<u16>, xy: Vec<f64>| encode(header("t1", 0), &TruthMsg { ids, xy });
        let (_, ok) = decode::<TruthMsg>(&msg(vec![1, 2, 3], vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]), &t, None).unwrap();
        assert_eq!(ok.xy.len(), 6);
        assert!(decode::<TruthMsg>(&msg(vec![], vec![]), &t, None).is_ok());
        assert_eq!(
            decode::<TruthMsg>(&msg(vec![1, 2, 3], vec![0.0; 5]), &t, None),
            Err(DecodeError::Size { field: "xy", got: 5, expected: 6 })
        );
        assert_eq!(
            decode::<TruthMsg>(&msg(vec![1], vec![0.0; 1]), &t, None),
            Err(DecodeError::Size { field: "xy", got: 1, expected: 2 })
        );
        assert_eq!(
            decode::<TruthMsg>(&msg(vec![1], vec![0.0, f64::INFINITY]), &t, None),
            Err(DecodeError::NonFinite("xy"))
        );
        // The measurement: six finite numbers.
        let m = |x: Vec<f64>| encode(header("t1", 0), &MeasurementMsg { x });
        assert!(decode::<MeasurementMsg>(&m(vec![0.5; 6]), &t, None).is_ok());
        assert_eq!(
            decode::<MeasurementMsg>(&m(vec![0.5; 7]), &t, None),
            Err(DecodeError::Size { field: "x", got: 7, expected: 6 })
        );
        assert_eq!(decode::<MeasurementMsg>(&m(vec![f64::NAN; 6]), &t, None), Err(DecodeError::NonFinite("x")));
        assert_eq!(check_finite("f", &[1.0, -2.0, 0.0]), Ok(()));
        assert_eq!(check_finite("f", &[1.0, f64::NAN]), Err(DecodeError::NonFinite("f")));
    }

    #[test]
    fn summary_acks_are_bounded() {
        assert_eq!(SummaryAckMsg::label(keys::Role::Agent, 3), "agent/3");
        assert_eq!(SummaryAckMsg::label(keys::Role::Central, 0), "central/0");
        let ack = |units: Vec<String>| SummaryAckMsg { units }.check();
        assert_eq!(ack(vec!["agent/1".into()]), Ok(()));
        assert_eq!(ack(vec![]), Ok(()));
        assert_eq!(ack(vec![String::new(); 65_536]), Ok(()));
        assert_eq!(
            ack(vec![String::new(); 65_537]),
            Err(DecodeError::Size { field: "units", got: 65_537, expected: 65_536 })
        );
        assert_eq!(ack(vec!["a".repeat(64)]), Ok(()));
        assert_eq!(
            ack(vec!["a".into(), "a".repeat(65)]),
            Err(DecodeError::Range("units: label of 65 bytes (at most 64)".into()))
        );
        // Through the wire too.
        let t = TeamId::new("t1").unwrap();
        let bytes = encode(header("t1", 0), &SummaryAckMsg { units: vec!["agent/2".into()] });
        let (h, m) = decode::<SummaryAckMsg>(&bytes, &t, Some(0)).unwrap();
        assert_eq!((h.v, m.units), (schemas::SUMMARY_ACK, vec!["agent/2".to_string()]));
    }

    proptest! {
        #[test]
        fn round_trip(x in proptest::collection::vec(-1e6f64..1e6, 6), seq in any::<u64>(), k in any::<u64>()) {
            let t = TeamId::new("team-7").unwrap();
            let h = Header { v: 0, team: t.clone(), src: 0, seq, k, t: 1.5 };
            let bytes = encode(h.clone(), &MeasurementMsg { x: x.clone() });
            let (h2, m): (Header, MeasurementMsg) = decode(&bytes, &t, Some(0)).unwrap();
            prop_assert_eq!(m.x, x);
            prop_assert_eq!(h2.seq, seq);
            prop_assert_eq!(h2.k, k);
        }

        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
            let t = TeamId::new("t1").unwrap();
            let _ = decode::<MeasurementMsg>(&bytes, &t, None);
            let _ = decode::<CommandMsg>(&bytes, &t, None);
            let _ = decode::<TruthMsg>(&bytes, &t, None);
        }

        #[test]
        fn mutated_messages_never_panic(pos in 0usize..80, val in any::<u8>()) {
            let t = TeamId::new("t1").unwrap();
            let mut bytes = encode(Header { v: 0, team: t.clone(), src: 2, seq: 1, k: 1, t: 0.2 }, &CommandMsg { id: 2, tau: vec![1.0, 2.0, 3.0] });
            let p = pos % bytes.len();
            bytes[p] = val;
            let _ = decode::<CommandMsg>(&bytes, &t, None);
        }
    }
}
