#!/usr/bin/env bash
# Runtime measurements for BENCHMARKS.md (issue 3): loop wake latency beside
# cyclictest run back to back with the same policy and period, the channel's
# achieved-delay error, forwarding latency at zero delay, CPU per process.
#
#   scripts/bench-runtime.sh [SECONDS]       (default 30 s per run)
#
# Needs cyclictest (Debian: apt-get install rt-tests) for the baseline; without
# it the Teleop figures are still printed.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-30}
cargo build --release -q -p teleop-launch
bin=$PWD/target/release/teleop
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
printf 'name = "bench"\nduration_s = %s\n' "$secs" > "$tmp/bench.toml"

echo "== teleop run, paper delays (0.6 s), ${secs} s at 1 kHz, SCHED_OTHER"
"$bin" run "$tmp/bench.toml" --instance bench-rt --out "$tmp/rt" 2>/dev/null | sed -n '/^process/,$p'
echo "== teleop run, zero delay"
"$bin" run "$tmp/bench.toml" --instance bench-zero --tm 0 --ts 0 --out "$tmp/zero" 2>/dev/null >/dev/null

cyc=""; cyc3=""
if command -v cyclictest >/dev/null; then
  echo "== cyclictest, SCHED_OTHER, 1000 us period, ${secs} s, back to back: 1 thread, then 3 threads in phase"
  cyclictest --policy=other -t1 -i1000 -l $((secs * 1000)) -q -h 20000 > "$tmp/cyclic.txt" 2>/dev/null || true
  # Teleop wakes three loops at the same instants (master, slave, and the channel's
  # releases, due on tick boundaries): the like-for-like baseline is three
  # cyclictest threads with the same period and no phase distance.
  cyclictest --policy=other -t3 -d0 -i1000 -l $((secs * 1000)) -q -h 20000 > "$tmp/cyclic3.txt" 2>/dev/null || true
  cyc="$tmp/cyclic.txt"; cyc3="$tmp/cyclic3.txt"
else
  echo "cyclictest not found: apt-get install rt-tests (continuing without the baseline)"
fi

python3 - "$tmp/rt/summary.json" "$tmp/zero/summary.json" "$cyc" "$cyc3" <<'PY'
import json, sys
rt = json.load(open(sys.argv[1])); zero = json.load(open(sys.argv[2]))
def cyclic(path):
    if not path: return None
    hist = {}; total = 0; maxv = None
    for line in open(path):
        if line.startswith('#'):
            if 'Max Latencies' in line: maxv = max(int(x) for x in line.split(':')[1].split())
            continue
        parts = line.split()
        if len(parts) >= 2 and parts[0].isdigit():
            n = sum(int(x) for x in parts[1:]); hist[int(parts[0])] = n; total += n
    if not total: return None
    def pct(q):
        acc = 0
        for us in sorted(hist):
            acc += hist[us]
            if acc >= q * total: return us
        return max(hist)
    return {'p50': pct(0.5), 'p99': pct(0.99), 'p999': pct(0.999), 'max': maxv, 'count': total}
c = cyclic(sys.argv[3]); c3 = cyclic(sys.argv[4])
print("\nwake latency (us)      p50     p99   p99.9     max     held   cpu%")
for p in ['master', 'slave']:
    t = rt['timing'][p]; w = t['wake_latency_us']
    print(f"{p:<18} {w['p50']:7.1f} {w['p99']:7.1f} {w['p999']:7.1f} {w['max']:7.1f} {t['ticks_held']:8d} {t['cpu_percent']:6.2f}")
for name, cc in [('cyclictest -t1', c), ('cyclictest -t3 -d0', c3)]:
    if not cc: continue
    print(f"{name:<18} {cc['p50']:7.1f} {cc['p99']:7.1f} {cc['p999']:7.1f} {cc['max']:7.1f}")
    for p in ['master', 'slave']:
        print(f"  {p} p99 / {name} p99 = {rt['timing'][p]['wake_latency_us']['p99'] / max(cc['p99'], 1):.2f}")
print(f"channel cpu% {rt['timing']['channel']['cpu_percent']:.2f}")
for d in ['m2s', 's2m']:
    e = rt['channel'][d]['delay_error_us']
    print(f"channel {d} delay error (us): p50 {e['p50']:.1f} p99 {e['p99']:.1f} max {e['max']:.1f}  lost {rt['channel'][d]['lost']}")
for d in ['m2s', 's2m']:
    f = zero['channel'][d]['publish_to_release_us']
    print(f"zero delay {d} forwarding latency (us): p50 {f['p50']:.1f} p99 {f['p99']:.1f} max {f['max']:.1f}")
PY
