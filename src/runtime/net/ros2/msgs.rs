//! The ROS 2 messages the testbed publishes and takes, as CDR ([`super::cdr`]), with their type names and
//! RIHS01 type hashes (REP 2011) as rmw_zenoh puts them in keys.
//!
//! The hashes are pinned for ROS 2 Jazzy's interface definitions (they are unchanged in Kilted and
//! Rolling for these types); `tests/interop/ros2_check.py` recomputes every one with the `rosbags` type
//! store's own RIHS01 implementation, an independent computation from the `.msg` definitions.

use super::cdr::{CdrError, Reader, Writer};

/// A message type as it appears in rmw_zenoh keys and liveliness tokens.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RosType {
    /// `pkg/msg/Type`.
    pub name: &'static str,
    /// The type's RIHS01 hash, `RIHS01_<64 hex digits>`.
    pub hash: &'static str,
}

impl RosType {
    /// The DDS-mangled name of keys and tokens: `pkg::msg::dds_::Type_`.
    pub fn dds_name(&self) -> String {
        let mut parts = self.name.split('/');
        let (pkg, kind, ty) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""), parts.next().unwrap_or(""));
        format!("{pkg}::{kind}::dds_::{ty}_")
    }
}

/// `nav_msgs/msg/Odometry`.
pub const ODOMETRY: RosType = RosType {
    name: "nav_msgs/msg/Odometry",
    hash: "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
};
/// `geometry_msgs/msg/PoseStamped`.
pub const POSE_STAMPED: RosType = RosType {
    name: "geometry_msgs/msg/PoseStamped",
    hash: "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
};
/// `geometry_msgs/msg/WrenchStamped`.
pub const WRENCH_STAMPED: RosType = RosType {
    name: "geometry_msgs/msg/WrenchStamped",
    hash: "RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77",
};
/// `diagnostic_msgs/msg/DiagnosticArray`.
pub const DIAGNOSTIC_ARRAY: RosType = RosType {
    name: "diagnostic_msgs/msg/DiagnosticArray",
    hash: "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e",
};
/// `rosgraph_msgs/msg/Clock`.
pub const CLOCK: RosType = RosType {
    name: "rosgraph_msgs/msg/Clock",
    hash: "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564",
};

/// Every type the testbed uses.
pub const ALL: [RosType; 5] = [ODOMETRY, POSE_STAMPED, WRENCH_STAMPED, DIAGNOSTIC_ARRAY, CLOCK];

/// `builtin_interfaces/Time` of a simulation time t ≥ 0 [s] (whole seconds and nanoseconds, rounded to
/// the nanosecond).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, < 10⁹.
    pub nanosec: u32,
}

impl Time {
    /// The stamp of time `t` [s]; a negative or non-finite t is stamped 0.
    pub fn from_secs(t: f64) -> Self {
        let ns = if t.is_finite() && t > 0.0 { (t * 1e9).round() as u64 } else { 0 };
        Self { sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX), nanosec: (ns % 1_000_000_000) as u32 }
    }

    /// The stamp in seconds.
    pub fn secs(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }

    fn write(&self, w: &mut Writer) {
        w.i32(self.sec).u32(self.nanosec);
    }
}

/// `std_msgs/Header`.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// Stamp.
    pub stamp: Time,
    /// Frame.
    pub frame_id: String,
}

impl Header {
    fn write(&self, w: &mut Writer) {
        self.stamp.write(w);
        w.string(&self.frame_id);
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, CdrError> {
        let sec = r.i32("header.stamp.sec")?;
        let nanosec = r.u32("header.stamp.nanosec")?;
        Ok(Self { stamp: Time { sec, nanosec }, frame_id: r.string("header.frame_id")? })
    }
}

/// A pose in a frame: position and a heading (yaw) about z, as the planar model has it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarPose {
    /// x [m].
    pub x: f64,
    /// y [m].
    pub y: f64,
    /// Yaw about +z [rad].
    pub yaw: f64,
}

