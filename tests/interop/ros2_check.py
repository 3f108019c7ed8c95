#!/usr/bin/env python3
"""Independent check of the plant's ROS 2 topics over rmw_zenoh (docs/ros2.md), without ROS installed.

Usage: ros2_check.py ENDPOINT DOMAIN TEAM VEHICLES STEPS TS TIMEOUT_S

Subscribes (eclipse-zenoh) to every key of the domain and to the plant's CBOR ground truth, prints
"ready" once subscribed, and stops when the plant's node token is withdrawn (or at the timeout). Then:
every data key is split by rmw_zenoh's grammar, its type hash is compared with the `rosbags` type
store's own RIHS01 computation, its payload decoded by rosbags' CDR deserializer, its attachment read as
the 33 documented bytes; every vehicle's odometry, reference, wrench and diagnostics are counted per step;
every publisher's liveliness token is parsed; each odometry is compared with the CBOR truth of its step
(ENU x = NED p_y, y = p_x). Prints one JSON report on stdout.
"""
import json
import math
import re
import struct
import sys
import threading
import time

import cbor2
import zenoh
from rosbags.typesys import Stores, get_typestore

endpoint, domain, team, n, steps, ts, timeout = sys.argv[1:8]
domain, n, steps, ts, timeout = int(domain), int(n), int(steps), float(ts), float(timeout)
store = get_typestore(Stores.ROS2_JAZZY)

cfg = zenoh.Config()
cfg.insert_json5("mode", '"client"')
cfg.insert_json5("connect/endpoints", json.dumps([endpoint]))
cfg.insert_json5("scouting/multicast/enabled", "false")
session = zenoh.open(cfg)

samples, truth, tokens = [], {}, set()
lock = threading.Lock()
gone = threading.Event()


def on_data(s):
    att = s.attachment.to_bytes() if s.attachment is not None else None
    with lock:
        samples.append((str(s.key_expr), s.payload.to_bytes(), att))


def on_truth(s):
    msg = cbor2.loads(s.payload.to_bytes())
    with lock:
        truth[msg["h"]["k"]] = msg["b"]


node_re = re.compile(rf"^@ros2_lv/{domain}/([0-9a-f]+)/(\d+)/(\d+)/NN/%/%{team}/auvtb_plant$")


def on_token(s):
    key = str(s.key_expr)
    with lock:
        if s.kind == zenoh.SampleKind.PUT:
            tokens.add(key)
        elif node_re.match(key):
            gone.set()


subs = [
    session.declare_subscriber(f"{domain}/**", on_data),
    session.declare_subscriber(f"auvtb/{team}/plant/0/truth", on_truth),
    session.liveliness().declare_subscriber(f"@ros2_lv/{domain}/**", on_token, history=True),
]
print("ready", flush=True)
gone.wait(timeout)
time.sleep(0.3)
session.close()

