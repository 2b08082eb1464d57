#!/usr/bin/env bash
# Compares two builds of the latency command on this noisy machine:
#   bash benches/ab_latency.sh OLD_BINARY NEW_BINARY [ROUNDS]   (extra flags in LATENCY_FLAGS, e.g. --s2)
# Runs them alternately for ROUNDS rounds (default 4), each with
# `--repeats 3`, and prints per binary the least of its rounds' medians of
# preparation, feedback and whole step, then every round's whole-step
# median. The least of several alternating rounds passes over the bursts in
# which a neighbour doubles every time; a difference smaller than the
# spread of the rounds is not one. Build the old binary from a worktree,
# e.g. `git worktree add /tmp/old REV && (cd /tmp/old && CARGO_TARGET_DIR=/tmp/target-old
# cargo build --release -p generated-examples --bin latency)`.
set -euo pipefail
a=$1; b=$2; rounds=${3:-4}
for _ in $(seq "$rounds"); do
  for bin in "$a" "$b"; do
    # shellcheck disable=SC2086
    "$bin" --repeats 3 ${LATENCY_FLAGS:-} | awk -v bin="$bin" '
      /^preparation/ { p = $2 } /^feedback/ { f = $2 } /^whole step/ { w = $3 }
      END { print bin, p, f, w }'
  done
done | awk '
  { n[$1]++; all[$1] = all[$1] " " $4
    for (i = 2; i <= 4; i++) if (!(($1, i) in m) || $i < m[$1, i]) m[$1, i] = $i }
  END { for (bin in n) printf "%s: least median preparation %s, feedback %s, whole step %s us; whole step per round:%s\n",
          bin, m[bin, 2], m[bin, 3], m[bin, 4], all[bin] }'
