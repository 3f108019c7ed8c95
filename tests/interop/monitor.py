"""Wire-interop probe: a Python eclipse-zenoh client on the testbed's keys.

It decodes every CBOR message of the team with cbor2 and checks the contract's header and sizes, then sends
two messages the Rust plant must handle: one from the wrong team (rejected by strict decoding) and one well-formed
command for step 0 sent after step 0 is over (decoded, then counted as late). Prints a JSON summary.

usage: monitor.py ENDPOINT TIMEOUT_S
"""

import json
import math
import sys
import threading
import time

import cbor2
import zenoh

SIZES = {1: ("x", 6), 2: ("tau", 3)}


def main() -> int:
    endpoint, timeout = sys.argv[1], float(sys.argv[2])
    conf = zenoh.Config.from_json5(json.dumps({"mode": "client", "connect": {"endpoints": [endpoint]},
                                                "scouting": {"multicast": {"enabled": False}}}))
    session = zenoh.open(conf)
    lock = threading.Lock()
    seen = {"measurement": 0, "command": 0, "clock": 0, "truth": 0, "tx": 0, "summary": 0}
    errors = []
    state = {"max_k": -1, "last": False}
    distinct = set()

    def on_sample(sample):
        key = str(sample.key_expr)
        try:
            raw = bytes(sample.payload.to_bytes())
            msg = cbor2.loads(raw)
            h, b = msg["h"], msg["b"]
            if h.get("team") == "zz":
                return  # our own probe of the plant's strict decoding
            assert set(h) == {"v", "team", "src", "seq", "k", "t"}, f"header keys {sorted(h)}"
            assert h["team"] == "t1" and isinstance(h["k"], int) and math.isfinite(h["t"])
            if h["v"] in SIZES:
                field, n = SIZES[h["v"]]
                assert len(b[field]) == n and all(math.isfinite(v) for v in b[field]), f"{field} of {key}"
            stream = key.split("/")[-1] if "/rx/" not in key else "rx"
            with lock:
                # Units repeat their last messages while they wait (RESEND_EVERY): count each message once.
                if stream in seen and (key, h["k"], raw) not in distinct:
                    distinct.add((key, h["k"], raw))
                    seen[stream] += 1
                if stream == "measurement":
                    state["max_k"] = max(state["max_k"], h["k"])
                if stream == "clock" and b.get("last"):
                    state["last"] = True
        except Exception as e:  # noqa: BLE001 - every failure is a finding
            with lock:
                errors.append(f"{key}: {e!r}")

    sub = session.declare_subscriber("auvtb/t1/**", on_sample)
    sent = False
    deadline = time.time() + timeout
    while time.time() < deadline:
        with lock:
            k, last = state["max_k"], state["last"]
        if not sent and k >= 5:
            wrong_team = {"h": {"v": 2, "team": "zz", "src": 1, "seq": 0, "k": k, "t": 0.2 * k},
                          "b": {"id": 1, "tau": [1.0, 2.0, 3.0]}}
            late = {"h": {"v": 2, "team": "t1", "src": 1, "seq": 0, "k": 0, "t": 0.0},
                    "b": {"id": 1, "tau": [170.0, 0.0, 0.0]}}
            session.put("auvtb/t1/agent/1/command", cbor2.dumps(wrong_team))
            session.put("auvtb/t1/agent/1/command", cbor2.dumps(late))
            sent = True
        if last:
            time.sleep(1.0)
            break
        time.sleep(0.01)
    sub.undeclare()
    session.close()
    with lock:
        print(json.dumps({"seen": seen, "errors": errors[:10], "sent": sent, "last": state["last"]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
