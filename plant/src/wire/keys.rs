//! Key expressions of the contract: every key is built here, and parsed back here ([`Key::parse`]).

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
    /// The acoustic channel (id 0): the only unit besides the plant that reads ground truth.
    Channel,
}

impl Role {
    /// The key segment.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Agent => "agent",
            Role::Central => "central",
            Role::Bridge => "bridge",
            Role::Channel => "channel",
        }
    }

    fn parse(s: &str) -> Option<Role> {
        [Role::Plant, Role::Agent, Role::Central, Role::Bridge, Role::Channel].into_iter().find(|r| r.as_str() == s)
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
    /// `link/<dst>/rx`: what reached vehicle `dst` by step k, one bundle per step (channel → agent).
    LinkRx(VehicleId),
    /// `link/0/events`: the channel's per-packet outcomes of step k (deliveries with delay, drops with
    /// reason), for recordings and monitors.
    LinkEvents,
    /// `bridge/<id>/thrust`: achieved thrust reported by a CAN bridge.
    Thrust(VehicleId),
    /// `bridge/<id>/can`: the CAN frames a bridge sent and received in one bridge period (HIL recordings).
    Can(VehicleId),
    /// `alive/<role>/<id>`: liveliness token of a role.
    Alive(Role, u16),
    /// `<role>/<id>/summary`: a control unit's end-of-run statistics (unit → plant).
    Summary(Role, u16),
    /// `<role>/<id>/fdi`: a fault estimate as the unit's controller took it (online redesign), one message
    /// per estimate, for recordings and monitors; the end-of-run summary holds them all too.
    Fdi(Role, u16),
    /// `<role>/<id>/config`: a unit's queryable answering with the digest of its resolved scenario
    /// (config agreement: the plant asks before the first step).
    Config(Role, u16),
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
            Key::LinkRx(dst) => format!("{PREFIX}/{team}/link/{dst}/rx"),
            Key::LinkEvents => format!("{PREFIX}/{team}/link/0/events"),
            Key::Thrust(id) => format!("{PREFIX}/{team}/bridge/{id}/thrust"),
            Key::Can(id) => format!("{PREFIX}/{team}/bridge/{id}/can"),
            Key::Alive(role, id) => format!("{PREFIX}/{team}/alive/{role}/{id}"),
            Key::Summary(role, id) => format!("{PREFIX}/{team}/{role}/{id}/summary"),
            Key::Config(role, id) => format!("{PREFIX}/{team}/{role}/{id}/config"),
            Key::Fdi(role, id) => format!("{PREFIX}/{team}/{role}/{id}/fdi"),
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
        let role =
            |s: &str| Role::parse(s).ok_or_else(|| err("its role is not plant, agent, central, bridge or channel"));
        let parsed = match rest[..] {
            ["plant", id, "measurement"] => Key::Measurement(vehicle(id)?),
            ["plant", "0", "clock"] => Key::Clock,
            ["plant", "0", "truth"] => Key::Truth,
            ["plant", "0", "summary_ack"] => Key::SummaryAck,
            ["link", id, "tx"] => Key::LinkTx(vehicle(id)?),
            ["link", "0", "events"] => Key::LinkEvents,
            ["link", dst, "rx"] => Key::LinkRx(vehicle(dst)?),
            ["bridge", id, "thrust"] => Key::Thrust(vehicle(id)?),
            ["bridge", id, "can"] => Key::Can(vehicle(id)?),
            ["alive", r, id] => Key::Alive(role(r)?, number(id)?),
            [r, id, "command"] => Key::Command(role(r)?, vehicle(id)?),
            [r, id, "summary"] => Key::Summary(role(r)?, number(id)?),
            [r, id, "config"] => Key::Config(role(r)?, number(id)?),
            [r, id, "fdi"] => Key::Fdi(role(r)?, number(id)?),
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
/// `auvtb/<team>/link/<dst>/rx`.
pub fn link_rx(team: &TeamId, dst: VehicleId) -> String {
    Key::LinkRx(dst).expr(team)
}
/// `auvtb/<team>/link/0/events`.
pub fn link_events(team: &TeamId) -> String {
    Key::LinkEvents.expr(team)
}
/// `auvtb/<team>/bridge/<id>/thrust`.
pub fn thrust(team: &TeamId, id: VehicleId) -> String {
    Key::Thrust(id).expr(team)
}
/// `auvtb/<team>/bridge/<id>/can`.
pub fn can(team: &TeamId, id: VehicleId) -> String {
    Key::Can(id).expr(team)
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
/// `auvtb/<team>/<role>/<id>/config`.
pub fn config(team: &TeamId, role: Role, id: u16) -> String {
    Key::Config(role, id).expr(team)
}
/// Every unit's config queryable.
pub fn config_any(team: &TeamId) -> String {
    format!("{PREFIX}/{team}/*/*/config")
}
/// `auvtb/<team>/<role>/<id>/fdi`.
pub fn fdi(team: &TeamId, role: Role, id: u16) -> String {
    Key::Fdi(role, id).expr(team)
}
/// `auvtb/<team>/plant/0/summary_ack`.
pub fn summary_ack(team: &TeamId) -> String {
    Key::SummaryAck.expr(team)
}
/// Every key of the team: `auvtb/<team>/**` (a recorder's subscription; the field ACL's read rule).
pub fn everything(team: &TeamId) -> String {
    format!("{PREFIX}/{team}/**")
}
/// Every key under one unit: `auvtb/<team>/<role>/<id>/**` (what the field ACL lets that unit publish).
pub fn unit_any(team: &TeamId, role: Role, id: u16) -> String {
    format!("{PREFIX}/{team}/{role}/{id}/**")
}
/// Every key of a role, whatever the id: `auvtb/<team>/<role>/**` (the central unit's commands for every vehicle).
pub fn role_any(team: &TeamId, role: Role) -> String {
    format!("{PREFIX}/{team}/{role}/**")
}
/// Every receiver's bundle of the acoustic channel: `auvtb/<team>/link/*/rx`.
pub fn link_rx_any(team: &TeamId) -> String {
    format!("{PREFIX}/{team}/link/*/rx")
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
            Key::LinkRx(v(1)),
            Key::LinkEvents,
            Key::Alive(Role::Channel, 0),
            Key::Thrust(v(2)),
            Key::Can(v(2)),
            Key::Alive(Role::Plant, 0),
            Key::Alive(Role::Bridge, 7),
            Key::Summary(Role::Central, 0),
            Key::Summary(Role::Agent, 4),
            Key::Config(Role::Channel, 0),
            Key::Config(Role::Agent, 9),
            Key::Fdi(Role::Agent, 2),
            Key::Fdi(Role::Central, 0),
        ];
        for k in all {
            let e = k.expr(&team);
            assert_eq!(Key::parse(&team, &e), Ok(k), "{e}");
        }
        assert_eq!(Key::Command(Role::Agent, v(2)).expr(&team), "auvtb/t1/agent/2/command");
    }

    /// Fixed strings (the contract as written in the module docs), not `Key::expr` compared with itself.
    #[test]
    fn every_helper_spells_its_key() {
        let t = TeamId::new("t1").unwrap();
        let v = |i| VehicleId::new(i).unwrap();
        assert_eq!(measurement(&t, v(3)), "auvtb/t1/plant/3/measurement");
        assert_eq!(clock(&t), "auvtb/t1/plant/0/clock");
        assert_eq!(truth(&t), "auvtb/t1/plant/0/truth");
        assert_eq!(plant_any(&t), "auvtb/t1/plant/**");
        assert_eq!(command(&t, Role::Central, v(4)), "auvtb/t1/central/4/command");
        assert_eq!(command_any(&t, v(4)), "auvtb/t1/*/4/command");
        assert_eq!(commands(&t), "auvtb/t1/*/*/command");
        assert_eq!(link_tx(&t, v(2)), "auvtb/t1/link/2/tx");
        assert_eq!(link_tx_any(&t), "auvtb/t1/link/*/tx");
        assert_eq!(link_rx(&t, v(2)), "auvtb/t1/link/2/rx");
        assert_eq!(link_events(&t), "auvtb/t1/link/0/events");
        assert_eq!(thrust(&t, v(6)), "auvtb/t1/bridge/6/thrust");
        assert_eq!(thrust_any(&t), "auvtb/t1/bridge/*/thrust");
        assert_eq!(can(&t, v(6)), "auvtb/t1/bridge/6/can");
        assert_eq!(alive(&t, Role::Agent, 7), "auvtb/t1/alive/agent/7");
        assert_eq!(alive_any(&t), "auvtb/t1/alive/**");
        assert_eq!(summary(&t, Role::Bridge, 0), "auvtb/t1/bridge/0/summary");
        assert_eq!(summary_any(&t), "auvtb/t1/*/*/summary");
        assert_eq!(summary_ack(&t), "auvtb/t1/plant/0/summary_ack");
        assert_eq!(config(&t, Role::Agent, 3), "auvtb/t1/agent/3/config");
        assert_eq!(config_any(&t), "auvtb/t1/*/*/config");
        // Every role has its own segment, as text and through Display.
        let roles = [
            (Role::Plant, "plant"),
            (Role::Agent, "agent"),
            (Role::Central, "central"),
            (Role::Bridge, "bridge"),
            (Role::Channel, "channel"),
        ];
        for (r, s) in roles {
            assert_eq!(r.as_str(), s);
            assert_eq!(r.to_string(), s);
            assert_eq!(Key::parse(&t, &format!("auvtb/t1/alive/{s}/1")), Ok(Key::Alive(r, 1)));
        }
    }

    /// Each concrete key has its own expression (no two kinds collide) and parses back to its own kind.
    #[test]
    fn distinct_keys_have_distinct_expressions() {
        let t = TeamId::new("t1").unwrap();
        let v = |i| VehicleId::new(i).unwrap();
        let mut all = vec![Key::Clock, Key::Truth, Key::SummaryAck, Key::LinkEvents];
        for i in 1..=3 {
            all.extend([
                Key::Measurement(v(i)),
                Key::LinkTx(v(i)),
                Key::Thrust(v(i)),
                Key::Can(v(i)),
                Key::LinkRx(v(i)),
            ]);
            for r in [Role::Plant, Role::Agent, Role::Central, Role::Bridge, Role::Channel] {
                all.extend([
                    Key::Command(r, v(i)),
                    Key::Alive(r, i as u16),
                    Key::Summary(r, i as u16),
                    Key::Config(r, i as u16),
                ]);
            }
        }
        let exprs: std::collections::BTreeSet<String> = all.iter().map(|k| k.expr(&t)).collect();
        assert_eq!(exprs.len(), all.len());
        for k in &all {
            assert_eq!(Key::parse(&t, &k.expr(&t)).as_ref(), Ok(k));
        }
        // The reason names what is wrong.
        let why = |s: &str| Key::parse(&t, s).unwrap_err().why;
        assert_eq!(why("nope/t1/plant/0/clock"), "it does not start with auvtb/");
        assert_eq!(why("auvtb/t2/plant/0/clock"), "it belongs to another team");
        assert_eq!(why("auvtb/t1/plant/0/measurement"), "its vehicle id is not 1..=65535");
        assert_eq!(why("auvtb/t1/alive/agent/x"), "its id is not a number 0..=65535");
        assert_eq!(why("auvtb/t1/pilot/1/summary"), "its role is not plant, agent, central, bridge or channel");
        assert_eq!(why("auvtb/t1/plant/0/clock/x"), "unknown shape");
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
            "auvtb/t1/link/1/rx/2",
            "auvtb/t1/link/0/rx",
            "auvtb/t1",
        ] {
            assert!(Key::parse(&team, bad).is_err(), "{bad}");
        }
    }
}
