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

/// Key expressions of the contract: every key is built here, and parsed back here ([`keys::Key::parse`]).
pub mod keys {
    use super::TeamId;
    use crate::ids::VehicleId;

    /// The first segment of every key.
    pub const PREFIX: &str = "auvtb";

    /// Who publishes under a key: the second-level segment after the team.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
    pub enum Role {
        /// The plant server (id 0).
        Plant,
        /// A vehicle's agent (id = vehicle).
        Agent,
        /// The central unit (id 0).
        Central,
        /// A vehicle's CAN bridge (id = vehicle).
        Bridge,
    }

    impl Role {
        /// The key segment.
        pub fn as_str(self) -> &'static str {
            match self {
                Role::Plant => "plant",
                Role::Agent => "agent",
                Role::Central => "central",
                Role::Bridge => "bridge",
            }
        }

        fn parse(s: &str) -> Option<Role> {
            [Role::Plant, Role::Agent, Role::Central, Role::Bridge].into_iter().find(|r| r.as_str() == s)
        }
    }

    impl std::fmt::Display for Role {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str(self.as_str())
        }
    }

    /// One concrete key of the contract, without its team.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
    pub enum Key {
        /// `plant/<id>/measurement`: the noisy measurement of vehicle `id`.
        Measurement(VehicleId),
        /// `plant/0/clock`: the plant's step clock.
        Clock,
        /// `plant/0/truth`: ground-truth poses (for link distances and monitoring).
        Truth,
        /// `plant/0/summary_ack`: the units whose summaries the plant holds (plant → units).
        SummaryAck,
        /// `<role>/<id>/command`: the command for vehicle `id` from an agent or the central unit.
        Command(Role, VehicleId),
        /// `link/<id>/tx`: what vehicle `id`'s modem transmits.
        LinkTx(VehicleId),
        /// `link/<dst>/rx/<src>`: what `dst` received from `src` (reserved for a channel role; nothing
        /// publishes it today: every unit runs its own copy of the seeded link engine on `link/*/tx`).
        LinkRx(VehicleId, VehicleId),
        /// `bridge/<id>/thrust`: achieved thrust reported by a CAN bridge.
        Thrust(VehicleId),
        /// `alive/<role>/<id>`: liveliness token of a role.
        Alive(Role, u16),
        /// `<role>/<id>/summary`: a control unit's end-of-run statistics (unit → plant).
        Summary(Role, u16),
    }

    /// Why a key is not one of the contract's.
    #[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
    #[error("key {key:?} is not one of the team's keys: {why}")]
    pub struct KeyError {
        /// The key.
        pub key: String,
        /// What is wrong with it.
        pub why: &'static str,
    }

    impl Key {
        /// The key expression of this key in `team`.
        pub fn expr(&self, team: &TeamId) -> String {
            match self {
                Key::Measurement(id) => format!("{PREFIX}/{team}/plant/{id}/measurement"),
                Key::Clock => format!("{PREFIX}/{team}/plant/0/clock"),
                Key::Truth => format!("{PREFIX}/{team}/plant/0/truth"),
                Key::SummaryAck => format!("{PREFIX}/{team}/plant/0/summary_ack"),
                Key::Command(role, id) => format!("{PREFIX}/{team}/{role}/{id}/command"),
                Key::LinkTx(id) => format!("{PREFIX}/{team}/link/{id}/tx"),
                Key::LinkRx(dst, src) => format!("{PREFIX}/{team}/link/{dst}/rx/{src}"),
                Key::Thrust(id) => format!("{PREFIX}/{team}/bridge/{id}/thrust"),
                Key::Alive(role, id) => format!("{PREFIX}/{team}/alive/{role}/{id}"),
                Key::Summary(role, id) => format!("{PREFIX}/{team}/{role}/{id}/summary"),
            }
        }

        /// Parses a key of `team` (the inverse of [`Key::expr`]).
        pub fn parse(team: &TeamId, key: &str) -> Result<Key, KeyError> {
            let err = |why| KeyError { key: key.to_string(), why };
            let mut it = key.split('/');
            if it.next() != Some(PREFIX) {
                return Err(err("it does not start with auvtb/"));
            }
            if it.next() != Some(team.as_str()) {
                return Err(err("it belongs to another team"));
            }
            let rest: Vec<&str> = it.collect();
            let vehicle = |s: &str| s.parse::<VehicleId>().map_err(|_| err("its vehicle id is not 1..=65535"));
            let number = |s: &str| s.parse::<u16>().map_err(|_| err("its id is not a number 0..=65535"));
            let role = |s: &str| Role::parse(s).ok_or_else(|| err("its role is not plant, agent, central or bridge"));
            let parsed = match rest[..] {
                ["plant", id, "measurement"] => Key::Measurement(vehicle(id)?),
                ["plant", "0", "clock"] => Key::Clock,
                ["plant", "0", "truth"] => Key::Truth,
                ["plant", "0", "summary_ack"] => Key::SummaryAck,
                ["link", id, "tx"] => Key::LinkTx(vehicle(id)?),
                ["link", dst, "rx", src] => Key::LinkRx(vehicle(dst)?, vehicle(src)?),
                ["bridge", id, "thrust"] => Key::Thrust(vehicle(id)?),
                ["alive", r, id] => Key::Alive(role(r)?, number(id)?),
                [r, id, "command"] => Key::Command(role(r)?, vehicle(id)?),
                [r, id, "summary"] => Key::Summary(role(r)?, number(id)?),
                _ => return Err(err("unknown shape")),
            };
            Ok(parsed)
        }
    }

    /// `auvtb/<team>/plant/<id>/measurement`.
    pub fn measurement(team: &TeamId, id: VehicleId) -> String {
        Key::Measurement(id).expr(team)
    }
    /// `auvtb/<team>/plant/0/clock`.
    pub fn clock(team: &TeamId) -> String {
        Key::Clock.expr(team)
    }
    /// `auvtb/<team>/plant/0/truth`.
    pub fn truth(team: &TeamId) -> String {
        Key::Truth.expr(team)
    }
    /// Everything the plant publishes: measurements, clock, truth, summary acknowledgements.
    pub fn plant_any(team: &TeamId) -> String {
        format!("{PREFIX}/{team}/plant/**")
    }
    /// `auvtb/<team>/<role>/<id>/command`.
    pub fn command(team: &TeamId, role: Role, id: VehicleId) -> String {
        Key::Command(role, id).expr(team)
    }
    /// Every command for vehicle `id`, whoever sends it.
    pub fn command_any(team: &TeamId, id: VehicleId) -> String {
        format!("{PREFIX}/{team}/*/{id}/command")
    }
    /// Every command of the team.
    pub fn commands(team: &TeamId) -> String {
        format!("{PREFIX}/{team}/*/*/command")
    }
    /// `auvtb/<team>/link/<id>/tx`.
    pub fn link_tx(team: &TeamId, id: VehicleId) -> String {
        Key::LinkTx(id).expr(team)
    }
    /// Every modem transmission of the team.
    pub fn link_tx_any(team: &TeamId) -> String {
        format!("{PREFIX}/{team}/link/*/tx")
    }
    /// `auvtb/<team>/link/<dst>/rx/<src>` (reserved, see [`Key::LinkRx`]).
    pub fn link_rx(team: &TeamId, dst: VehicleId, src: VehicleId) -> String {
        Key::LinkRx(dst, src).expr(team)
    }
    /// `auvtb/<team>/bridge/<id>/thrust`.
    pub fn thrust(team: &TeamId, id: VehicleId) -> String {
        Key::Thrust(id).expr(team)
    }
    /// Every bridge's thrust reports.
    pub fn thrust_any(team: &TeamId) -> String {
        format!("{PREFIX}/{team}/bridge/*/thrust")
    }
    /// `auvtb/<team>/alive/<role>/<id>`.
    pub fn alive(team: &TeamId, role: Role, id: u16) -> String {
        Key::Alive(role, id).expr(team)
    }
    /// Every liveliness token of the team.
    pub fn alive_any(team: &TeamId) -> String {
        format!("{PREFIX}/{team}/alive/**")
    }
    /// `auvtb/<team>/<role>/<id>/summary`.
    pub fn summary(team: &TeamId, role: Role, id: u16) -> String {
        Key::Summary(role, id).expr(team)
    }
    /// Every unit's summary.
    pub fn summary_any(team: &TeamId) -> String {
        format!("{PREFIX}/{team}/*/*/summary")
    }
    /// `auvtb/<team>/plant/0/summary_ack`.
    pub fn summary_ack(team: &TeamId) -> String {
        Key::SummaryAck.expr(team)
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        #[test]
        fn every_key_parses_back_to_itself() {
            let team = TeamId::new("t1").unwrap();
            let v = |i| VehicleId::new(i).unwrap();
            let all = [
                Key::Measurement(v(3)),
                Key::Clock,
                Key::Truth,
                Key::SummaryAck,
                Key::Command(Role::Agent, v(2)),
                Key::Command(Role::Central, v(5)),
                Key::LinkTx(v(1)),
                Key::LinkRx(v(1), v(4)),
                Key::Thrust(v(2)),
                Key::Alive(Role::Plant, 0),
                Key::Alive(Role::Bridge, 7),
                Key::Summary(Role::Central, 0),
                Key::Summary(Role::Agent, 4),
            ];
            for k in all {
                let e = k.expr(&team);
                assert_eq!(Key::parse(&team, &e), Ok(k), "{e}");
            }
            assert_eq!(Key::Command(Role::Agent, v(2)).expr(&team), "auvtb/t1/agent/2/command");
        }

        #[test]
        fn foreign_and_malformed_keys_are_refused() {
            let team = TeamId::new("t1").unwrap();
            for bad in [
                "auvtb/t2/plant/0/clock",
                "other/t1/plant/0/clock",
                "auvtb/t1/plant/0/measurement",
                "auvtb/t1/agent/x/command",
                "auvtb/t1/pilot/1/command",
                "auvtb/t1/link/1/rx",
                "auvtb/t1",
            ] {
                assert!(Key::parse(&team, bad).is_err(), "{bad}");
            }
        }
    }
}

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