errors, per_topic, steps_seen, seqs, hashes = [], {}, {}, {}, {}
key_re = re.compile(r"^(\d+)/(.+)/([a-z_]+)::msg::dds_::([A-Za-z]+)_/(RIHS01_[0-9a-f]{64})$")
max_frame_error = 0.0
for key, payload, att in samples:
    m = key_re.match(key)
    if not m:
        errors.append(f"key {key} does not follow <domain>/<topic>/<pkg>::msg::dds_::<Type>_/<hash>")
        continue
    topic, pkg, ty, h = "/" + m.group(2), m.group(3), m.group(4), m.group(5)
    name = f"{pkg}/msg/{ty}"
    if name not in hashes:
        hashes[name] = {"key": h, "rosbags": store.hash_rihs01(name)}
    if h != hashes[name]["rosbags"]:
        errors.append(f"{key}: type hash differs from rosbags' {hashes[name]['rosbags']}")
    try:
        msg = store.deserialize_cdr(payload, name)
    except Exception as e:  # noqa: BLE001 - any decoding failure is a finding
        errors.append(f"{key}: rosbags cannot decode the CDR payload: {e}")
        continue
    if att is None or len(att) != 33:
        errors.append(f"{key}: attachment of {None if att is None else len(att)} bytes, not 33")
        continue
    seq, _stamp, gid_len, _gid = struct.unpack("<qqB16s", att)
    if gid_len != 16 or seq <= seqs.get(key, 0):
        errors.append(f"{key}: attachment seq {seq} after {seqs.get(key)}, gid length {gid_len}")
    seqs[key] = seq
    per_topic[topic] = per_topic.get(topic, 0) + 1
    stamp = msg.clock if name == "rosgraph_msgs/msg/Clock" else msg.header.stamp
    k = round((stamp.sec + stamp.nanosec * 1e-9) / ts)
    steps_seen.setdefault(topic, set()).add(k)
    mv = re.match(rf"^/{team}/auv(\d+)/odom$", topic)
    if mv and k in truth:
        ids = truth[k]["ids"]
        i = ids.index(int(mv.group(1)))
        p_x, p_y = truth[k]["xy"][2 * i], truth[k]["xy"][2 * i + 1]
        pos = msg.pose.pose.position
        max_frame_error = max(max_frame_error, abs(pos.x - p_y), abs(pos.y - p_x))
        q = msg.pose.pose.orientation
        if abs(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w - 1.0) > 1e-9 or msg.child_frame_id != f"auv{mv.group(1)}/base_link" or msg.header.frame_id != "map":
            errors.append(f"{topic} step {k}: frames {msg.header.frame_id}/{msg.child_frame_id} or quaternion not unit")

missing = {}
for v in range(1, n + 1):
    for leaf in ["odom", "odom/measured", "reference", "wrench", "diagnostics"]:
        t = f"/{team}/auv{v}/{leaf}"
        lost = sorted(set(range(steps)) - steps_seen.get(t, set()))
        if lost:
            missing[t] = lost[:10]
lost_clock = sorted(set(range(steps)) - steps_seen.get("/clock", set()))
if lost_clock:
    missing["/clock"] = lost_clock[:10]

tok_re = re.compile(
    rf"^@ros2_lv/{domain}/([0-9a-f]+)/(\d+)/(\d+)/(MP|MS)/%/%{team}/auvtb_plant/([^/]+)/([a-z_]+::msg::dds_::[A-Za-z]+_)/(RIHS01_[0-9a-f]{{64}})/(\d*):(\d*):(\d*),(\d*):(\d*),(\d*):(\d*),(\d*):(\d*),(\d*),(\d*)$"
)
publishers, subscriptions, node_tokens, bad_tokens = {}, [], 0, []
for t in tokens:
    if node_re.match(t):
        node_tokens += 1
        continue
    m = tok_re.match(t)
    if not m:
        bad_tokens.append(t)
        continue
    topic = m.group(5).replace("%", "/")
    if m.group(4) == "MP":
        publishers[topic] = (m.group(6), m.group(7))
    else:
        subscriptions.append(topic)
unannounced = []
for key, _, _ in samples:
    m = key_re.match(key)
    if m:
        topic, dds = "/" + m.group(2), f"{m.group(3)}::msg::dds_::{m.group(4)}_"
        if publishers.get(topic) != (dds, m.group(5)):
            unannounced.append(topic)

print(json.dumps({
    "errors": errors[:20],
    "error_count": len(errors),
    "samples": len(samples),
    "per_topic": per_topic,
    "missing_steps": missing,
    "hashes": hashes,
    "node_tokens": node_tokens,
    "publisher_tokens": len(publishers),
    "subscription_tokens": subscriptions,
    "bad_tokens": bad_tokens[:5],
    "unannounced": sorted(set(unannounced))[:5],
    "truth_steps": len(truth),
    "max_frame_error": max_frame_error,
    "node_gone": gone.is_set(),
}))
