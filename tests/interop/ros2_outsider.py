#!/usr/bin/env python3
"""A misbehaving external controller of one vehicle (tests/ros2.rs).

Usage: ros2_outsider.py ENDPOINT TEAM VEHICLE STOP_STEP

For steps < STOP_STEP it answers each odometry with the command u* = [170, 0, 0] in FLU (the mission's
feed-forward); at STOP_STEP it sends, once each, a malformed CDR payload, a WrenchStamped under a wrong
type hash, one for a vehicle that is not in the team (auv999) and one with a NaN force, all stamped
STOP_STEP; then it says nothing more. Prints "ready" once its publisher token is declared.
"""
import json
import math
import sys
import time

import zenoh
from rosbags.typesys import Stores, get_typestore

endpoint, team, v, stop = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
ts = get_typestore(Stores.ROS2_JAZZY)
for t in ("nav_msgs/msg/Odometry", "geometry_msgs/msg/WrenchStamped"):
    ts.get_msgdef(t)  # build the codecs now, not inside a step
W = "geometry_msgs/msg/WrenchStamped"
DDS = "geometry_msgs::msg::dds_::WrenchStamped_"
HASH = ts.hash_rihs01(W)
cfg = zenoh.Config.from_json5(json.dumps({"mode": "client", "connect": {"endpoints": [endpoint], "timeout_ms": 30000}}))
s = zenoh.open(cfg)
key = lambda vehicle, h=HASH: f"0/{team}/auv{vehicle}/cmd_wrench/{DDS}/{h}"
att = lambda seq: seq.to_bytes(8, "little") + time.time_ns().to_bytes(8, "little") + bytes([16]) + bytes(16)
state = {"seq": 0, "bad_sent": False}
Vec3 = ts.types["geometry_msgs/msg/Vector3"]


def wrench(header, fx):
    msg = ts.types[W](
        header=header,
        wrench=ts.types["geometry_msgs/msg/Wrench"](force=Vec3(x=fx, y=0.0, z=0.0), torque=Vec3(x=0.0, y=0.0, z=0.0)),
    )
    return bytes(ts.serialize_cdr(msg, W))


def on_odom(sample):
    o = ts.deserialize_cdr(sample.payload.to_bytes(), "nav_msgs/msg/Odometry")
    k = round((o.header.stamp.sec + o.header.stamp.nanosec * 1e-9) / 0.2)
    state["seq"] += 1
    if k < stop:
        s.put(key(v), wrench(o.header, 170.0), attachment=att(state["seq"]))
    elif not state["bad_sent"]:
        state["bad_sent"] = True
        s.put(key(v), b"\x00\x01\x00\x00\x01\x02", attachment=att(state["seq"]))
        s.put(key(v, "RIHS01_" + "0" * 64), wrench(o.header, 170.0), attachment=att(state["seq"]))
        s.put(key(999), wrench(o.header, 170.0), attachment=att(state["seq"]))
        s.put(key(v), wrench(o.header, math.nan), attachment=att(state["seq"]))


sub = s.declare_subscriber(f"0/{team}/auv{v}/odom/nav_msgs::msg::dds_::Odometry_/{ts.hash_rihs01('nav_msgs/msg/Odometry')}", on_odom)
tok = s.liveliness().declare_token(
    f"@ros2_lv/0/{s.info.zid()}/0/1/MP/%/%/outsider/%{team}%auv{v}%cmd_wrench/{DDS}/{HASH}/1:2:1,10:,:,:,,"
)
print("ready", flush=True)
while True:
    time.sleep(1)
