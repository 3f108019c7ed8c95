"""An independent Foxglove WebSocket client (the Python `websockets` package, not the server's own code) of
`auvtb ... --live`: it connects with the subprotocol foxglove.websocket.v1 and speaks the protocol as
Foxglove does.

usage: live_view_client.py URL check    (the default)
       live_view_client.py URL stall

check: is refused (HTTP 400) without the subprotocol, then reads serverInfo, sends an invalid JSON message, an unknown op and a subscription to a channel
that does not exist (each must be answered with a status warning while the server keeps serving),
subscribes to every channel advertised (on connecting and later), receives until the server closes the
connection, and checks what it got from each channel's first message on: log times non-decreasing per
channel; every vehicle's measurement channel has a message at every step between its first and its last;
every pose message is JSON with one pose per vehicle. It prints a summary as JSON on stdout and exits 1
with the reasons on stderr if a check fails.

stall: subscribes to every channel advertised until the first measurement arrives, then stops reading
(a small receive buffer, a queue of one message) and sleeps until it is killed: a client that never reads.
"""

import asyncio
import json
import re
import socket
import struct
import sys
import time
from urllib.parse import urlparse

from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed, InvalidStatus

SUBPROTOCOL = "foxglove.websocket.v1"
MEASUREMENT = re.compile(r"^auvtb/[^/]+/plant/(\d+)/measurement$")


def fail(problems):
    for p in problems[:20]:
        print(f"live_view_client: {p}", file=sys.stderr)
    if len(problems) > 20:
        print(f"live_view_client: … and {len(problems) - 20} more", file=sys.stderr)
    sys.exit(1)


async def subscribe(ws, channels, subscribed):
    new = [c for c in channels if c["id"] not in subscribed]
    if not new:
        return
    for c in new:
        subscribed.add(c["id"])
    subs = [{"id": c["id"], "channelId": c["id"]} for c in new]
    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))


def server_info_problems(info):
    problems = []
    if info.get("op") != "serverInfo":
        return [f"the first message is not serverInfo: {info}"]
    for field, kind in [("name", str), ("capabilities", list), ("supportedEncodings", list),
                        ("metadata", dict), ("sessionId", str)]:
        if not isinstance(info.get(field), kind):
            problems.append(f"serverInfo.{field} is not a {kind.__name__}: {info.get(field)!r}")
    return problems


