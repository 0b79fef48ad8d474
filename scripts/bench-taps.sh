#!/usr/bin/env bash
# A tap's cost to the run (issue 13): `teleop soak` of DURATION with 0, 1 and 8
# Python taps attached (`python -m teleop_tap --count`, each reading all four
# streams), in one sitting and alternating so that the spread between two runs
# of the same configuration shows. Prints, per soak, the wake-up latency p99 of
# each side, the channel's release-error p99 per direction, missed ticks, the
# CPU seconds of each Teleop process and of the taps, and what the taps read.
#
#   scripts/bench-taps.sh [DURATION] [OUT]     (default 60s, bench-taps/)
#   TAPS="0 8" SOAK_FLAGS="--rt-priority 80" scripts/bench-taps.sh   (other sets, SCHED_FIFO loops)
#
# Needs the Python package in a venv: .ci/run makes target/ci-venv, or
#   python3 -m venv target/ci-venv && target/ci-venv/bin/pip install './python[test]'
# Keep the machine otherwise idle.
set -euo pipefail
cd "$(dirname "$0")/.."
duration=${1:-60s}
out=${2:-bench-taps}
py=${PYTHON:-target/ci-venv/bin/python}
cargo build --release -q -p teleop-launch
bin=$PWD/target/release/teleop
mkdir -p "$out"
printf '%-8s %-14s %-14s %-15s %-15s %-8s %-22s %-8s %s\n' taps "wake p99 m/s" "wake p999 m/s" "err p99 m2s/s2m" \
  "missed m/s" "" "cpu s master/slave/ch" "taps cpu" "samples/tap"
i=0
for n in ${TAPS:-0 1 8 0 8 1}; do
  i=$((i + 1))
  inst="bench-taps-$i"
  dir="$out/$i-taps$n"
  rm -rf "$dir"
  pids=()
  for t in $(seq "$n"); do
    PYTHONPATH="$PWD/python" /usr/bin/time -f "%U %S" -o "$out/$i-tap$t.time" "$py" -m teleop_tap --instance "$inst" --count --timeout 120 \
      >/dev/null 2>"$out/$i-tap$t.err" &
    pids+=($!)
  done
  [ "$n" -gt 0 ] && sleep 3 # Python start-up: the taps wait for the run
  # shellcheck disable=SC2086
  "$bin" soak --duration "$duration" --instance "$inst" --out "$dir" ${SOAK_FLAGS:-} >/dev/null 2>"$dir.stderr"
  for p in "${pids[@]}"; do wait "$p" || true; done
  python3 - "$dir/soak.json" "$n" "$out" "$i" <<'PY'
import json, sys, glob
s = json.load(open(sys.argv[1])); n = int(sys.argv[2]); out, i = sys.argv[3], sys.argv[4]
m, sl = s["sides"]["master"], s["sides"]["slave"]
q = lambda side, k: side["wake_latency"]["quantiles"][k]
e = lambda d: s["directions"][d]["delay_error"]["quantiles"]["p99"]
cpu = lambda r: r["resources"]["cpu_s"][1]
taps_cpu, counts = 0.0, []
for t in range(1, n + 1):
    u, st = open(f"{out}/{i}-tap{t}.time").read().split()[-2:]
    taps_cpu += float(u) + float(st)
    err = open(f"{out}/{i}-tap{t}.err").read()
    counts.append(err.strip().splitlines()[-1].split("samples: ")[-1] if "samples:" in err else "none")
total = sum(sum(int(x) for x in __import__("re").findall(r": (\d+)", c)) for c in counts)
print(f"{n:<8} {q(m,'p99'):6.0f}/{q(sl,'p99'):<7.0f} {q(m,'p999'):6.0f}/{q(sl,'p999'):<7.0f} {e('m2s'):6.0f}/{e('s2m'):<8.0f} "
      f"{m['missed_ticks']:6d}/{sl['missed_ticks']:<8d} {'':8} {cpu(m):5.2f}/{cpu(sl):5.2f}/{cpu(s['channel']):<10.2f} {taps_cpu:<8.2f} "
      f"{(total // n) if n else '-'}")
PY
done
