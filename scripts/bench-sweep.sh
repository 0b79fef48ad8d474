#!/usr/bin/env bash
# Wall time of a sweep (default `scenarios/sweep-delay-jitter.toml`: 1800 points
# of the paper's push and free tail, 6 controllers × 10 delays × 10 jitters ×
# 3 seeds) on 1 thread and on every core, without figures, then with them on
# every core. Prints seconds, points per second per thread, the speed-up, and
# whether sweep.csv is byte-identical. BIN picks another build of teleop (an
# older commit's, to compare in one sitting).
#
#   scripts/bench-sweep.sh [SPEC]
#   BIN=/tmp/old/target/release/teleop scripts/bench-sweep.sh
set -euo pipefail
cd "$(dirname "$0")/.."
spec=${1:-scenarios/sweep-delay-jitter.toml}
if [ -z "${BIN:-}" ]; then
  cargo build --release -q -p teleop-launch
  bin=target/release/teleop
else
  bin=$BIN
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cores=$(nproc)
points=0
run() {
  local label=$1 threads=$2; shift 2
  local t0 t1
  t0=$(date +%s%N)
  "$bin" sweep "$spec" --threads "$threads" --force --out "$tmp/$label" "$@" >"$tmp/$label.out"
  t1=$(date +%s%N)
  echo $(( (t1 - t0) / 1000000 ))
}
one=$(run t1 1 --no-plots)
all=$(run tn "$cores" --no-plots)
plots=$(run tp "$cores")
points=$(( $(wc -l < "$tmp/tn/sweep.csv") - 1 ))
cmp -s "$tmp/t1/sweep.csv" "$tmp/tn/sweep.csv" && same=identical || same=DIFFERENT
awk -v one="$one" -v all="$all" -v plots="$plots" -v n="$cores" -v same="$same" -v p="$points" -v spec="$spec" 'BEGIN {
  printf "%s\n", spec
  printf "%d points, 1 thread:        %.2f s  (%.1f points/s/thread)\n", p, one / 1000, p / (one / 1000)
  printf "%d points, %d threads:       %.2f s  (%.1f points/s/thread)\n", p, n, all / 1000, p / (all / 1000) / n
  printf "speed-up %.2fx on %d threads (parallel efficiency %.0f%%); sweep.csv %s\n", one / all, n, 100 * one / all / n, same
  printf "with figures and sweep.html, %d threads: %.2f s\n", n, plots / 1000
}'
