#!/usr/bin/env python3
"""Issue 27: what an outside plant costs a virtual-clock run of the paper's
experiment (6 s, 6000 ticks a side), lockstep: the built-in plant against the
Rust mirror (`teleop plant`), the plain-Python two-link arm and MuJoCo, each
as the slave's plant. Wall time of `teleop run` from start to exit, median of
--runs; the per-tick cost of a plant is (its median - the built-in's) / 6000,
the round trip torque -> state through iceoryx2 plus the plant's own step.

    cargo build --release -p teleop-launch
    python -m venv .venv && .venv/bin/pip install './python[test]'
    .venv/bin/python scripts/bench-plant.py [--runs 7]
"""

import argparse
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
TELEOP = os.environ.get("TELEOP_BIN", str(ROOT / "target" / "release" / "teleop"))
TICKS = 6000


def timed_run(scenario, out, instance, plant_cmd):
    plant = None
    if plant_cmd:
        plant = subprocess.Popen(plant_cmd + ["--instance", instance], stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)
        time.sleep(0.3)  # the plant is up before the clock starts
    t0 = time.perf_counter()
    r = subprocess.run([TELEOP, "run", str(scenario), "--clock", "virtual", "--instance", instance, "--out",
                        str(out), "--force", "--quiet", "--no-plots"], capture_output=True)
    elapsed = time.perf_counter() - t0
    if plant:
        plant.wait(timeout=60)
    if r.returncode != 0:
        sys.exit(f"{scenario}: {r.stderr.decode()}")
    return elapsed


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--runs", type=int, default=7)
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as d:
        d = pathlib.Path(d)
        (d / "builtin.toml").write_text('name = "paper"\n')
        ext = d / "external.toml"
        ext.write_text('name = "paper"\n[slave.plant]\nkind = "external"\nwait_ms = 60000.0\n')
        py = [sys.executable, "-c", "import math,sys; from teleop_tap.plant import TwoLinkArm; "
              "TwoLinkArm(q0=(0.1*math.pi,0.12*math.pi)).run('slave', instance=sys.argv[-1])", "x"]
        cases = [
            ("built-in plant", d / "builtin.toml", None),
            ("Rust mirror (teleop plant)", ext, [TELEOP, "plant", str(ext), "--role", "slave"]),
            ("Python TwoLinkArm", ext, py),
            ("MuJoCo (teleop_tap.mujoco_plant)", ROOT / "scenarios" / "paper-mujoco.toml",
             [sys.executable, "-m", "teleop_tap.mujoco_plant", str(ROOT / "scenarios" / "paper-mujoco.toml")]),
        ]
        base = None
        print(f"| slave's plant | run wall time, median of {args.runs} (s) | per tick over the built-in (µs) |")
        print("|---|---|---|")
        for i, (name, sc, cmd) in enumerate(cases):
            times = [timed_run(sc, d / f"o{i}", f"bp{os.getpid()}x{i}", cmd) for _ in range(args.runs)]
            med = statistics.median(times)
            base = med if base is None else base
            extra = "—" if cmd is None else f"{(med - base) / TICKS * 1e6:.0f}"
            print(f"| {name} | {med:.3f} (min {min(times):.3f}, max {max(times):.3f}) | {extra} |", flush=True)


if __name__ == "__main__":
    main()
