#!/usr/bin/env bash
# Exact real time (issue 23) for BENCHMARKS.md: in one sitting, ROUNDS rounds
# (default 3) of `teleop soak --baseline` at 1 kHz and 4 kHz, SCHED_OTHER and
# SCHED_FIFO:80, the four configurations alternated within each round, every
# soak followed by cyclictest with the same period, policy and priority. Then
# the paper's 6 s scenario in real time (SCHED_FIFO) against `teleop sim`.
# Prints one table row per soak and a summary per configuration (medians over
# the rounds).
#
#   scripts/bench-realtime.sh [DURATION] [OUT]      (default 60s, bench-realtime/)
#   ROUNDS=5 scripts/bench-realtime.sh 60s
#
# 4 configurations × ROUNDS × 2 × DURATION: 24 min by default. Keep the machine
# otherwise idle. SCHED_FIFO needs root or CAP_SYS_NICE.
set -euo pipefail
cd "$(dirname "$0")/.."
duration=${1:-60s}
out=${2:-bench-realtime}
rounds=${ROUNDS:-3}
cargo build --release -q -p teleop-launch
bin=$PWD/target/release/teleop
mkdir -p "$out"
for round in $(seq 1 "$rounds"); do
  for c in 1000:other 1000:fifo 4000:other 4000:fifo; do
    IFS=: read -r rate rt <<<"$c"
    flags=()
    [ "$rt" = fifo ] && flags+=(--rt-priority 80)
    dir="$out/r$round-${rate}hz-$rt"
    rm -rf "$dir"
    echo "== round $round: ${rate} Hz, ${rt}, ${duration} (+ cyclictest)" >&2
    # The verdict is read from soak.json below; a failed one must not stop the sitting.
    "$bin" soak --duration "$duration" --rate "$rate" "${flags[@]}" --baseline \
      --instance "bench-rt-$rate-$rt" --out "$dir" >"$dir.stdout" 2>"$dir.stderr" || true
  done
done
# The paper's 6 s scenario in real time against the simulation.
"$bin" sim --out "$out/paper-sim" --force >/dev/null 2>&1
"$bin" run --rt-priority 80 --instance bench-rt-paper --out "$out/paper-run" --force >/dev/null 2>&1 || true
python3 - "$out" "$rounds" <<'EOF'
import csv, json, statistics, sys, os
out, rounds = sys.argv[1], int(sys.argv[2])
rows = []
print("| round | config | held / M (master, slave) | cyclictest late / M | ratio (worse side) | on time (master, slave) | channel error p99 (µs) | cyclictest p99 (µs) | stall episodes (shared) | cyclictest episodes (together) | periodic | verdict |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|")
for r in range(1, rounds + 1):
    for c in ["1000hz-other", "1000hz-fifo", "4000hz-other", "4000hz-fifo"]:
        p = os.path.join(out, f"r{r}-{c}", "soak.json")
        if not os.path.exists(p):
            continue
        j = json.load(open(p))
        held = [j["sides"][s]["missed_per_million"] for s in ("master", "slave")]
        b = j.get("baseline", {}).get("cyclictest", {})
        late = b.get("late_by_a_period_per_million", float("nan"))
        ratio = max(held) / late if late else float("inf") if max(held) > 0 else 0.0
        t = j.get("timeliness") or {}
        on = [t.get(s, {}).get("on_time_fraction", float("nan")) for s in ("master", "slave")]
        err = max(j["directions"][d]["delay_error"]["quantiles"]["p99"] for d in ("m2s", "s2m"))
        st = j.get("stalls", {})
        per = ", ".join(f'{x["grid_ms"]:.0f} ms' for x in st.get("periodic", [])) or "none"
        v = j.get("verdict", {})
        ce = b.get("late_episodes") or {}
        rows.append((c, max(held), late, ratio, min(on), err, b.get("p99", float("nan")), st.get("shared", 0), ce.get("together", float("nan"))))
        print(f"| {r} | {c} | {held[0]:.0f}, {held[1]:.0f} | {late:.0f} | {ratio:.2f} | {on[0]:.5f}, {on[1]:.5f} | {err:.0f} | {b.get('p99', float('nan')):.0f} | {st.get('count', 0)} ({st.get('shared', 0)}) | {ce.get('count', '-')} ({ce.get('together', '-')}) | {per} | {'pass' if v.get('pass') else 'FAIL'} |")
print()
print("| config | median held / M (worse side) | median cyclictest late / M | median ratio | worst on time | median channel error p99 ÷ cyclictest p99 | shared stalls, cyclictest together (sums) |")
print("|---|---|---|---|---|---|---|")
for c in ["1000hz-other", "1000hz-fifo", "4000hz-other", "4000hz-fifo"]:
    x = [r for r in rows if r[0] == c]
    if not x:
        continue
    med = lambda i: statistics.median(r[i] for r in x)
    print(f"| {c} | {med(1):.0f} | {med(2):.0f} | {med(3):.2f} | {min(r[4] for r in x):.5f} | {statistics.median(r[5] / r[6] for r in x):.2f} | {sum(r[7] for r in x)}, {sum(r[8] for r in x)} |")
# Paper scenario: max |dq| against the simulation, and whether a tick held.
def q(path):
    with open(path) as f:
        return [(float(r["q1"]), float(r["q2"]), r["held"]) for r in csv.DictReader(f)]
try:
    s = json.load(open(os.path.join(out, "paper-run", "summary.json")))
    held = sum(s["timing"][x]["ticks_held"] for x in ("master", "slave"))
    on = [s["timing"][x]["timeliness"]["on_time_fraction"] for x in ("master", "slave")]
    worst = 0.0
    for side in ("master", "slave"):
        a, b = q(os.path.join(out, "paper-sim", f"{side}.csv")), q(os.path.join(out, "paper-run", f"{side}.csv"))
        worst = max([worst] + [max(abs(x[0] - y[0]), abs(x[1] - y[1])) for x, y in zip(a, b)])
    print(f"\npaper 6 s, SCHED_FIFO:80: held ticks {held}, on time {on[0]:.5f} / {on[1]:.5f}, max |q_run - q_sim| = {worst:.3g} rad")
except (OSError, KeyError) as e:
    print(f"\npaper run: {e}")
EOF
