#!/usr/bin/env bash
# Wall time of the real `teleop sim` command (process start, six simulations,
# CSV and JSON output), as a user sees it. Prints min / median / p90 / max over
# N runs (default 30) for one controller and for `--controller all`, without
# and with the figures and report.html (issue 12).
#
#   scripts/bench-sim-cli.sh [N]
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-30}
cargo build --release -q -p teleop-launch
bin=target/release/teleop
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
measure() {
  local label=$1; shift
  local times=()
  for _ in $(seq "$n"); do
    local t0 t1
    t0=$(date +%s%N)
    "$bin" sim "$@" --force --out "$tmp/out" >/dev/null
    t1=$(date +%s%N)
    times+=($(( (t1 - t0) / 1000 )))
  done
  printf '%s\n' "${times[@]}" | sort -n | awk -v label="$label" -v n="$n" '
    { v[NR] = $1 }
    END {
      med = (n % 2) ? v[(n + 1) / 2] : (v[n / 2] + v[n / 2 + 1]) / 2
      p90 = v[int(0.9 * n + 0.999)]
      printf "%-28s n=%d  min %.1f ms  median %.1f ms  p90 %.1f ms  max %.1f ms\n", label, n, v[1] / 1000, med / 1000, p90 / 1000, v[n] / 1000
    }'
}
measure "teleop sim --no-plots (nftsm)" --controller nftsm --no-plots
measure "teleop sim (nftsm, figures)" --controller nftsm
measure "teleop sim --controller all --no-plots" --controller all --no-plots
measure "teleop sim --controller all (figures)" --controller all
