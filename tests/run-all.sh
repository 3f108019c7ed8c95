#!/usr/bin/env bash
# The whole test suite: every crate's unit tests, the end-to-end CLI tests and the doc tests.
# Usage: tests/run-all.sh            (from anywhere; needs only cargo)
set -euo pipefail
cd "$(dirname "$0")/.."
# Builds are reused across clones and CI runs; override CARGO_TARGET_DIR to put them elsewhere.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/auv-testbed/target}"
echo "== cargo test --workspace (target dir $CARGO_TARGET_DIR)"
cargo test --workspace --locked
# The CAN bus suite on vcan: directly where the host has vcan, otherwise in a QEMU guest (tests/vcan/).
if [ -x tests/vcan/run-in-qemu.sh ]; then
    echo "== CAN bus suite on vcan"
    tests/vcan/run-in-qemu.sh
fi
