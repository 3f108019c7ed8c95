#!/usr/bin/env bash
# Fuzz smoke: every cargo-fuzz target for a bounded number of runs (default 20000; FUZZ_RUNS overrides),
# starting from the committed corpus, which it does not modify. Needs the nightly toolchain and cargo-fuzz;
# without them it fails (exit 2) naming what is missing: a smoke that did not run must never look like one
# that passed. It is run by hand (see README.md, "Commands"), not by tests/run-all.sh, whose stable
# corpus replay needs neither.
# Usage: fuzz/smoke.sh [target...]       (from anywhere)
set -euo pipefail
cd "$(dirname "$0")"
if ! cargo +nightly --version >/dev/null 2>&1; then
    echo "fuzz smoke: cannot run: no nightly toolchain (rustup toolchain install nightly)" >&2
    exit 2
fi
if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
    echo "fuzz smoke: cannot run: no cargo-fuzz (cargo install cargo-fuzz)" >&2
    exit 2
fi
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/auv-testbed/fuzz-target}"
runs="${FUZZ_RUNS:-20000}"
targets=("$@")
[ ${#targets[@]} -gt 0 ] || mapfile -t targets < <(cargo +nightly fuzz list)
declare -A max_len=([wire]=512 [frame]=1024 [vesc]=16 [candump]=128 [bridge_config]=4096 [link_profile]=4096 [scenario]=4096 [at_reply]=1024)
nice -n 19 cargo +nightly fuzz build -a --target-dir "$CARGO_TARGET_DIR"
for t in "${targets[@]}"; do
    work="$(mktemp -d)"
    dict=()
    [ -f "dict/$t.dict" ] && dict=(-dict="$PWD/dict/$t.dict")
    # New inputs go to a scratch directory; the committed corpus is only read.
    nice -n 19 cargo +nightly fuzz run -a --target-dir "$CARGO_TARGET_DIR" "$t" "$work" "corpus/$t" -- \
        -runs="$runs" -max_len="${max_len[$t]:-4096}" -timeout=10 "${dict[@]}" -print_final_stats=1 2>"$work.log" ||
        { tail -n 40 "$work.log"; echo "fuzz smoke: $t FAILED (crash input under fuzz/artifacts/$t/)"; exit 1; }
    echo "fuzz smoke: $t ok ($(grep -o 'stat::number_of_executed_units: *[0-9]*' "$work.log" | grep -o '[0-9]*$') runs)"
    rm -rf "$work" "$work.log"
done
echo "fuzz smoke: ${#targets[@]} targets passed"
