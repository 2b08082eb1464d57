#!/usr/bin/env bash
# Repeatable instruction counts of S1's preparation and feedback: the first
# 20 closed-loop steps of the latency command under callgrind, for the RTI
# split and the advanced-step split (`--advanced-step`: the QP in
# `prepare_advanced`, a tangent step in the feedback). This valgrind rejects
# AVX-512, so the binary is built without it, in its own target folder.
# Prints instructions per step for each phase.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
target=${CARGO_TARGET_DIR_NOAVX512:-/tmp/target-noavx512}
steps=${STEPS:-20}
(cd "$here" && RUSTFLAGS="-C target-feature=-avx512f" CARGO_TARGET_DIR="$target" \
  cargo build --release --quiet -p generated-examples --bin latency)
out=$(mktemp -d)
count() { # label, function pattern, latency flags...
  local label=$1 pattern=$2; shift 2
  valgrind --tool=callgrind --callgrind-out-file="$out/$label" --toggle-collect="$pattern" \
    "$target/release/latency" --steps "$steps" "$@" > "$out/$label.log" 2>&1
  local total
  total=$(grep -oE 'Collected : [0-9]+' "$out/$label.log" | awk '{print $3}')
  echo "$label: $total instructions in $steps steps, $((total / steps)) per step"
}
count prepare '*RtiSolver*prepare*'
count feedback '*RtiSolver*feedback*'
count prepare_advanced '*RtiSolver*prepare_advanced*' --advanced-step
count feedback_advanced '*RtiSolver*feedback*' --advanced-step
