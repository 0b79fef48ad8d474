#!/usr/bin/env bash
# Writes tests/golden/ again from the current build, after a deliberate change
# to what sim or soak produce. Review the diff of the summaries before committing.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release
T=target/release/teleop
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
$T sim --controller all --out "$work/all" >/dev/null
$T sim --controller all --profile wifi-lossy --out "$work/wifi" >/dev/null
$T soak --duration 5s --instance golden-soak --out "$work/soak" >/dev/null
python3 - "$work" <<'PY'
import hashlib, json, os, sys
work = sys.argv[1]
def h(p): return hashlib.sha256(open(p, "rb").read()).hexdigest()
for name, d in [("sim-all", "all"), ("sim-all-wifi-lossy", "wifi")]:
    out = {}
    for c in sorted(os.listdir(f"{work}/{d}")):
        base = f"{work}/{d}/{c}"
        out[c] = {"master.csv": h(f"{base}/master.csv"), "slave.csv": h(f"{base}/slave.csv"),
                  "summary": json.load(open(f"{base}/summary.json"))}
    json.dump(out, open(f"tests/golden/{name}.json", "w"), indent=1, sort_keys=True)
PY
mkdir -p tests/golden/soak-5s
cp "$work"/soak/{master,slave,channel}.tlog "$work/soak/soak.json" tests/golden/soak-5s/
echo "goldens written; git diff tests/golden"
