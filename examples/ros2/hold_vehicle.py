#!/usr/bin/env python3
"""Holds one vehicle in its place of the formation from outside: a ROS 2 node over rmw_zenoh without ROS.
Usage: hold_vehicle.py ENDPOINT TEAM VEHICLE   (run: auvtb run --ros2 --external-controller VEHICLE)"""
import json, math, sys, time, zenoh
from rosbags.typesys import Stores, get_typestore

endpoint, team, v = sys.argv[1], sys.argv[2], sys.argv[3]
ts = get_typestore(Stores.ROS2_JAZZY)
[ts.get_msgdef(t) for t in ("nav_msgs/msg/Odometry", "geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/WrenchStamped")]  # build the codecs now, not in step 0's tick
W, M, D = "geometry_msgs/msg/WrenchStamped", [200.0, 250.0, 80.0], [170.0, 100.0, 50.0]  # Table 3.1
key = lambda topic, ty: f"0/{team}/auv{v}/{topic}/{ty.replace('/msg/', '::msg::dds_::')}_/{ts.hash_rihs01(ty)}"
yaw = lambda q: math.atan2(2 * q.w * q.z, 1 - 2 * q.z * q.z)
cfg = zenoh.Config.from_json5(json.dumps({"mode": "client", "connect": {"endpoints": [endpoint], "timeout_ms": 30000}}))
s, state = zenoh.open(cfg), {"seq": 0}
pub = s.declare_publisher(key("cmd_wrench", W))

def on_sample(sample):  # x_i^*(k) comes before the vehicle's odometry of the same step
    leaf = str(sample.key_expr).split("/")[3:5]
    if leaf[0] == "reference":  # remember it and the one before (its velocity)
        state["prev"], state["ref"] = state.get("ref"), ts.deserialize_cdr(sample.payload.to_bytes(), "geometry_msgs/msg/PoseStamped")
    elif leaf[0] == "odom" and leaf[1].startswith("nav_msgs") and "ref" in state:
        on_odom(sample)

def on_odom(sample):  # one command per odometry, stamped with its step's time
    o, r, p = ts.deserialize_cdr(sample.payload.to_bytes(), "nav_msgs/msg/Odometry"), state["ref"], state.get("prev")
    dt = 0.2 if p is None else max(1e-3, (r.header.stamp.sec + r.header.stamp.nanosec * 1e-9) - (p.header.stamp.sec + p.header.stamp.nanosec * 1e-9))
    vr = [0.0, 0.0, 0.0] if p is None else [(r.pose.position.x - p.pose.position.x) / dt, (r.pose.position.y - p.pose.position.y) / dt, math.remainder(yaw(r.pose.orientation) - yaw(p.pose.orientation), math.tau) / dt]
    y = yaw(o.pose.pose.orientation)
    vx, vy = vr[0] + 0.8 * (r.pose.position.x - o.pose.pose.position.x), vr[1] + 0.8 * (r.pose.position.y - o.pose.pose.position.y)
    nu_d = [math.cos(y) * vx + math.sin(y) * vy, -math.sin(y) * vx + math.cos(y) * vy, vr[2] + 1.0 * math.remainder(yaw(r.pose.orientation) - y, math.tau)]
    nu = [o.twist.twist.linear.x, o.twist.twist.linear.y, o.twist.twist.angular.z]
    tau = [D[i] * nu_d[i] + 2.0 * M[i] * (nu_d[i] - nu[i]) for i in range(3)]
    msg = ts.types[W](header=o.header.__class__(stamp=o.header.stamp, frame_id=f"auv{v}/base_link"),
        wrench=ts.types["geometry_msgs/msg/Wrench"](force=ts.types["geometry_msgs/msg/Vector3"](x=tau[0], y=tau[1], z=0.0),
        torque=ts.types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=tau[2])))
    state["seq"] += 1
    pub.put(bytes(ts.serialize_cdr(msg, W)), attachment=state["seq"].to_bytes(8, "little") + time.time_ns().to_bytes(8, "little") + bytes([16]) + bytes(16))

sub = s.declare_subscriber(f"0/{team}/auv{v}/**", on_sample)  # one subscription: routed at once, as a whole
# The publisher in the ROS graph (what rmw_zenoh declares for a node's publisher): the plant waits for it.
tok = s.liveliness().declare_token(f"@ros2_lv/0/{s.info.zid()}/0/1/MP/%/%/hold_vehicle/%{team}%auv{v}%cmd_wrench/{W.replace('/msg/', '::msg::dds_::')}_/{ts.hash_rihs01(W)}/1:2:1,10:,:,:,,")
print("ready", flush=True)
while True: time.sleep(1)
