#!/usr/bin/env bash
# Builds the OpEn peer (../shared/peers/open-s1) and our latency command,
# runs both on S1 and S2 case 1 in the same session, and prints the medians
# and their ratio. Not part of CI: it takes a few minutes.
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
  ours=$("$here/target/release/latency" $flag --repeats 3)
  peer=$("$work/open-s1/target/release/openpeer" --scen=$scen --mode=alm --reps=3)
  ours_median=$(echo "$ours" | awk '/^whole step/ {print $3}')
  peer_median=$(echo "$peer" | awk -F'median=' '/per-step min over 3 reps/ {split($2, a, " "); print a[1]}')
  echo "== $scen case 1"
  echo "$ours"
  echo "OpEn (ALM, eps 1e-4), per-step min over 3 repeats: median ${peer_median} us"
  echo "$peer" | grep 'closed-loop cost sum' | sed 's/^ */OpEn: /'
  awk -v a="$ours_median" -v b="$peer_median" 'BEGIN { printf "ratio ours / OpEn (median whole step): %.1f\n", a / b }'
  # The advanced-step split: the QP in the preparation, a tangent step in the feedback.
  split=$("$here/target/release/latency" $flag --repeats 3 --advanced-step)
  echo "-- ours, advanced-step split"
  echo "$split"
  split_whole=$(echo "$split" | awk '/^whole step/ {print $3}')
  split_feedback=$(echo "$split" | awk '/^feedback/ {print $2}')
  awk -v a="$split_whole" -v b="$peer_median" -v f="$split_feedback" \
    'BEGIN { printf "advanced step: feedback %.1f us; ratio ours / OpEn (median whole step): %.1f\n", f, a / b }'
done