fn write_pose(w: &mut Writer, p: &PlanarPose) {
    let (s, c) = (p.yaw / 2.0).sin_cos();
    w.f64(p.x).f64(p.y).f64(0.0); // position
    w.f64(0.0).f64(0.0).f64(s).f64(c); // orientation (x, y, z, w)
}

/// `nav_msgs/Odometry`: pose in `header.frame_id`, twist in `child_frame_id`; covariances all zero
/// (unknown is −1 on the diagonal by REP 105's convention only where a field is not estimated: the
/// testbed's truth is exact, so zero).
#[derive(Debug, Clone, PartialEq)]
pub struct Odometry {
    /// Header (frame `map`).
    pub header: Header,
    /// The body frame of the twist.
    pub child_frame_id: String,
    /// The pose.
    pub pose: PlanarPose,
    /// Linear velocity x, y [m/s] in the child frame.
    pub linear: [f64; 2],
    /// Yaw rate [rad/s].
    pub yaw_rate: f64,
}

impl Odometry {
    /// The CDR payload.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = Writer::new();
        self.header.write(&mut w);
        w.string(&self.child_frame_id);
        write_pose(&mut w, &self.pose);
        for _ in 0..36 {
            w.f64(0.0);
        }
        w.f64(self.linear[0]).f64(self.linear[1]).f64(0.0);
        w.f64(0.0).f64(0.0).f64(self.yaw_rate);
        for _ in 0..36 {
            w.f64(0.0);
        }
        w.finish()
    }
}

/// `geometry_msgs/PoseStamped`.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseStamped {
    /// Header.
    pub header: Header,
    /// The pose.
    pub pose: PlanarPose,
}

impl PoseStamped {
    /// The CDR payload.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = Writer::new();
        self.header.write(&mut w);
        write_pose(&mut w, &self.pose);
        w.finish()
    }
}

/// `geometry_msgs/WrenchStamped`.
#[derive(Debug, Clone, PartialEq)]
pub struct WrenchStamped {
    /// Header.
    pub header: Header,
    /// Force [N].
    pub force: [f64; 3],
    /// Torque [N·m].
    pub torque: [f64; 3],
}

impl WrenchStamped {
    /// The CDR payload.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = Writer::new();
        self.header.write(&mut w);
        for v in self.force.iter().chain(&self.torque) {
            w.f64(*v);
        }
        w.finish()
    }

    /// Reads a payload; refuses a malformed one (truncated, trailing bytes, bad string).
    pub fn decode(bytes: &[u8]) -> Result<Self, CdrError> {
        let mut r = Reader::new(bytes)?;
        let header = Header::read(&mut r)?;
        let mut v = [0.0; 6];
        for (i, x) in v.iter_mut().enumerate() {
            *x = r.f64(if i < 3 { "wrench.force" } else { "wrench.torque" })?;
        }
        r.end()?;
        Ok(Self { header, force: [v[0], v[1], v[2]], torque: [v[3], v[4], v[5]] })
    }
}

/// `diagnostic_msgs/DiagnosticStatus` levels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Level {
    /// OK.
    Ok = 0,
    /// WARN.
    Warn = 1,
    /// ERROR.
    Error = 2,
    /// STALE.
    Stale = 3,
}

/// `diagnostic_msgs/DiagnosticStatus`.
#[derive(Debug, Clone, PartialEq)]
pub struct DiagnosticStatus {
    /// Level.
    pub level: Level,
    /// Name (`auv<i>/fault`, …).
    pub name: String,
    /// A line for people.
    pub message: String,
    /// The vehicle (`auv<i>`).
    pub hardware_id: String,
    /// Key–value pairs.
    pub values: Vec<(String, String)>,
}

/// `diagnostic_msgs/DiagnosticArray`.
#[derive(Debug, Clone, PartialEq)]
pub struct DiagnosticArray {
    /// Header.
    pub header: Header,
    /// Statuses.
    pub status: Vec<DiagnosticStatus>,
}

