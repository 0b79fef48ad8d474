#!/usr/bin/env python3
"""Issue 27, real time: the slave's outside plant at 1 kHz against the built-in
plant, alternated in one sitting. Each run is `teleop run` of a `--seconds`
scenario (the paper's, stretched) under SCHED_FIFO `--rt-priority` (as root;
elsewhere it falls back with a warning), the mirror (`teleop plant`) at the
same priority. Reported per run: the slave's wake p99 and p99.9 (µs, the
summary's), its ticks held, its `plant_late_ticks`, the seam's round trip as
the slave measures it (torque k sent -> state k + 1 published by the plant:
iceoryx2 both ways, the mirror's wake-up and step; µs) and the mirror's own
figure, tick k's instant to that state (adding the slave's wake-up and compute
before the torque); then the medians and the wake p99 ratio external /
built-in.

    cargo build --release -p teleop-launch
    python3 scripts/bench-plant-rt.py [--seconds 30] [--runs 3] [--rt-priority 80] [--plant-spin-us 0 100]
"""

import argparse
import json
import os
import pathlib
import re
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
TELEOP = os.environ.get("TELEOP_BIN", str(ROOT / "target" / "release" / "teleop"))


def one(scenario, out, instance, prio, mirror, spin_us, plant_prio):
    plant = None
    if mirror:
        plant = subprocess.Popen([TELEOP, "plant", str(scenario), "--role", "slave", "--instance", instance,
                                  "--rt-priority", str(plant_prio), "--spin-us", str(spin_us)],
                                 stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        time.sleep(0.3)
    r = subprocess.run([TELEOP, "run", str(scenario), "--instance", instance, "--out", str(out), "--force",
                        "--no-plots", "--rt-priority", str(prio)], capture_output=True, text=True)
    trip = re.search(r"plant round trip.*p50 ([\d.]+) p99 ([\d.]+) p99.9 ([\d.]+) max ([\d.]+)", r.stderr + r.stdout)
    trip = tuple(float(x) for x in trip.groups()) if trip else None
    answer = None
    if plant:
        text, _ = plant.communicate(timeout=60)
        m = re.search(r"p50 ([\d.]+) p99 ([\d.]+) p99.9 ([\d.]+) max ([\d.]+)", text)
        answer = tuple(float(x) for x in m.groups()) if m else None
    if r.returncode != 0:
        sys.exit(f"{scenario}: exit {r.returncode}: {r.stderr[-2000:]}")
    s = json.loads((out / "summary.json").read_text())
    wake = s["timing"]["slave"]["wake_latency_us"]
    return {
        "p99": wake["p99"],
        "p999": wake["p999"],
        "held": s["timing"]["slave"]["ticks_held"],
        "late": s["safety"]["slave"].get("plant_late_ticks", 0),
        "answer": answer,
        "trip": trip,
    }


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--rt-priority", type=int, default=80)
    p.add_argument("--plant-spin-us", type=int, nargs="+", default=[0],
                   help="the mirror's --spin-us; each value is a configuration of the alternation")
    p.add_argument("--plant-below", type=int, default=0,
                   help="a spinning mirror runs this many priority levels below the sides (its polling "
                        "then never keeps a side from waking)")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as d:
        d = pathlib.Path(d)
        base = f'name = "paper"\nduration_s = {args.seconds}\n'
        (d / "builtin.toml").write_text(base)
        (d / "external.toml").write_text(base + '[slave.plant]\nkind = "external"\nwait_ms = 60000.0\n')
        configs = [("built-in", "builtin.toml", False, 0)]
        configs += [(f"mirror spin {s}", "external.toml", True, s) for s in args.plant_spin_us]
        got = {c[0]: [] for c in configs}
        for i in range(args.runs):
            for j, (name, sc, mirror, spin) in enumerate(configs):
                plant_prio = args.rt_priority - (args.plant_below if spin else 0)
                r = one(d / sc, d / f"c{j}r{i}", f"benchrt{os.getpid()}{i}c{j}", args.rt_priority, mirror, spin,
                        plant_prio)
                got[name].append(r)
                a = r["answer"]
                t = r["trip"]
                extra = f"  answer p50 {a[0]:.1f} p99.9 {a[2]:.1f} max {a[3]:.1f}" if a else ""
                extra += f"  round trip p50 {t[0]:.1f} p99 {t[1]:.1f} p99.9 {t[2]:.1f} max {t[3]:.1f}" if t else ""
                print(f"run {i + 1} {name:<15} slave wake p99 {r['p99']:.1f} p99.9 {r['p999']:.1f}  "
                      f"held {r['held']}  plant_late {r['late']}{extra}", flush=True)
        base_p99 = statistics.median(x["p99"] for x in got["built-in"])
        for name, runs in got.items():
            med = statistics.median(x["p99"] for x in runs)
            line = f"{name:<15} median slave wake p99 {med:.1f} µs (ratio to built-in {med / base_p99:.3f})"
            answers = [x["answer"] for x in runs if x["answer"]]
            if answers:
                line += (f"; answer (tick instant -> state published) p50 {statistics.median(a[0] for a in answers):.1f}"
                         f" p99.9 {statistics.median(a[2] for a in answers):.1f} µs")
            trips = [x["trip"] for x in runs if x["trip"]]
            if trips:
                line += (f"; round trip (torque sent -> state published) p50 {statistics.median(t[0] for t in trips):.1f}"
                         f" p99.9 {statistics.median(t[2] for t in trips):.1f} µs, worst max {max(t[3] for t in trips):.1f}")
            if runs[0]["trip"]:
                line += f"; plant_late ticks {[x['late'] for x in runs]}"
            print(line)


if __name__ == "__main__":
    main()
