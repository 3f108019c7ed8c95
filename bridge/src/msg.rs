//! The bridge's Zenoh message: achieved thrust and per-thruster health, published on
//! `auvtb/<team>/bridge/<id>/thrust` (schema 9, same CBOR envelope as every other message; schema 6 lacked
//! the commanded τ).

use auv_plant::wire::{DecodeError, Schema, check_finite};
use serde::{Deserialize, Serialize};

use crate::safety::Health;

/// Achieved thrust of one vehicle (bridge → plant in HIL mode, FDI, monitoring), schema 9.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThrustMsg {
    /// Vehicle.
    pub id: u16,
    /// Achieved τ = T·f_measured [τu, τv, τr].
    pub tau: Vec<f64>,
    /// Commanded τ = T·f_commanded, after allocation and saturation (what the thrusters were asked for).
    pub tau_cmd: Vec<f64>,
    /// Measured thrust per thruster [N].
    pub f: Vec<f64>,
    /// Health per thruster: 0 healthy, 1 degraded, 2 lost.
    pub health: Vec<u8>,
    /// The output is forced to zero (not engaged, no command, or commands timed out).
    pub zeroed: bool,
    /// A bus-off was reported.
    pub bus_off: bool,
}

impl ThrustMsg {
    /// Health as the wire code.
    pub fn code(h: Health) -> u8 {
        match h {
            Health::Healthy => 0,
            Health::Degraded => 1,
            Health::Lost => 2,
        }
    }
}

impl Schema for ThrustMsg {
    const SCHEMA: u16 = auv_plant::wire::schemas::THRUST;
    fn check(&self) -> Result<(), DecodeError> {
        if self.tau.len() != 3 {
            return Err(DecodeError::Size { field: "tau", got: self.tau.len(), expected: 3 });
        }
        if self.tau_cmd.len() != 3 {
            return Err(DecodeError::Size { field: "tau_cmd", got: self.tau_cmd.len(), expected: 3 });
        }
        check_finite("tau_cmd", &self.tau_cmd)?;
        if self.health.len() != self.f.len() {
            return Err(DecodeError::Size { field: "health", got: self.health.len(), expected: self.f.len() });
        }
        if self.health.iter().any(|h| *h > 2) {
            return Err(DecodeError::Range("health codes are 0, 1, 2".into()));
        }
        check_finite("tau", &self.tau)?;
        check_finite("f", &self.f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use auv_plant::wire::{Header, TeamId, decode, encode};

    #[test]
    fn round_trip_and_checks() {
        let team = TeamId::new("t1").unwrap();
        let h = Header { v: 0, team: team.clone(), src: 2, seq: 1, k: 5, t: 0.5 };
        let m = ThrustMsg {
            id: 2,
            tau: vec![1.0, 2.0, 3.0],
            tau_cmd: vec![1.5, 2.0, 3.0],
            f: vec![1.0; 4],
            health: vec![0, 1, 2, 0],
            zeroed: false,
            bus_off: false,
        };
        let (_, back) = decode::<ThrustMsg>(&encode(h.clone(), &m), &team, Some(2)).unwrap();
        assert_eq!(back, m);
        let bad = ThrustMsg { health: vec![3; 4], ..m };
        assert!(decode::<ThrustMsg>(&encode(h, &bad), &team, Some(2)).is_err());
    }
}
