#!/usr/bin/env bash
# Soak measurements for BENCHMARKS.md (issue 5): `teleop soak --baseline` at
# 1 kHz and 4 kHz, without and with SCHED_FIFO, each followed by cyclictest with
# the same period, policy and priority for the same duration (three threads in
# phase, one per Teleop loop). Every run leaves its soak.json, plots and
# soak.html under OUT.
#
#   scripts/bench-soak.sh [DURATION] [OUT]     (default 10m, bench-soak/)
#   CONFIGS="1000:other:stagger" scripts/bench-soak.sh 10m   (other configurations)
#
# Each configuration takes twice DURATION (the soak, then cyclictest): 4 × 2 × 10
# min = 80 min by default. Keep the machine otherwise idle: a compile alongside
# moves every tail. SCHED_FIFO needs root or CAP_SYS_NICE; without it the run
# says so once and goes on under SCHED_OTHER (the summary records what was in
# force).
set -euo pipefail
cd "$(dirname "$0")/.."
duration=${1:-10m}
out=${2:-bench-soak}
cargo build --release -q -p teleop-launch
bin=$PWD/target/release/teleop
mkdir -p "$out"
# CONFIGS: rate:policy[:stagger] entries; the default is the four of BENCHMARKS.md.
configs=${CONFIGS:-"1000:other 1000:fifo 4000:other 4000:fifo"}
for c in $configs; do
  IFS=: read -r rate rt extra <<<"$c"
  flags=()
  [ "$rt" = fifo ] && flags+=(--rt-priority 80)
  [ "${extra:-}" = stagger ] && flags+=(--stagger)
  dir="$out/${rate}hz-$rt${extra:+-$extra}"
  rm -rf "$dir"
  echo "== ${rate} Hz, ${rt}${extra:+, $extra}, ${duration} (+ cyclictest)"
  "$bin" soak --duration "$duration" --rate "$rate" "${flags[@]}" --baseline \
    --instance "bench-$rate-$rt${extra:+-$extra}" --out "$dir" 2>"$dir.stderr" | grep -v '^results in'
done
echo "== reports: $out/*/soak.html"
