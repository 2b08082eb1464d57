#!/usr/bin/env bash
# Repeatable instruction counts of S1's preparation and feedback: the first
# 100 closed-loop steps of the latency command under callgrind, for the RTI
# split and the advanced-step split (`--advanced-step`: the QP in
# `prepare_advanced`, a tangent step in the feedback). This valgrind rejects
# AVX-512 (and, built for this CPU without it, still stops at an illegal
# instruction), so the binary is built for the baseline x86-64 (RUSTFLAGS
# replaces .cargo/config.toml's target-cpu=native), in its own target folder.
# Prints instructions per step for each phase and its ratio to
# benches/callgrind_s1.expected; exits with 1 if a phase grew by more than
# TOLERANCE (default 2%) over it: a regression check to run by hand.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
target=${CARGO_TARGET_DIR_NOAVX512:-/tmp/target-noavx512}
steps=${STEPS:-100}
(cd "$here" && RUSTFLAGS="-C target-feature=-avx512f" CARGO_TARGET_DIR="$target" \
  cargo build --release --quiet -p generated-examples --bin latency)
out=$(mktemp -d)
count() { # label, function pattern, latency flags...
  local label=$1 pattern=$2; shift 2
  valgrind --tool=callgrind --callgrind-out-file="$out/$label" --toggle-collect="$pattern" \
    "$target/release/latency" --steps "$steps" "$@" > "$out/$label.log" 2>&1
  local total
  total=$(grep -oE 'Collected : [0-9]+' "$out/$label.log" | awk '{print $3}')
  local per=$((total / steps)) expected
  expected=$(awk -v l="$label" '$1 == l {print $2}' "$here/benches/callgrind_s1.expected")
  if [ "$steps" = 100 ] && [ -n "$expected" ]; then
    awk -v l="$label" -v t="$total" -v s="$steps" -v p="$per" -v e="$expected" -v tol="${TOLERANCE:-0.02}" \
      'BEGIN { r = p / e; printf "%s: %d instructions in %d steps, %d per step (%.3f of the expected %d)%s\n", l, t, s, p, r, e, (r > 1 + tol ? "  REGRESSION" : "") }'
    awk -v p="$per" -v e="$expected" -v tol="${TOLERANCE:-0.02}" 'BEGIN { exit !(p > e * (1 + tol)) }' && regressed=1
  else
    echo "$label: $total instructions in $steps steps, $per per step"
  fi
  return 0
}
regressed=0
count prepare '*RtiSolver*prepare*'
count feedback '*RtiSolver*feedback*'
count prepare_advanced '*RtiSolver*prepare_advanced*' --advanced-step
count feedback_advanced '*RtiSolver*feedback*' --advanced-step
exit $regressed