impl DiagnosticArray {
    /// The CDR payload.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = Writer::new();
        self.header.write(&mut w);
        w.count(self.status.len());
        for s in &self.status {
            w.u8(s.level as u8).string(&s.name).string(&s.message).string(&s.hardware_id);
            w.count(s.values.len());
            for (k, v) in &s.values {
                w.string(k).string(v);
            }
        }
        w.finish()
    }
}

/// `rosgraph_msgs/Clock` of simulation time t [s].
pub fn clock(t: f64) -> Vec<u8> {
    let mut w = Writer::new();
    Time::from_secs(t).write(&mut w);
    w.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(t: f64, frame: &str) -> Header {
        Header { stamp: Time::from_secs(t), frame_id: frame.to_string() }
    }

    #[test]
    fn names_are_mangled_as_rmw_zenoh_keys_them() {
        assert_eq!(ODOMETRY.dds_name(), "nav_msgs::msg::dds_::Odometry_");
        assert_eq!(CLOCK.dds_name(), "rosgraph_msgs::msg::dds_::Clock_");
        for t in ALL {
            let hex = t.hash.strip_prefix("RIHS01_").unwrap();
            assert!(hex.len() == 64 && hex.bytes().all(|b| b.is_ascii_hexdigit() && !b.is_ascii_uppercase()), "{t:?}");
        }
    }

    #[test]
    fn stamps_split_whole_seconds_and_nanoseconds() {
        assert_eq!(Time::from_secs(8.4), Time { sec: 8, nanosec: 400_000_000 });
        assert_eq!(Time::from_secs(-1.0), Time { sec: 0, nanosec: 0 });
        assert_eq!(Time::from_secs(f64::NAN), Time { sec: 0, nanosec: 0 });
        assert!((Time::from_secs(0.2 * 37.0).secs() - 7.4).abs() < 1e-9);
    }

    #[test]
    fn a_clock_is_twelve_fixed_bytes() {
        assert_eq!(clock(8.4), vec![0, 1, 0, 0, 8, 0, 0, 0, 0x00, 0x84, 0xd7, 0x17]);
    }

    #[test]
    fn a_wrench_reads_back_and_its_layout_is_fixed() {
        let w = WrenchStamped {
            header: header(0.2, "auv1/base_link"),
            force: [170.0, -1.5, 0.0],
            torque: [0.0, 0.0, 2.25],
        };
        let bytes = w.encode();
        // header: 8 (stamp) + 4 + 15 ("auv1/base_link\0") = 27 bytes, padded to 32, then 6 × 8.
        assert_eq!(bytes.len(), 4 + 32 + 48);
        assert_eq!(&bytes[4 + 12..4 + 27], b"auv1/base_link\0");
        assert_eq!(&bytes[4 + 32..4 + 40], &170.0f64.to_le_bytes());
        assert_eq!(WrenchStamped::decode(&bytes).unwrap(), w);
        for cut in [0, 3, 10, 30, bytes.len() - 1] {
            assert!(WrenchStamped::decode(&bytes[..cut]).is_err(), "cut at {cut}");
        }
        let mut longer = bytes.clone();
        longer.extend_from_slice(&[1; 8]);
        assert!(WrenchStamped::decode(&longer).is_err());
    }

    #[test]
    fn an_odometry_has_the_size_of_its_fields() {
        let o = Odometry {
            header: header(1.0, "map"),
            child_frame_id: "auv1/base_link".into(),
            pose: PlanarPose { x: 1.0, y: 2.0, yaw: 0.5 },
            linear: [1.0, 0.0],
            yaw_rate: 0.1,
        };
        let bytes = o.encode();
        // stamp 8, "map\0" 4 + 4 = 16; child 4 + 15 = 35, padded to 40; pose 7 + 36, twist 6 + 36 doubles.
        assert_eq!(bytes.len(), 4 + 40 + (7 + 36 + 6 + 36) * 8);
        let qz = f64::from_le_bytes(bytes[4 + 40 + 40..4 + 40 + 48].try_into().unwrap());
        assert!((qz - 0.25f64.sin()).abs() < 1e-15);
    }
}