/// Every message body's schema number, in one table: a body changes its number whenever its shape
/// changes, and a number is never reused (the retired ones are listed so that they are not).
pub mod schemas {
    /// [`super::MeasurementMsg`].
    pub const MEASUREMENT: u16 = 1;
    /// [`super::CommandMsg`].
    pub const COMMAND: u16 = 2;
    /// The runtime's modem transmission, `TxMsg` of the launcher (`src/net/messages.rs`).
    pub const TX: u16 = 3;
    /// [`super::ClockMsg`].
    pub const CLOCK: u16 = 4;
    /// [`super::TruthMsg`].
    pub const TRUTH: u16 = 5;
    /// The CAN bridge's `ThrustMsg` (`bridge/src/msg.rs`).
    pub const THRUST: u16 = 9;
    /// [`super::SummaryAckMsg`].
    pub const SUMMARY_ACK: u16 = 10;
    /// A unit's end-of-run `SummaryMsg` (`src/net/messages.rs`): its statistics as one `UnitStats`.
    pub const SUMMARY: u16 = 12;
    /// Numbers of earlier shapes, never to be used again: 6 (the thrust report before schema 9), 7, 8 and
    /// 11 (earlier summary layouts; 11 spelled its statistics out field by field).
    pub const RETIRED: [u16; 4] = [6, 7, 8, 11];
    /// Every number in use, by name.
    pub const IN_USE: [(&str, u16); 8] = [
        ("measurement", MEASUREMENT),
        ("command", COMMAND),
        ("tx", TX),
        ("clock", CLOCK),
        ("truth", TRUTH),
        ("thrust", THRUST),
        ("summary_ack", SUMMARY_ACK),
        ("summary", SUMMARY),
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
}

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
        assert_eq!(keys::link_rx(&t, VehicleId::new(2).unwrap(), VehicleId::new(3).unwrap()), "auvtb/t1/link/2/rx/3");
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
