#!/usr/bin/env bash
# The whole test suite: every crate's unit tests, the end-to-end CLI tests, the distributed tests (real
# processes over Zenoh, network namespaces, a Python eclipse-zenoh client) and the doc tests.
# Usage: tests/run-all.sh            (from anywhere; installs what it needs on a fresh machine)
set -euo pipefail
cd "$(dirname "$0")/.."
# Builds are reused across clones and CI runs; override CARGO_TARGET_DIR to put them elsewhere.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/auv-testbed/target}"

# Python wire-interop client, the independent MCAP reader, rosbags (CDR and RIHS01 type hashes for the ROS 2
# checks) and websockets (the live view's client) from PyPI; iproute2 for the network-namespace test.
if ! python3 -c "import zenoh, cbor2, mcap, rosbags, websockets" 2>/dev/null; then
  echo "== installing eclipse-zenoh, cbor2, mcap, rosbags and websockets (PyPI)"
  python3 -m pip install --quiet --disable-pip-version-check "eclipse-zenoh==1.10.*" cbor2 "mcap==1.*" \
    "rosbags==0.11.*" "websockets>=14"
fi
command -v openssl >/dev/null 2>&1 || { command -v apt-get >/dev/null && apt-get install -y -qq openssl >/dev/null; } || true
command -v ip >/dev/null 2>&1 || { command -v apt-get >/dev/null && apt-get install -y -qq iproute2 >/dev/null; } || true
# Every prerequisite is required: a test that cannot run fails, it never passes by skipping. A developer
# without root (no network namespaces) may set AUVTB_ALLOW_SKIPS=1 to let such tests skip. Their own
# "skipped:" lines are test output, which cargo captures for a passing test, so the allowance itself is
# announced here, on this script's stderr, where CI's log sees it (.ci/run fails on it).
if [ "${AUVTB_ALLOW_SKIPS:-0}" = 1 ]; then
  echo "run-all: AUVTB_ALLOW_SKIPS=1: tests whose prerequisites are missing skip instead of failing" >&2
elif [ -n "${AUVTB_ALLOW_SKIPS:-}" ] && [ "$AUVTB_ALLOW_SKIPS" != 0 ]; then
  echo "run-all: AUVTB_ALLOW_SKIPS is \"$AUVTB_ALLOW_SKIPS\": set it to 1 (skips allowed) or 0 (not)" >&2
  exit 2
fi

# Every process a test starts must end with it. One left behind (a router whose `Child` was dropped without
# a kill) keeps this script's stdout open, so whoever reads it through a pipe (CI's `tee`) waits for ever:
# that was a CI timeout with every test passed. Each process of this run carries AUVTB_TEST_RUN in its
# environment; on exit, any still alive is named, killed, and fails the run.
AUVTB_TEST_RUN="$$-$(date +%s%N)"
export AUVTB_TEST_RUN
leftovers() {
  local p line
  for p in /proc/[0-9]*; do
    [ "${p#/proc/}" = "$$" ] && continue
    # A process may end while it is read, or be unreadable: that is no error here.
    { while IFS= read -r -d '' line; do
        if [ "$line" = "AUVTB_TEST_RUN=$AUVTB_TEST_RUN" ]; then echo "${p#/proc/}"; break; fi
      done < "$p/environ"; } 2>/dev/null || true
  done
}
reap() {
  local rc=$? pids
  phase_table
  # Collected in this shell: an external command in the pipeline would carry the mark and be named.
  mapfile -t pids < <(leftovers)
  if [ "${#pids[@]}" -gt 0 ]; then
    echo "run-all: tests left processes running (killed now; a test must end what it starts):" >&2
    ps -o pid=,etime=,args= -p "$(IFS=,; echo "${pids[*]}")" | cut -c1-200 >&2 || true
    kill "${pids[@]}" 2>/dev/null || true
    sleep 1
    kill -9 "${pids[@]}" 2>/dev/null || true
    [ "$rc" = 0 ] && rc=1
  fi
  exit "$rc"
}
trap reap EXIT

# Each phase's wall time, printed as it ends and again as a table at the end (the README quotes them).
PHASES=()
T_RUN=$(date +%s)
phase() {
  local name=$1 t0 rc
  shift
  t0=$(date +%s)
  "$@" || rc=$?
  PHASES+=("$(printf '%-34s %5d s' "$name" $(($(date +%s) - t0)))")
  echo "run-all: phase \"$name\": $(($(date +%s) - t0)) s"
  return "${rc:-0}"
}
phase_table() {
  [ "${#PHASES[@]}" -gt 0 ] || return 0
  echo "run-all: phase times (wall)"
  printf '  %s\n' "${PHASES[@]}"
  printf '  %-34s %5d s\n' "total" $(($(date +%s) - T_RUN))
}

echo "== cargo test --workspace (target dir $CARGO_TARGET_DIR)"
phase "build (cargo test --no-run)" cargo test --workspace --locked --no-run
phase "cargo test --workspace" cargo test --workspace --locked
# ---- The book (docs/, mdBook) -------------------------------------------------------------------------------
# tests/book.rs (in the cargo test above) checks its links offline, its config reference against the config
# types and runs its walk-through; here it is built and its Rust blocks are tested. mdBook is pinned and built
# from crates.io once into ~/.cargo/bin (≈ 300 s of CPU cold: 8 min on a busy 2-core machine), in its own
# temporary target dir so that it neither waits on nor fills the workspace's.
MDBOOK_VERSION=0.5.4
if [ "$(mdbook --version 2>/dev/null)" != "mdbook v$MDBOOK_VERSION" ]; then
    echo "== installing mdbook $MDBOOK_VERSION (crates.io)"
    phase "install mdbook" env -u CARGO_TARGET_DIR cargo install mdbook --locked --version "$MDBOOK_VERSION" \
        --no-default-features --features search
fi
echo "== mdbook build docs && mdbook test docs"
phase "mdbook build + test" sh -c 'mdbook build docs --dest-dir "$CARGO_TARGET_DIR/book" && mdbook test docs'
# ------------------------------------------------------------------------------------------------------------
# The CAN bus suite on vcan: directly where the host has vcan, otherwise in a QEMU guest (tests/vcan/).
if [ -x tests/vcan/run-in-qemu.sh ]; then
    echo "== CAN bus suite on vcan"
    phase "CAN suite (vcan, QEMU guest)" tests/vcan/run-in-qemu.sh
fi
