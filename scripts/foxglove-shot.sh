#!/usr/bin/env bash
# The README's screenshot: docs/foxglove/teleop.json in Foxglove Studio 1.48 (the
# last open-source Foxglove app, MPL-2.0, the webpack bundle of
# @foxglove/studio-base on npm) in headless Chromium, on the paper's run.
#
#   scripts/foxglove-shot.sh [--live] [OUT.png]
#
# Recording (the default): `teleop run --mcap` of the paper's scenario (three
# processes, real time), served over HTTP to the app's remote-file source; the
# app plays it from its start for 2.3 s and pauses (a seek would show only the
# last event before it: the app backfills one message a topic). OUT defaults to
# docs/img/foxglove-paper.png.
# --live: `teleop foxglove` beside `teleop run` of the same instance, the app
# connected to it over Foxglove's WebSocket protocol before the run starts, the
# screenshot after the run ended; OUT defaults to docs/img/foxglove-live.png.
# Studio 1.48 offers only the protocol's old name, foxglove.websocket.v1, which
# the foxglove crate's server refuses (it answers to foxglove.sdk.v1, the same
# protocol renamed); the live mode serves a copy of the bundle with the name
# changed, as Lichtblick and Foxglove's own app since did.
#
# Needs node and npm, and Chromium (Debian: apt-get install chromium; or set
# CHROMIUM to its path). Not part of the tests: it takes a picture.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
here=$root/scripts/foxglove-shot
mode=recording
if [[ ${1:-} == --live ]]; then mode=live; shift; fi
if [[ $mode == live ]]; then out=${1:-$root/docs/img/foxglove-live.png}; else out=${1:-$root/docs/img/foxglove-paper.png}; fi
chromium=${CHROMIUM:-/usr/bin/chromium}
[[ -x $chromium ]] || { echo "foxglove-shot: no Chromium at $chromium (apt-get install chromium, or set CHROMIUM)" >&2; exit 2; }

(cd "$here" && npm ci --no-audit --no-fund --loglevel=error)
(cd "$root" && cargo build --release --quiet --bin teleop)
teleop=$root/target/release/teleop

work=$(mktemp -d)
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; rm -rf "$work"; }
trap cleanup EXIT
ln -s "$here/index.html" "$work/index.html"
ln -s "$here/node_modules" "$work/node_modules"
cp "$root/docs/foxglove/teleop.json" "$work/teleop.json"
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
"$here/node_modules/.bin/http-server" "$work" -a 127.0.0.1 -p "$port" -s -c-1 &
pids+=($!)
sleep 1
base=http://127.0.0.1:$port/index.html

if [[ $mode == recording ]]; then
  "$teleop" run --mcap --out "$work/run" --quiet
  ln -s "$work/run/recording.mcap" "$work/run.mcap"
  start=$(python3 -c "import json,datetime,sys; t=json.load(open(sys.argv[1]))['started_unix_ns']/1e9; print(datetime.datetime.fromtimestamp(t, datetime.timezone.utc).strftime('%Y-%m-%dT%H:%M:%S.%fZ'))" "$work/run/summary.json")
  node "$here/shot.cjs" "$base?ds=remote-file&ds.url=http://127.0.0.1:$port/run.mcap" "$out" --wait-ms 15000 --play-ms 2300
else
  mkdir -p "$work/live"
  cp -r "$here/node_modules/@foxglove/studio-base/assets/." "$work/live/"
  sed -i 's/FoxgloveClient.SUPPORTED_SUBPROTOCOL = "foxglove.websocket.v1";/FoxgloveClient.SUPPORTED_SUBPROTOCOL = "foxglove.sdk.v1";/' "$work/live/index.js"
  grep -q 'SUPPORTED_SUBPROTOCOL = "foxglove.sdk.v1"' "$work/live/index.js"
  ws_port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
  instance=fxshot$$
  "$teleop" foxglove --instance "$instance" --port "$ws_port" --rate-hz 200 &
  pids+=($!)
  sleep 1
  node "$here/shot.cjs" "$base?ds=foxglove-websocket&ds.url=ws://127.0.0.1:$ws_port&bundle=live/index.js" "$out" --wait-ms 28000 &
  shot=$!
  sleep 12
  "$teleop" run --instance "$instance" --out "$work/run" --quiet
  wait "$shot"
fi
echo "foxglove-shot: $out"
