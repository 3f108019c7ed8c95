//! The bridge's Zenoh messages, in the same CBOR envelope as every other message:
//! - achieved thrust and per-thruster health on `auvtb/<team>/bridge/<id>/thrust` (schema 9; schema 6 lacked
//!   the commanded τ);
//! - the CAN frames its socket sent and received since its last such message on
//!   `auvtb/<team>/bridge/<id>/can` (schema 17), so that a recording of a HIL run or of a field deployment holds the bus traffic.

use auv_plant::wire::{DecodeError, Schema, check_finite};
use serde::{Deserialize, Serialize};

use crate::codec::Frame;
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

/// The most frames one [`CanFramesMsg`] carries: 200 ms of a fully loaded 1 Mbit/s bus hold about 1 800
/// classic frames, the four-thruster VESC layout about 120.
pub const MAX_FRAMES: usize = 4096;

/// One CAN frame as a bridge's socket saw it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanFrameRecord {
    /// When it was sent, or when the kernel received it [µs since the Unix epoch], as in the candump log.
    pub t_us: u64,
    /// Sent by the bridge (`true`) or received (`false`).
    pub tx: bool,
    /// The identifier without flags (11 or 29 bits; an error frame's error class bits).
    pub id: u32,
    /// 29-bit identifier.
    pub extended: bool,
    /// Remote transmission request.
    pub rtr: bool,
    /// An error frame.
    pub error: bool,
    /// Data length code (0..=8).
    pub len: u8,
    /// The payload: `len` bytes, none for a remote frame.
    pub data: Vec<u8>,
}

impl CanFrameRecord {
    /// The record of `frame`, seen at `t_us`.
    pub fn of(t_us: u64, tx: bool, frame: &Frame) -> Self {
        let data = if frame.rtr { Vec::new() } else { frame.payload().to_vec() };
        Self {
            t_us,
            tx,
            id: frame.id,
            extended: frame.extended,
            rtr: frame.rtr,
            error: frame.error,
            len: frame.len.min(8),
            data,
        }
    }

    /// The frame it records (checked records only: see [`CanFramesMsg`]'s checks).
    pub fn frame(&self) -> Frame {
        let mut data = [0u8; 8];
        let n = self.data.len().min(8);
        data[..n].copy_from_slice(&self.data[..n]);
        Frame { id: self.id, extended: self.extended, rtr: self.rtr, error: self.error, len: self.len.min(8), data }
    }

    fn check(&self) -> Result<(), DecodeError> {
        let max_id = if self.extended || self.error { 0x1FFF_FFFF } else { 0x7FF };
        if self.id > max_id {
            return Err(DecodeError::Range(format!("frames: id {:#x} above {max_id:#x}", self.id)));
        }
        if self.len > 8 {
            return Err(DecodeError::Range(format!("frames: length {} (classic CAN: 0..=8)", self.len)));
        }
        let expected = if self.rtr { 0 } else { usize::from(self.len) };
        if self.data.len() != expected {
            return Err(DecodeError::Size { field: "frames.data", got: self.data.len(), expected });
        }
        Ok(())
    }
}

/// The frames one bridge sent and received since its last such message, in the order it handled them
/// (schema 17).
/// The header carries the step and simulation time of the last command the bridge took, so a recording
/// files the frames on the scenario's timeline; each frame keeps its own wall-clock time.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanFramesMsg {
    /// Vehicle.
    pub id: u16,
    /// The CAN interface.
    pub iface: String,
    /// The frames.
    pub frames: Vec<CanFrameRecord>,
    /// Frames left out of this message because the period held more than [`MAX_FRAMES`].
    pub lost: u64,
}

impl Schema for CanFramesMsg {
    const SCHEMA: u16 = auv_plant::wire::schemas::CAN_FRAMES;
    fn check(&self) -> Result<(), DecodeError> {
        if self.frames.len() > MAX_FRAMES {
            return Err(DecodeError::Size { field: "frames", got: self.frames.len(), expected: MAX_FRAMES });
        }
        if self.iface.is_empty() || self.iface.len() > 15 {
            return Err(DecodeError::Range(format!(
                "iface: {} bytes (a Linux interface name has 1..=15)",
                self.iface.len()
            )));
        }
        self.frames.iter().try_for_each(CanFrameRecord::check)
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

    #[test]
    fn can_frames_round_trip_and_refuse_what_no_bus_carries() {
        use crate::codec::Frame;
        let team = TeamId::new("t1").unwrap();
        let h = Header { v: 0, team: team.clone(), src: 2, seq: 9, k: 75, t: 15.0 };
        let remote = Frame { id: 0x123, extended: false, rtr: true, error: false, len: 2, data: [0; 8] };
        let standard = Frame { id: 0x7FF, extended: false, rtr: false, error: false, len: 8, data: [1; 8] };
        let frames = [Frame::extended(0x0000_0101, &[0, 0, 0x13, 0x88]), standard, remote];
        let m = CanFramesMsg {
            id: 2,
            iface: "vcan2".into(),
            frames: frames.iter().enumerate().map(|(i, f)| CanFrameRecord::of(1_000 + i as u64, i == 0, f)).collect(),
            lost: 0,
        };
        let (hb, back) = decode::<CanFramesMsg>(&encode(h.clone(), &m), &team, Some(2)).unwrap();
        assert_eq!((hb.k, back.clone()), (75, m.clone()));
        assert_eq!(back.frames.iter().map(CanFrameRecord::frame).collect::<Vec<_>>(), frames);
        assert!(back.frames[2].data.is_empty(), "a remote frame carries no data");
        let refused = |edit: &dyn Fn(&mut CanFramesMsg)| {
            let mut bad = m.clone();
            edit(&mut bad);
            decode::<CanFramesMsg>(&encode(h.clone(), &bad), &team, Some(2)).unwrap_err()
        };
        assert!(matches!(refused(&|b| b.frames[1].id = 0x800), DecodeError::Range(_)));
        assert!(matches!(refused(&|b| b.frames[0].id = 0x2000_0000), DecodeError::Range(_)));
        assert!(matches!(refused(&|b| b.frames[1].len = 9), DecodeError::Range(_)));
        assert!(matches!(refused(&|b| b.frames[1].data.push(0)), DecodeError::Size { .. }));
        assert!(matches!(refused(&|b| b.frames[2].data = vec![0, 0]), DecodeError::Size { .. }));
        assert!(matches!(refused(&|b| b.iface.clear()), DecodeError::Range(_)));
        assert!(matches!(refused(&|b| b.iface = "x".repeat(16)), DecodeError::Range(_)));
        let many = m.frames[0].clone();
        assert!(matches!(refused(&|b| b.frames = vec![many.clone(); MAX_FRAMES + 1]), DecodeError::Size { .. }));
    }
}
