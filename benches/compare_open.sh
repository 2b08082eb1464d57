#!/usr/bin/env bash
# Builds the OpEn peer (../shared/peers/open-s1) and our latency command,
# runs both on S1 and S2 case 1 in the same session, and prints the medians
# and their ratio. The machine is shared and noisy: the two alternate for
# ROUNDS rounds (default 3), each printing its medians and ratio, and the
# summary is the median of the rounds' ratios and the ratio of the fastest
# medians. Not part of CI: it takes a few minutes.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
peer_src="$here/../shared/peers/open-s1"
work=$(mktemp -d)
cp -r "$peer_src" "$work/open-s1"   # shared/ may be read-only
chmod -R u+w "$work/open-s1"
(cd "$work/open-s1" && cargo build --release --quiet)
(cd "$here" && cargo build --release --quiet -p generated-examples --bin latency)
for scen in S1 S2; do
  flag=""; [ "$scen" = S2 ] && flag="--s2"
  ratios=(); ours_best=""; peer_best=""
  for round in $(seq "${ROUNDS:-3}"); do
    ours=$("$here/target/release/latency" $flag --repeats 3)
    peer=$("$work/open-s1/target/release/openpeer" --scen=$scen --mode=alm --reps=3)
    ours_median=$(echo "$ours" | awk '/^whole step/ {print $3}')
    peer_median=$(echo "$peer" | awk -F'median=' '/per-step min over 3 reps/ {split($2, a, " "); print a[1]}')
    if [ "$round" = 1 ]; then
      echo "== $scen case 1"
      echo "$ours"
      echo "OpEn (ALM, eps 1e-4), per-step min over 3 repeats: median ${peer_median} us"
      echo "$peer" | grep 'per-step min over 3 reps' | sed 's/^ */OpEn: /'
      echo "$peer" | grep 'closed-loop cost sum' | sed 's/^ */OpEn: /'
    fi
    ratio=$(awk -v a="$ours_median" -v b="$peer_median" 'BEGIN { printf "%.2f", a / b }')
    echo "round $round: ours ${ours_median} us, OpEn ${peer_median} us, ratio $ratio"
    ratios+=("$ratio")
    ours_best=$(awk -v a="$ours_median" -v b="${ours_best:-1e9}" 'BEGIN { print (a < b ? a : b) }')
    peer_best=$(awk -v a="$peer_median" -v b="${peer_best:-1e9}" 'BEGIN { print (a < b ? a : b) }')
  done
  mid=$(printf '%s\n' "${ratios[@]}" | sort -g | awk '{a[NR] = $1} END {print a[int((NR + 1) / 2)]}')
  awk -v m="$mid" -v a="$ours_best" -v b="$peer_best" \
    'BEGIN { printf "ratio ours / OpEn (median whole step): median over the rounds %.2f; fastest medians %.1f / %.1f us = %.2f\n", m, a, b, a / b }'
  peer_median=$peer_best
  # The advanced-step split: the QP in the preparation, a tangent step in the feedback.
  split=$("$here/target/release/latency" $flag --repeats 3 --advanced-step)
  echo "-- ours, advanced-step split"
  echo "$split"
  split_whole=$(echo "$split" | awk '/^whole step/ {print $3}')
  split_feedback=$(echo "$split" | awk '/^feedback/ {print $2}')
  awk -v a="$split_whole" -v b="$peer_median" -v f="$split_feedback" \
    'BEGIN { printf "advanced step: feedback %.1f us; ratio ours / OpEn (median whole step): %.1f\n", f, a / b }'
  # The first step's QP starts cold; with --warm-up the first step's problem
  # is solved before the loop, as a controller does before its first deadline.
  echo "-- ours, with --warm-up"
  "$here/target/release/latency" $flag --repeats 3 --warm-up | grep -E '^whole step|^worst|^warm-up|^closed-loop'
done
