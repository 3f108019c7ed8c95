//! Validated identifiers.
//!
//! A [`VehicleId`] is a positive integer (1 ..= [`VehicleId::MAX`]). It is validated once, where it enters
//! (config, command line, wire message), so it can always be printed into a Zenoh key expression or a CAN
//! node number without further checks.

use serde::{Deserialize, Deserializer, Serialize};
use std::fmt;

/// Identifier of one vehicle of the team (the thesis's agent index i, starting at 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(transparent)]
pub struct VehicleId(u16);

/// Why a vehicle id was rejected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("vehicle id {0} is out of range: use an integer from 1 to {max}", max = VehicleId::MAX)]
pub struct InvalidVehicleId(pub i64);

impl VehicleId {
    /// Largest id accepted (leaves room for CAN node numbers and readable keys).
    pub const MAX: u16 = 999;

    /// Validates `raw`.
    pub fn new(raw: i64) -> Result<Self, InvalidVehicleId> {
        if (1..=i64::from(Self::MAX)).contains(&raw) { Ok(Self(raw as u16)) } else { Err(InvalidVehicleId(raw)) }
    }

    /// The id as an integer.
    pub fn get(self) -> u16 {
        self.0
    }
}

impl fmt::Display for VehicleId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

impl std::str::FromStr for VehicleId {
    type Err = InvalidVehicleId;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let raw: i64 = s.trim().parse().map_err(|_| InvalidVehicleId(-1))?;
        Self::new(raw)
    }
}

impl<'de> Deserialize<'de> for VehicleId {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let raw = i64::deserialize(d)?;
        Self::new(raw).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_is_enforced() {
        assert!(VehicleId::new(0).is_err());
        assert!(VehicleId::new(-3).is_err());
        assert!(VehicleId::new(1000).is_err());
        assert_eq!(VehicleId::new(7).unwrap().get(), 7);
        assert!("x".parse::<VehicleId>().is_err());
        assert_eq!("12".parse::<VehicleId>().unwrap().to_string(), "12");
    }
}
