#!/usr/bin/env bash
# Wall time of `teleop sweep scenarios/sweep-delay-jitter.toml` (1800 points of
# the paper's scenario: 6 controllers × 10 delays × 10 jitters × 3 seeds) on 1
# thread and on every core, without figures, then with them on every core.
# Prints seconds, points per second per thread and the speed-up.
#
#   scripts/bench-sweep.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p teleop-launch
bin=target/release/teleop
spec=scenarios/sweep-delay-jitter.toml
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cores=$(nproc)
run() {
  local label=$1 threads=$2; shift 2
  local t0 t1
  t0=$(date +%s%N)
  "$bin" sweep "$spec" --threads "$threads" --force --out "$tmp/$label" "$@" >/dev/null
  t1=$(date +%s%N)
  echo $(( (t1 - t0) / 1000000 ))
}
one=$(run t1 1 --no-plots)
all=$(run tn "$cores" --no-plots)
plots=$(run tp "$cores")
cmp -s "$tmp/t1/sweep.csv" "$tmp/tn/sweep.csv" && same=identical || same=DIFFERENT
awk -v one="$one" -v all="$all" -v plots="$plots" -v n="$cores" -v same="$same" 'BEGIN {
  printf "1800 points, 1 thread:        %.2f s  (%.1f points/s/thread)\n", one / 1000, 1800 / (one / 1000)
  printf "1800 points, %d threads:       %.2f s  (%.1f points/s/thread)\n", n, all / 1000, 1800 / (all / 1000) / n
  printf "speed-up %.2fx on %d threads (parallel efficiency %.0f%%); sweep.csv %s\n", one / all, n, 100 * one / all / n, same
  printf "with figures and sweep.html, %d threads: %.2f s\n", n, plots / 1000
}'
