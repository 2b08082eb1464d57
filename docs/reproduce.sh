#!/usr/bin/env bash
# Regenerates docs/REPRODUCTION.md: runs each scenario binary into
# docs/reproduction/<scenario>/ (figures, CSV, its REPORT.md part) and joins
# the parts. About three minutes after the release build, on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p generated-examples --bin s4 --bin s5 --bin s6
out=docs/reproduction
rm -rf "$out"
./target/release/s4 --out "$out/s4"
./target/release/s5 --out "$out/s5"
./target/release/s6 --out "$out/s6" --horizon-search
# The CSV files stay local: the report shows the figures.
find "$out" -name '*.csv' -delete
{
  cat docs/reproduction_header.md
  for part in s5 s6 s4; do
    echo
    cat "$out/$part/REPORT.md"
  done
} > docs/REPRODUCTION.md
echo "wrote docs/REPRODUCTION.md"
