#!/usr/bin/env bash
# Issue 14's measurement: a run across two hosts (two network namespaces
# joined by a veth pair, the master host in one, the slave host in the other,
# over Zenoh) beside the same scenario on one host, both at zero target delay
# (every sample released as soon as it arrives), so the difference is what the
# hosts' network and the two bridges add. Needs root.
#
#   DURATION_S=600 scripts/bench-hosts.sh      # default 60
#   ACROSS_ONLY=1 DURATION_S=600 scripts/bench-hosts.sh   # the soak across hosts alone
#   FLOOR_ONLY=1 scripts/bench-hosts.sh        # Zenoh's own floor alone
#   MODES="tls" DURATION_S=600 ACROSS_ONLY=1 scripts/bench-hosts.sh   # mutual TLS alone
#
# The run across hosts goes once per mode of MODES (default "insecure tls
# quic"): plain TCP (--insecure), mutual TLS over TCP (--keys, tls/, the
# default; Zenoh's TLS link as patched in vendor/zenoh-link-tls) and over QUIC
# (--keys, quic/), one after the other in the same sitting, each with its own
# summary. REPEAT=N goes through the modes N times (mode-1, mode-2, ...).
#
# First, the floor (FLOOR_S seconds each, default 20): `zenoh_floor` (bridge/examples)
# echoing a 113-byte sample at 1 kHz across the same veth over plain TCP, over
# Zenoh with its default runtime and transport, over Zenoh with one runtime
# thread and the low-latency transport, and as the bridge runs it (the same,
# receiving in a callback on Zenoh's thread).
#
# Prints, per direction, the achieved delay (the sender's tick time to the
# receiving channel's release, p50/p99/max, µs) on one host and across hosts,
# each bridge's one-way time (publish to receipt at the other bridge), the
# clock offset estimate, samples sent/received, and each bridge's CPU.
set -euo pipefail
cd "$(dirname "$0")/.."
DURATION_S="${DURATION_S:-60}"
OUT="${OUT:-bench-hosts}"
cargo build --release -q -p teleop-launch
T="$PWD/target/release/teleop"
rm -rf "$OUT"; mkdir -p "$OUT"
cat > "$OUT/zero.toml" <<TOML
name = "zero-delay"
duration_s = $DURATION_S
[network]
m2s = "as-is"
s2m = "as-is"
TOML
M=teleop-bm$$; S=teleop-bs$$
cleanup() { ip netns del "$M" 2>/dev/null || true; ip netns del "$S" 2>/dev/null || true; }
trap cleanup EXIT
ip netns add "$M"; ip netns add "$S"
ip link add bm$$ type veth peer name bs$$
ip link set bm$$ netns "$M"; ip link set bs$$ netns "$S"
ip -n "$M" addr add 10.201.15.1/24 dev bm$$; ip -n "$S" addr add 10.201.15.2/24 dev bs$$
for ns in "$M" "$S"; do ip -n "$ns" link set lo up; done
ip -n "$M" link set bm$$ up; ip -n "$S" link set bs$$ up

FLOOR_S="${FLOOR_S:-20}"
if [ -z "${ACROSS_ONLY:-}" ]; then
  cargo build --release -q -p teleop-bridge --example zenoh_floor
  F="$PWD/target/release/examples/zenoh_floor"
  floor() { # label, echo command, ping command, extra flags, environment
    echo "== floor: $1, ${FLOOR_S} s"
    ip netns exec "$S" env $5 "$F" "$2" --listen tcp/10.201.15.2:7449 $4 > "$OUT/echo.log" 2>&1 &
    local pe=$!
    sleep 1
    ip netns exec "$M" env $5 "$F" "$3" --connect tcp/10.201.15.2:7449 --seconds "$FLOOR_S" $4
    wait $pe; cat "$OUT/echo.log"
  }
  floor "plain TCP" tcp-echo tcp-ping "" ""
  floor "Zenoh, default runtime and transport" echo ping "" ""
  RT1="ZENOH_RUNTIME=(rx:(handover:app),acc:(handover:app),tx:(handover:app),net:(handover:app),app:(worker_threads:1))"
  floor "Zenoh, one runtime thread and the low-latency transport, FIFO receiver" echo ping --lowlatency "$RT1"
  floor "Zenoh as the bridge runs it: the same, the echo receiving in a callback" echo ping \
    "--lowlatency --callback" "$RT1"
