//! Foxglove-friendly channels derived from the wire traffic: the team's true and desired poses as
//! `foxglove.PosesInFrame` (JSON with a JSON Schema), so that an XY map (3D panel) and formation plots (Plot
//! panel, `.poses[i].position.x` against `.poses[i].position.y`) need no custom code.
//!
//! Positions are the plant's x and y (z = 0) in a frame named `world`; a pose's heading ψ is a rotation
//! about z. Ground truth carries positions only (`TruthMsg` is [p_x, p_y] per vehicle), so its poses have
//! the identity orientation; the desired poses have the formation's heading.

use auv_agents::formation::{Formation, VirtualLeader};
use auv_agents::scheme::TeamDesign;
use auv_plant::State;

/// The topic of the true poses.
pub const TRUTH_TOPIC: &str = "/foxglove/truth";
/// The topic of the desired poses x_i^*(k) = x^*(k) + offset_i.
pub const DESIRED_TOPIC: &str = "/foxglove/desired";
/// The schema name Foxglove recognises.
pub const POSES_SCHEMA_NAME: &str = "foxglove.PosesInFrame";

/// A JSON Schema of `foxglove.PosesInFrame` (the fields this recorder writes).
pub fn poses_schema() -> String {
    let vec3 = serde_json::json!({
        "type": "object",
        "properties": { "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"} },
    });
    let quat = serde_json::json!({
        "type": "object",
        "properties": {
            "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}
        },
    });
    let schema = serde_json::json!({
        "title": POSES_SCHEMA_NAME,
        "description": "An array of timestamped poses for an object or reference frame in 3D space",
        "type": "object",
        "properties": {
            "timestamp": {
                "type": "object",
                "title": "time",
                "properties": { "sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0} },
            },
            "frame_id": { "type": "string" },
            "poses": {
                "type": "array",
                "items": { "type": "object", "properties": { "position": vec3, "orientation": quat } },
            },
        },
    });
    schema.to_string()
}

/// One `foxglove.PosesInFrame` message as JSON: `(x, y, ψ)` per vehicle at time `t_ns`.
pub fn poses_json(t_ns: u64, poses: impl IntoIterator<Item = (f64, f64, f64)>) -> Vec<u8> {
    let poses: Vec<serde_json::Value> = poses
        .into_iter()
        .map(|(x, y, psi)| {
            serde_json::json!({
                "position": { "x": x, "y": y, "z": 0.0 },
                "orientation": { "x": 0.0, "y": 0.0, "z": (psi / 2.0).sin(), "w": (psi / 2.0).cos() },
            })
        })
        .collect();
    let msg = serde_json::json!({
        "timestamp": { "sec": t_ns / 1_000_000_000, "nsec": t_ns % 1_000_000_000 },
        "frame_id": "world",
        "poses": poses,
    });
    msg.to_string().into_bytes()
}

/// The desired poses of a team through a run: the virtual leader x^*(k) [3.2] stepped by the design's
/// model, and each vehicle's place in the formation.
pub struct DesiredPoses {
    formation: Formation,
    leader: VirtualLeader,
}

impl DesiredPoses {
    /// For a team design.
    pub fn new(design: &TeamDesign) -> Self {
        let leader = VirtualLeader::new(design.model.clone(), design.leader_initial, design.u_star);
        Self { formation: design.formation.clone(), leader }
    }

    /// (p_x, p_y, ψ) of every vehicle's desired state at step `k`.
    pub fn at(&mut self, k: u64) -> Vec<(f64, f64, f64)> {
        let xstar: State = self.leader.at(k);
        (0..self.formation.offsets().len())
            .map(|i| {
                let d = self.formation.desired(i, &xstar);
                (d[0], d[1], d[2])
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_are_the_positions_and_the_heading_about_z() {
        let bytes = poses_json(1_500_000_000, [(1.0, -2.0, 0.0), (3.0, 4.0, std::f64::consts::PI)]);
        let v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        assert_eq!(v["timestamp"]["sec"], 1);
        assert_eq!(v["timestamp"]["nsec"], 500_000_000);
        assert_eq!(v["frame_id"], "world");
        assert_eq!(v["poses"][0]["position"]["y"], -2.0);
        assert_eq!(v["poses"][0]["orientation"]["w"], 1.0);
        let q = &v["poses"][1]["orientation"];
        assert!((q["z"].as_f64().unwrap() - 1.0).abs() < 1e-15 && q["w"].as_f64().unwrap().abs() < 1e-15);
        assert_eq!(v["poses"][1]["position"]["x"], 3.0);
    }

    #[test]
    fn the_schema_is_json_that_names_every_field_written() {
        let s: serde_json::Value = serde_json::from_str(&poses_schema()).unwrap();
        assert_eq!(s["title"], POSES_SCHEMA_NAME);
        let pose = &s["properties"]["poses"]["items"]["properties"];
        for f in ["x", "y", "z"] {
            assert_eq!(pose["position"]["properties"][f]["type"], "number");
        }
        assert_eq!(pose["orientation"]["properties"]["w"]["type"], "number");
        assert_eq!(s["properties"]["timestamp"]["properties"]["nsec"]["type"], "integer");
    }
}
