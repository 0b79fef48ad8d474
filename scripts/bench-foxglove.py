#!/usr/bin/env python3
"""Issue 28's figures: the live Foxglove view's cost to the run, and the export.

1. Viewer on and off, alternated in one sitting: `--runs` pairs of `teleop run`
   of the paper's scenario stretched to `--seconds` (real time, 1 kHz), one
   with `teleop foxglove` on the instance and a client (`websockets`)
   subscribed to every topic at full rate, counting what it receives, one
   without. Reported per run: each side's loop wake p99 (µs, the summary's),
   the viewer's CPU (% of one core, from /proc over the run) and the messages
   delivered to the client per second; then the median wake p99 ratio
   viewer-on / viewer-off.
2. Export: `teleop export --mcap` of a 60 s run (virtual clock), `--exports`
   times, the median wall time.

    cargo build --release -p teleop-launch
    python3 scripts/bench-foxglove.py [--seconds 20] [--runs 3] [--rt-priority 80]

Needs `websockets` (python/pyproject.toml's test extra).
"""

import argparse
import asyncio
import json
import os
import pathlib
import statistics
import struct
import subprocess
import tempfile
import threading
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
TELEOP = os.environ.get("TELEOP_BIN", str(ROOT / "target" / "release" / "teleop"))
TICKS_PER_S = os.sysconf("SC_CLK_TCK")


def cpu_s(pid):
    fields = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS_PER_S


class Counter:
    """A client subscribed to every channel, counting messages (not decoding)."""

    def __init__(self, port):
        self.port, self.count, self.subscribed = port, 0, threading.Event()
        self.done = threading.Event()
        self.thread = threading.Thread(target=lambda: asyncio.run(self.main()), daemon=True)
        self.thread.start()

    async def main(self):
        import websockets

        async with websockets.connect(f"ws://127.0.0.1:{self.port}", subprotocols=["foxglove.sdk.v1"],
                                      max_size=None) as ws:
            n = 0
            while not self.done.is_set():
                try:
                    m = await asyncio.wait_for(ws.recv(), timeout=0.2)
                except asyncio.TimeoutError:
                    continue
                except websockets.ConnectionClosed:
                    return
                if isinstance(m, str):
                    op = json.loads(m)
                    if op["op"] == "advertise":
                        subs = []
                        for c in op["channels"]:
                            n += 1
                            subs.append({"id": n, "channelId": c["id"]})
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                        self.subscribed.set()
                elif m[0] == 1:
                    self.count += 1


def one(scenario, out, instance, prio, viewer):
    proc = client = None
    if viewer:
        proc = subprocess.Popen([TELEOP, "foxglove", "--instance", instance, "--port", "0"],
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        port = int(proc.stdout.readline().split("ws://127.0.0.1:")[1].split(" ")[0])
        client = Counter(port)
        client.subscribed.wait(timeout=30)
    c0 = cpu_s(proc.pid) if proc else 0.0
    t0 = time.monotonic()
    r = subprocess.run([TELEOP, "run", str(scenario), "--instance", instance, "--out", str(out), "--force",
                        "--no-plots", "--rt-priority", str(prio)], capture_output=True, text=True)
    wall = time.monotonic() - t0
    row = {}
    if proc:
        time.sleep(0.5)
        row["cpu"] = 100.0 * (cpu_s(proc.pid) - c0) / wall
        row["msgs"] = client.count
        client.done.set()
        proc.terminate()
        proc.wait(timeout=20)
    if r.returncode != 0:
        raise SystemExit(f"exit {r.returncode}: {r.stderr[-2000:]}")
    s = json.loads((out / "summary.json").read_text())
    for side in ("master", "slave"):
        row[side] = s["timing"][side]["wake_latency_us"]["p99"]
        row[side + "_held"] = s["timing"][side]["ticks_held"]
    row["seconds"] = s["ticks"] / s["rate_hz"]
    return row


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--rt-priority", type=int, default=80)
    p.add_argument("--exports", type=int, default=3)
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as d:
        d = pathlib.Path(d)
        scenario = d / "s.toml"
        scenario.write_text(f'name = "paper"\nduration_s = {args.seconds}\n')
        inst = f"benchfox{os.getpid()}"
        rows = {False: [], True: []}
        for i in range(args.runs):
            for viewer in (False, True):
                r = one(scenario, d / "out", inst, args.rt_priority, viewer)
                rows[viewer].append(r)
                extra = (f" | viewer cpu {r['cpu']:.1f} % | {r['msgs']} messages = "
                         f"{r['msgs'] / r['seconds']:.0f}/s") if viewer else ""
                print(f"run {i + 1} viewer {'on ' if viewer else 'off'} | wake p99 master {r['master']:.1f} "
                      f"slave {r['slave']:.1f} µs | held {r['master_held']}/{r['slave_held']}{extra}", flush=True)
        for side in ("master", "slave"):
            off = statistics.median(r[side] for r in rows[False])
            on = statistics.median(r[side] for r in rows[True])
            print(f"{side}: wake p99 median off {off:.1f} µs, on {on:.1f} µs, ratio {on / off:.3f}")
        print(f"viewer cpu median {statistics.median(r['cpu'] for r in rows[True]):.1f} % of a core, "
              f"delivered {statistics.median(r['msgs'] / r['seconds'] for r in rows[True]):.0f} messages/s")

        # The export of a 60 s run.
        long = d / "long.toml"
        long.write_text('name = "paper"\nduration_s = 60.0\n')
        out = d / "long"
        subprocess.run([TELEOP, "run", str(long), "--clock", "virtual", "--instance", inst, "--out", str(out),
                        "--no-plots"], check=True, capture_output=True)
        times = []
        for _ in range(args.exports):
            t0 = time.monotonic()
            subprocess.run([TELEOP, "export", str(out), "--mcap", str(d / "x.mcap"), "--force"], check=True,
                           capture_output=True)
            times.append(time.monotonic() - t0)
        size = (d / "x.mcap").stat().st_size / 1e6
        print(f"export of a 60 s run: median {statistics.median(times):.2f} s of {args.exports} "
              f"({', '.join(f'{t:.2f}' for t in times)}), {size:.1f} MB")


if __name__ == "__main__":
    main()
