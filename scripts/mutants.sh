#!/usr/bin/env bash
# Mutation testing of the modules docs/mutants.md reports on (issue 34): each module's mutants run against
# its own package's tests, filtered to the module's own tests where the package's suite is too slow for one
# run per mutant. Results go to $MUTANTS_OUT/<module>/mutants.out (outcomes.json, caught/missed/timeout.txt).
#
# Usage: scripts/mutants.sh [MODULE...]     (no argument: every module; --list: the module names)
#   CARGO_MUTANTS   the cargo-mutants binary (default: cargo-mutants on PATH; cargo-mutants 27)
#   MUTANTS_OUT     output root (default: /tmp/auvtb-mutants)
#   CARGO_TARGET_DIR the build dir cargo-mutants' copies share; with it set the run must be -j 1 (two workers
#                   on one target dir race: one tests the other's build), which this script always uses.
#   MUTANTS_ARGS    extra cargo-mutants options (e.g. "--iterate" to re-test only what was not caught,
#                   "--re 'box_qp.rs:15[0-9]:'" for some lines)
set -euo pipefail
cd "$(dirname "$0")/.."
out_root="${MUTANTS_OUT:-/tmp/auvtb-mutants}"
mutants_bin="${CARGO_MUTANTS:-cargo-mutants}"
extra=()
if [ -n "${MUTANTS_ARGS:-}" ]; then eval "extra=($MUTANTS_ARGS)"; fi

# Replacements of a function's value by nalgebra constructors that do not exist for dynamic matrices
# (`DMatrix::new(1.0)`, `DVector::from(0.0)`, `DMatrix::from_iter([…])`: no `new` without sizes, no
# `From<f64>`, no `FromIterator`) never compile; cargo-mutants would spend a build on each to find it
# unviable (coupled.rs: 650 of its 817 mutants). They are left out; `cargo mutants --list` still shows them.
NEVER_COMPILES='with .*D(Matrix|Vector)::(new|from|from_iter)\('

# module  package  file[,file…]  timeout[s]  test filters (passed to the test binary)
modules() {
  cat <<'TABLE'
box_qp    auv-agents  agents/src/mpc/box_qp.rs        20  mpc::box_qp mpc::qp mpc::tests::every_solve
channel   auv-agents  agents/src/link/channel.rs      15  link::
qp        auv-agents  agents/src/mpc/qp.rs            20  mpc::qp mpc::box_qp mpc::tests::every_solve mpc::prediction
coupled   auv-agents  agents/src/game/coupled.rs      20  game::tests::centralized_nash game::tests::nash_property game::tests::two_player game::tests::failures_are_typed game::tests::best_response_from game::tests::decentralized_local_game game::lyapunov game::tests::the_accelerated a_warm_started residuals_of_a_non every_size_check the_symmetric the_weighted every_expected game::class_game
runner    auv-lockstep lockstep/src/runner.rs         20  runner::
claims    auv-testbed src/experiments/report/claims/mod.rs,src/experiments/report/claims/chapter3.rs,src/experiments/report/claims/chapter4.rs  30  report::tests::
TABLE
}

if [ "${1:-}" = --list ]; then modules | awk '{print $1, $3}'; exit 0; fi
want=("$@")
status=0
while read -r name pkg file timeout filters; do
  if [ "${#want[@]}" -gt 0 ] && [[ ! " ${want[*]} " =~ " $name " ]]; then continue; fi
  mkdir -p "$out_root/$name"
  echo "== mutants: $name ($file, $pkg lib tests: $filters)"
  files=()
  IFS=, read -r -a parts <<< "$file"
  for f in "${parts[@]}"; do files+=(-f "$f"); done
  # shellcheck disable=SC2086  # the filters are words on purpose
  nice -n 19 "$mutants_bin" mutants -p "$pkg" --test-package "$pkg" "${files[@]}" -j 1 --timeout "$timeout" \
      --exclude-re "$NEVER_COMPILES" -C --lib -o "$out_root/$name" "${extra[@]}" -- -- $filters || status=$?
  # cargo-mutants exits 2 when some mutant was missed, 3 on timeouts: a finding, reported, not a crash.
  for f in caught missed timeout unviable; do
    printf '%s %s: %s\n' "$name" "$f" "$(wc -l < "$out_root/$name/mutants.out/$f.txt" 2>/dev/null || echo 0)"
  done
done < <(modules)
exit "$status"
