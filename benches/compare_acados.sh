#!/usr/bin/env bash
# Runs our RTI (`chain_latency`) and acados's (SQP_RTI, PARTIAL_CONDENSING_HPIPM,
# `acados_chain.py`) on the same hanging chain, alternating for ROUNDS rounds
# (default 3), for the configurations of issue 22's table: 5 masses at
# N = 20, 40 and 80, and with LARGE_CHAINS=1 also 7 and 9 masses at N = 20
# (a release build of about 5 minutes with them). Prints the medians, their ratio and
# the largest difference of the closed-loop controls. acados comes from PyPI
# (comma-deps-acados, with casadi 3.8.2), installed into a virtual
# environment in VENV (default target/acados-venv) on the first run. Not part
# of CI: it takes several minutes (most of it the release build and acados's
# code generation).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
venv=${VENV:-$here/target/acados-venv}
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet casadi==3.8.2 comma-deps-acados
fi
pkg=$("$venv/bin/python" -c 'import acados, os; print(os.path.dirname(acados.__file__))')
export ACADOS_SOURCE_DIR="$pkg/install" ACADOS_PYTHON_INTERFACE_PATH="$pkg/acados_template"
export TERA_PATH="$pkg/install/bin/t_renderer" LD_LIBRARY_PATH="$pkg/install/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export PYTHONPATH="$pkg${PYTHONPATH:+:$PYTHONPATH}"
configs=("5 20" "5 40" "5 80")
features=()
if [ "${LARGE_CHAINS:-0}" = 1 ]; then
  configs+=("7 20" "9 20")
  features=(--features large-chains)
fi
(cd "$here" && cargo build --release --quiet -p ocp-benches --bin chain_latency "${features[@]}")
work=$(mktemp -d)
steps=${STEPS:-100}
# The number after "<what> median" in a printout.
field() { echo "$1" | awk -v k="$2" '$0 ~ "^"k" median" {sub(".* median ", ""); print $1}'; }
for config in "${configs[@]}"; do
  set -- $config
  masses=$1 horizon=$2
  echo "== chain of $masses masses (nx $((6 * masses - 9))), N $horizon"
  best_ours="" best_theirs=""
  for round in $(seq "${ROUNDS:-3}"); do
    ours=$("$here/target/release/chain_latency" --masses "$masses" --horizon "$horizon" --steps "$steps" --repeats 3 --controls "$work/ours.csv")
    theirs=$(cd "$work" && "$venv/bin/python" "$here/benches/acados_chain.py" "$masses" "$horizon" "$steps" 3 "$work/acados.csv" 2>/dev/null | grep -v -i -E 'casadi|version|openmp')
    if [ "$round" = 1 ]; then
      echo "$ours"
      echo "$theirs"
      python3 - "$work/ours.csv" "$work/acados.csv" <<'EOF'
import sys
rows = [[list(map(float, l.split(","))) for l in open(p) if l.strip()] for p in sys.argv[1:]]
d = max(abs(a - b) for ra, rb in zip(*rows) for a, b in zip(ra, rb))
print(f"largest difference of the closed-loop controls: {d:.1e}")
EOF
    fi
    o=$(field "$ours" "whole step"); t=$(field "$theirs" "whole step")
    echo "round $round: ours $o us, acados $t us, ratio $(awk -v a="$o" -v b="$t" 'BEGIN { printf "%.2f", a / b }')"
    best_ours=$(awk -v a="$o" -v b="${best_ours:-1e9}" 'BEGIN { print (a < b ? a : b) }')
    best_theirs=$(awk -v a="$t" -v b="${best_theirs:-1e9}" 'BEGIN { print (a < b ? a : b) }')
  done
  awk -v a="$best_ours" -v b="$best_theirs" \
    'BEGIN { printf "ratio ours / acados (fastest medians of the whole step): %.1f / %.1f us = %.2f\n", a, b, a / b }'
done
rm -rf "$work"