fi
[ -n "${FLOOR_ONLY:-}" ] && exit 0
if [ -z "${ACROSS_ONLY:-}" ]; then
  echo "== one host, zero delay, ${DURATION_S} s"
  "$T" run "$OUT/zero.toml" --instance bench-same --out "$OUT/same" --quiet --no-plots > "$OUT/same.log" 2>&1
fi
MODES="${MODES:-insecure tls quic}"
REPEAT="${REPEAT:-1}"
"$T" keys init "$OUT/keys" --link bench --days 2 > /dev/null
RUNS=""
for r in $(seq 1 "$REPEAT"); do for m in $MODES; do
  if [ "$REPEAT" = 1 ]; then RUNS="$RUNS $m"; else RUNS="$RUNS $m-$r"; fi
done; done
for mode in $RUNS; do
  case "${mode%-*}" in
    insecure) how="--insecure"; scheme=tcp ;;
    tls) how="--keys $OUT/keys"; scheme=tls ;;
    quic) how="--keys $OUT/keys"; scheme=quic ;;
    *) echo "MODES: $mode: allowed: insecure, tls, quic" >&2; exit 2 ;;
  esac
  echo "== across two namespaces over Zenoh ($mode), zero target delay, ${DURATION_S} s"
  ip netns exec "$M" "$T" run "$OUT/zero.toml" --role master --listen "$scheme/10.201.15.1:7447" --link bench $how \
    --instance bench-m --out "$OUT/master-host-$mode" --quiet --no-plots > "$OUT/master-host-$mode.log" 2>&1 &
  PM=$!
  ip netns exec "$S" "$T" run "$OUT/zero.toml" --role slave --connect "$scheme/10.201.15.1:7447" --link bench $how \
    --instance bench-s --out "$OUT/slave-host-$mode" --quiet --no-plots > "$OUT/slave-host-$mode.log" 2>&1
  wait $PM
done
python3 - "$OUT" $RUNS <<'PY'
import json, os, sys
out = sys.argv[1]
for mode in sys.argv[2:]:
  print(f"==== {mode}")
  across = json.load(open(f"{out}/master-host-{mode}/summary.json"))
  same = json.load(open(f"{out}/same/summary.json")) if os.path.exists(f"{out}/same/summary.json") else None
  def delay(s, d):
      q = s["network"][d]["segments"][0]["achieved"]["delay_ms"]
      return {k: q[k] * 1000 for k in ("p50", "p99", "max")}, q["count"]
  print(f"outcome: one host {same['outcome'] if same else '-'}, across {across['outcome']}")
  print("achieved delay, tick time to release at the receiving channel (µs):")
  print(f"{'dir':4} {'where':10} {'p50':>9} {'p99':>9} {'max':>9} {'samples':>8}")
  for d in ("m2s", "s2m"):
      for name, s in (("one host", same), ("across", across)):
          if s is None:
              continue
          q, n = delay(s, d)
          print(f"{d:4} {name:10} {q['p50']:9.1f} {q['p99']:9.1f} {q['max']:9.1f} {n:8}")
      if same:
          a, _ = delay(across, d); o, _ = delay(same, d)
          print(f"{d:4} {'added':10} {a['p50']-o['p50']:9.1f} {a['p99']-o['p99']:9.1f}")
  h = across["hosts"]
  c = h["clock"]
  print(f"clock offset master-slave {c['master_minus_slave_ns']/1e3:.1f} µs ± {c['uncertainty_ns']/1e3:.1f} µs "
        f"(least round trip {c['round_trip_ns']/1e3:.1f} µs of {c['exchanges']})")
  for role in ("master", "slave"):
      b = h["bridges"][role]
      q = b["one_way_us"]
      print(f"{role} host bridge: sent {b['sent']} received {b['received']} seq gaps {b['seq_gaps']} "
            f"one-way (other side's publish to receipt here) p50 {q['p50']:.1f} p99 {q['p99']:.1f} max {q['max']:.1f} µs; "
            f"cpu {b['cpu_percent']:.2f} % of a core; refused {b.get('refused')}")
  for d in ("m2s", "s2m"):
      ch = across["channel"][d]
      print(f"{d}: lost in transport {ch.get('lost_in_transport')}, held by sender {ch.get('held_by_sender')}")
PY
