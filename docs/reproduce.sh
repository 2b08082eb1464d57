#!/usr/bin/env bash
# Regenerates docs/REPRODUCTION.md: runs each scenario binary into
# docs/reproduction/<scenario>/ (figures, CSV, its REPORT.md part) and joins
# the parts. About three and a half minutes after the release build, on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p generated-examples --bin s4 --bin s5 --bin s6 --bin s7 --bin chapter6
out=docs/reproduction
rm -rf "$out"
./target/release/s4 --out "$out/s4"
./target/release/s5 --out "$out/s5"
./target/release/s6 --out "$out/s6" --horizon-search
./target/release/s7 --out "$out/s7" --horizon-table
./target/release/chapter6 --scenario s1 --case 1 --out "$out/s1"
./target/release/chapter6 --scenario s1 --case 2 --out "$out/s1-case2"
./target/release/chapter6 --scenario s1 --case 1 --margin 0 --out "$out/s1-margin0"
./target/release/chapter6 --scenario s1 --case 1 --margin 0 --true-state --out "$out/s1-margin0-true-state"
./target/release/chapter6 --scenario s1 --case 1 --raw-observer-odometry --out "$out/s1-raw-odometry"
./target/release/chapter6 --scenario s3 --out "$out/s3"
# Only what the report shows is kept: its figures, no CSV.
find "$out" -name '*.csv' -delete
for dir in "$out"/*/; do
  for svg in "$dir"*.svg; do
    grep -qF "$(basename "$svg")" "$dir/REPORT.md" || rm "$svg"
  done
done
{
  cat docs/reproduction_header.md
  for part in s5 s6 s7 s4 s1 s1-case2 s1-margin0 s1-margin0-true-state s1-raw-odometry s3; do
    echo
    # Each part links its figures from docs/reproduction/; this file is in docs/.
    sed 's#](\([^)]*\.svg\))#](reproduction/\1)#' "$out/$part/REPORT.md"
  done
} > docs/REPRODUCTION.md
echo "wrote docs/REPRODUCTION.md"
