#!/usr/bin/env bash
# The whole test suite: every crate's unit tests, the end-to-end CLI tests and the doc tests.
# Usage: tests/run-all.sh            (from anywhere; needs only cargo)
set -euo pipefail
cd "$(dirname "$0")/.."
# Builds are reused across clones and CI runs; override CARGO_TARGET_DIR to put them elsewhere.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/auv-testbed/target}"
echo "== cargo test --workspace (target dir $CARGO_TARGET_DIR)"
cargo test --workspace --locked
