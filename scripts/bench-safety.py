#!/usr/bin/env python3
"""Safety measurements for BENCHMARKS.md (issue 10), on the real binaries in
real time:

1. detection latency over 100 blackouts at 1 kHz (50 each direction, 100 ms
   each, in one 42 s run): from the freshest sample's due time to the side
   having declared its link lost, on the tick clock and on the wall clock;
2. time to safe state after SIGKILL of each process: from the kill (this
   script's CLOCK_MONOTONIC) to each survivor's link_lost tick having run;
3. restart-to-tracking: from the kill to the restarted side (or, for the
   channel, both sides) tracking again.

    cargo build --release && python3 scripts/bench-safety.py [--runs N]

Prints a Markdown table. Needs only the teleop binary.
"""

import argparse
import json
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time

TELEOP = os.path.join(os.path.dirname(__file__), "..", "target", "release", "teleop")


def pct(xs, p):
    xs = sorted(xs)
    if not xs:
        return float("nan")
    i = min(len(xs) - 1, max(0, int(round(p / 100.0 * (len(xs) - 1)))))
    return xs[i]


def run(scenario_text, tag, act=None):
    d = tempfile.mkdtemp(prefix=f"teleop-bench-{tag}-")
    sc = os.path.join(d, "s.toml")
    with open(sc, "w") as f:
        f.write(scenario_text)
    out = os.path.join(d, "run")
    p = subprocess.Popen(
        [TELEOP, "run", sc, "--instance", f"bench-{tag}-{os.getpid()}", "--out", out],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    pids, epoch_ns, kill_ns = {}, None, None
    for line in p.stderr:
        m = re.match(r"\[launch\] (master|slave|channel) pid (\d+)", line)
        if m and m.group(1) not in pids:
            pids[m.group(1)] = int(m.group(2))
        m = re.match(r"\[launch\] start: tick 0 at CLOCK_MONOTONIC (\d+) ns", line)
        if m:
            epoch_ns = int(m.group(1))
            if act:
                # Act 2 s into the run.
                time.sleep(max(0.0, (epoch_ns + 2_000_000_000 - time.monotonic_ns()) / 1e9))
                kill_ns = act(pids)
    p.wait()
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f), epoch_ns, kill_ns


BASE = 'name = "bench"\n[network]\ntm_s = 0.1\nts_s = 0.1\n'


def blackouts():
    faults = ""
    for i in range(100):
        faults += (
            f'[[faults]]\nat_s = {1.0 + 0.4 * i:.1f}\nkind = "blackout"\nduration_s = 0.1\n'
            f'target = "{"m2s" if i % 2 == 0 else "s2m"}"\n'
        )
    s, _, _ = run(BASE.replace('name = "bench"', 'name = "bench"\nduration_s = 42.0') + faults, "bo")
    nominal, wall = [], []
    for side in ("master", "slave"):
        for e in s["safety"][side]["events"]:
            if e["kind"] == "link_lost":
                nominal.append(float(re.search(r"was ([0-9.]+) ms", e["detail"]).group(1)))
                if e.get("wall_latency_ms") is not None:
                    wall.append(e["wall_latency_ms"])
    return nominal, wall, s


def kill_drill(process, sig=signal.SIGKILL):
    def act(pids):
        t = time.monotonic_ns()
        os.kill(pids[process], sig)
        if sig == signal.SIGSTOP:
            time.sleep(1.0)
            os.kill(pids[process], signal.SIGCONT)
        return t

    s, epoch_ns, kill_ns = run(BASE.replace('name = "bench"', 'name = "bench"\nduration_s = 5.0'), f"k{process}", act)
    t_kill = (kill_ns - epoch_ns) / 1e9
    safe, tracking = {}, {}
    for side in ("master", "slave"):
        sf = s["safety"][side]
        lost = [e for e in sf["events"] if e["kind"] == "link_lost" and e["t_s"] >= t_kill - 0.001]
        if side != process and lost:
            # The declaring tick ran at its time plus its wake-up latency.
            wall_extra = (lost[0].get("wall_latency_ms") or 0.0) - float(
                re.search(r"was ([0-9.]+) ms", lost[0]["detail"]).group(1) if "was" in lost[0]["detail"] else 0.0
            )
            safe[side] = (lost[0]["t_s"] - t_kill) * 1e3 + max(0.0, wall_extra)
        back = [m for m in sf["timeline"] if m["mode"] == "tracking" and m["from_s"] > t_kill]
        if back:
            tracking[side] = (back[0]["from_s"] - t_kill) * 1e3
    return safe, tracking, s


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3, help="SIGKILL drills per process")
    a = ap.parse_args()
    nominal, wall, s = blackouts()
    print(f"blackouts: {len(nominal)} detections")
    print("| detection latency (ms) | n | p50 | p99 | max |")
    print("|---|---|---|---|---|")
    for name, xs in (("tick clock", nominal), ("wall clock", wall)):
        print(f"| {name} | {len(xs)} | {pct(xs, 50):.3f} | {pct(xs, 99):.3f} | {max(xs):.3f} |")
    print()
    print("| signal | process | survivor | time to safe state (ms), median of runs | back to tracking after the signal (ms), per side |")
    print("|---|---|---|---|---|")
    for sig, p in [(signal.SIGKILL, q) for q in ("master", "slave", "channel")] + [
        (signal.SIGSTOP, q) for q in ("master", "slave", "channel")
    ]:
        safes, tracks = {}, {}
        for _ in range(a.runs):
            safe, tracking, _ = kill_drill(p, sig)
            for k, v in safe.items():
                safes.setdefault(k, []).append(v)
            for k, v in tracking.items():
                tracks.setdefault(k, []).append(v)
        for survivor in ("master", "slave"):
            if survivor == p:
                continue
            sv = safes.get(survivor, [])
            med = f"{statistics.median(sv):.1f} ({len(sv)}/{a.runs} lost the link)" if sv else f"none lost the link (0/{a.runs})"
            rt = {k: f"{statistics.median(v):.1f}" for k, v in tracks.items()}
            print(f"| {sig.name} | {p} | {survivor} | {med} | {rt} |")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
