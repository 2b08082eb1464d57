#!/usr/bin/env bash
# Repeatable instruction counts of S1's preparation and feedback: the first
# 20 closed-loop steps of the latency command under callgrind. This
# valgrind rejects AVX-512, so the binary is built without it, in its own
# target folder. Prints instructions per step for each phase.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
target=${CARGO_TARGET_DIR_NOAVX512:-/tmp/target-noavx512}
steps=${STEPS:-20}
(cd "$here" && RUSTFLAGS="-C target-feature=-avx512f" CARGO_TARGET_DIR="$target" \
  cargo build --release --quiet -p generated-examples --bin latency)
out=$(mktemp -d)
for phase in prepare feedback; do
  valgrind --tool=callgrind --callgrind-out-file="$out/$phase" --toggle-collect="*RtiSolver*$phase*" \
    "$target/release/latency" --steps "$steps" > "$out/$phase.log" 2>&1
  total=$(grep -oE 'Collected : [0-9]+' "$out/$phase.log" | awk '{print $3}')
  echo "$phase: $total instructions in $steps steps, $((total / steps)) per step"
done
