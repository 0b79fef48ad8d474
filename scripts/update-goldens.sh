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
# Issue 24's goldens: the paper command, a sweep, and a short run in virtual time
# (its logs, for `teleop report`, and what it wrote).
$T paper --out "$work/paper" >/dev/null
cp tests/golden/sweep/spec.toml "$work/sweep-spec.toml"
$T sweep "$work/sweep-spec.toml" --out "$work/sweep" >/dev/null
mkdir -p tests/golden/run-virtual
cp tests/golden/run-virtual/scenario.toml "$work/run.toml"
$T run "$work/run.toml" --clock virtual --profile wifi-lossy --instance golden-run --out "$work/run" >/dev/null
cp "$work"/run/{master,slave,channel}.tlog "$work/run/process.json" tests/golden/run-virtual/
python3 - "$work" <<'PY'
import hashlib, json, os, sys
work = sys.argv[1]
def h(p): return hashlib.sha256(open(p, "rb").read()).hexdigest()
def files(d, skip):
    out = {}
    for root, _, names in os.walk(d):
        for n in names:
            rel = os.path.relpath(os.path.join(root, n), d)
            if rel not in skip and os.path.basename(rel) not in skip:
                out[rel] = h(os.path.join(root, n))
    return dict(sorted(out.items()))
def without(j, keys):
    return {k: v for k, v in j.items() if k not in keys}
# paper: every file's hash but the summaries and sim.json (they hold the run id),
# which are kept whole without it.
paper = {"files": {k: v for k, v in files(f"{work}/paper", {"summary.json", "sim.json"}).items()
                   if k != "report.html"},
         "summaries": {c: without(json.load(open(f"{work}/paper/{c}/summary.json")), {"run_id"})
                       for c in sorted(os.listdir(f"{work}/paper")) if os.path.isdir(f"{work}/paper/{c}")},
         "sim": without(json.load(open(f"{work}/paper/sim.json")), {"run_id"})}
json.dump(paper, open("tests/golden/paper.json", "w"), indent=1, sort_keys=True)
# sweep: every file's hash but sweep-source.json (it names the spec's directory).
sweep = {"files": files(f"{work}/sweep", {"sweep-source.json"}),
         "identity": json.load(open(f"{work}/sweep/sweep-source.json"))["identity"]}
json.dump(sweep, open("tests/golden/sweep/golden.json", "w"), indent=1, sort_keys=True)
# run in virtual time: what it wrote (the logs are kept beside it), and its summary
# without what depends on the wall clock and the instance.
run = {"files": files(f"{work}/run", {"summary.json", "launch.log", "process.json", "master.tlog",
                                       "slave.tlog", "channel.tlog", "report.html"}),
       "summary": json.load(open(f"{work}/run/summary.json"))}
json.dump(run, open("tests/golden/run-virtual/golden.json", "w"), indent=1, sort_keys=True)
PY
# tests/golden/hosts/ is recorded by hand (it needs two network namespaces, as
# tests/hosts.rs makes them): a 1.5 s run of hosts/master-host/scenario.toml with
# `--role master --link golden-hosts --no-plots --listen tcp/ADDR:7447` in one and
# `--role slave ... --connect tcp/ADDR:7447` in the other; keep each host's logs,
# process.json, bridge.json, scenario.toml and profiles.json, then write
# hosts/golden.json from `teleop merge` of a copy (every file's SHA-256 but
# summary.json, launch.log and report.html; summary.json whole).
echo "goldens written; git diff tests/golden"