async def check(url):
    problems = []
    topics = {}  # channel id -> topic
    per_channel = {}  # topic -> {"count", "first", "last", "times": [...]}
    statuses = []
    subscribed = set()
    announced = False
    started = time.monotonic()
    # A handshake that does not ask for the subprotocol is refused (HTTP 400), and the server goes on.
    try:
        async with connect(url):
            problems.append("a handshake without the subprotocol was accepted")
    except InvalidStatus as e:
        if e.response.status_code != 400:
            problems.append(f"a handshake without the subprotocol got HTTP {e.response.status_code}, not 400")
    async with connect(url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
        if ws.subprotocol != SUBPROTOCOL:
            fail([f"the server chose subprotocol {ws.subprotocol!r}"])
        info = json.loads(await ws.recv())
        problems += server_info_problems(info)
        if problems:
            fail(problems)
        ts = float(info["metadata"]["ts"])
        vehicles = int(info["metadata"]["vehicles"])
        # Three client messages the server must refuse (each with a warning) and survive.
        await ws.send("{not json")
        await ws.send(json.dumps({"op": "fly", "to": "the moon"}))
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 999999, "channelId": 999999}]}))
        try:
            async for msg in ws:
                if isinstance(msg, str):
                    m = json.loads(msg)
                    if m.get("op") == "advertise":
                        for c in m["channels"]:
                            topics[c["id"]] = c
                        await subscribe(ws, m["channels"], subscribed)
                        if not announced:
                            # The test may start the run's units now: this client takes all from here on.
                            print("live_view_client: subscribed", file=sys.stderr, flush=True)
                            announced = True
                    elif m.get("op") == "status":
                        statuses.append(m)
                    continue
                if len(msg) < 13 or msg[0] != 0x01:
                    problems.append(f"a binary message that is no message data frame: {msg[:16]!r}")
                    continue
                sub, log_time = struct.unpack_from("<IQ", msg, 1)
                payload = msg[13:]
                c = topics.get(sub)
                if c is None:
                    problems.append(f"message data for subscription {sub}, which was never subscribed")
                    continue
                now = time.monotonic()
                ch = per_channel.setdefault(c["topic"], {"count": 0, "first": log_time, "last": log_time,
                                                         "times": [], "encoding": c["encoding"], "arrived": now})
                # Wall seconds from the channel's first message to this one (real-time runs are paced).
                ch["wall_span"] = now - ch["arrived"]
                if log_time < ch["last"]:
                    problems.append(f"{c['topic']}: log time {log_time} after {ch['last']}")
                ch["count"] += 1
                ch["last"] = max(ch["last"], log_time)
                ch["times"].append(log_time)
                if c["encoding"] == "json":
                    poses = json.loads(payload)["poses"]
                    if len(poses) != vehicles:
                        problems.append(f"{c['topic']} at {log_time}: {len(poses)} poses, not {vehicles}")
        except ConnectionClosed:
            pass
    # Every step between a measurement channel's first and last message, at least once.
    measurement_channels = 0
    steps_seen = 0
    for topic, ch in per_channel.items():
        if not MEASUREMENT.match(topic):
            continue
        measurement_channels += 1
        steps = {round(t / (ts * 1e9)) for t in ch["times"]}
        first, last = min(steps), max(steps)
        missing = sorted(set(range(first, last + 1)) - steps)
        if missing:
            problems.append(f"{topic}: no message at {len(missing)} steps between {first} and {last}, "
                            f"e.g. {missing[:5]}")
        steps_seen = max(steps_seen, last - first + 1)
    warnings = [s for s in statuses if s.get("level") == 1]
    if len(warnings) < 3:
        problems.append(f"{len(warnings)} status warnings for 3 bad client messages: {statuses}")
    summary = {
        "server_info": info,
        "seconds": time.monotonic() - started,
        "advertised": len(topics),
        "subscribed": len(subscribed),
        "vehicles": vehicles,
        "measurement_channels": measurement_channels,
        "steps_seen": steps_seen,
        "warnings": [s["message"] for s in warnings],
        "channels": {t: {k: v for k, v in c.items() if k not in ("times", "arrived")}
                     for t, c in per_channel.items()},
    }
    print(json.dumps(summary))
    if problems:
        fail(problems)


async def stall(url):
    u = urlparse(url)
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    # A small receive window (set before connecting, so that it is the one negotiated).
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect((u.hostname, u.port))
    subscribed = set()
    topics = {}
    async with connect(url, sock=sock, subprotocols=[SUBPROTOCOL], max_size=None, max_queue=1) as ws:
        while True:
            msg = await ws.recv()
            if isinstance(msg, str):
                m = json.loads(msg)
                if m.get("op") == "advertise":
                    for c in m["channels"]:
                        topics[c["id"]] = c["topic"]
                    await subscribe(ws, m["channels"], subscribed)
                continue
            sub = struct.unpack_from("<I", msg, 1)[0]
            if MEASUREMENT.match(topics.get(sub, "")):
                break
        print(json.dumps({"stalled_after_channels": len(subscribed)}), flush=True)
        # Never read again.
        await asyncio.sleep(3600)


def main() -> int:
    url = sys.argv[1]
    mode = sys.argv[2] if len(sys.argv) > 2 else "check"
    if mode == "check":
        asyncio.run(check(url))
    elif mode == "stall":
        asyncio.run(stall(url))
    else:
        fail([f"unknown mode {mode!r}: give check or stall"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
