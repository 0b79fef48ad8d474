"""A master-side "device": an outside plant that replays a recorded operator
motion (issue 27).

    teleop run scenario.toml --out ref                      # record a run
    python -m teleop_tap.device ref/master.csv --instance lab &
    teleop run with-device.toml --clock virtual --instance lab   # [master.plant] kind = "external"

The master's arm is then a device the operator moves: each tick it reports the
recorded ``q, q', q''`` and the operator's force ``f_ext`` at the tick's time,
and takes the master's torque without moving under it (a haptic device would
render it to the operator's hand; a recording cannot). The recording is
replayed in time, not row by row: the state at ``t_k = k dt`` is the row at
that time, or the straight line between the rows around it (a recording at
another rate replays at the run's). Before the first row it holds the first,
after the last the last.
"""

import argparse
import bisect
import csv
import sys

from .plant import Plant, State

__all__ = ["ReplayDevice", "read_recording"]

#: Rows closer in time than this (s) are the tick's own: taken as they are.
SAME_TIME_S = 1e-9


def read_recording(path):
    """``(t_s, rows)`` of a CSV with ``t_s, q1, q2, qd1, qd2`` and, if it has
    them, ``qdd1, qdd2, f_ext1, f_ext2`` (a Teleop ``master.csv`` has all)."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        need = ["t_s", "q1", "q2", "qd1", "qd2"]
        missing = [c for c in need if c not in (reader.fieldnames or [])]
        if missing:
            raise ValueError(f"{path}: no column {', '.join(missing)}: allowed: a CSV with t_s, q1, q2, qd1, qd2")
        times, rows = [], []
        for i, r in enumerate(reader, start=2):
            try:
                t = float(r["t_s"])
                row = [float(r.get(c) or 0.0) for c in ("q1", "q2", "qd1", "qd2", "qdd1", "qdd2", "f_ext1", "f_ext2")]
            except ValueError as e:
                raise ValueError(f"{path}:{i}: {e}") from e
            if times and t <= times[-1]:
                raise ValueError(f"{path}:{i}: t_s = {t} after {times[-1]}: allowed: times that increase")
            times.append(t)
            rows.append(row)
    if not rows:
        raise ValueError(f"{path}: no rows")
    return times, rows


class ReplayDevice(Plant):
    """Replays ``(t_s, rows)`` of ``read_recording`` in time."""

    def __init__(self, times, rows):
        self.times, self.rows = times, rows
        self.k = 0

    def at(self, t):
        """The recorded state at ``t`` (s)."""
        i = bisect.bisect_left(self.times, t - SAME_TIME_S)
        if i < len(self.times) and abs(self.times[i] - t) <= SAME_TIME_S:
            r = self.rows[i]
        elif i == 0:
            r = self.rows[0]
        elif i == len(self.times):
            r = self.rows[-1]
        else:
            (t0, a), (t1, b) = (self.times[i - 1], self.rows[i - 1]), (self.times[i], self.rows[i])
            w = (t - t0) / (t1 - t0)
            r = [x + w * (y - x) for x, y in zip(a, b)]
        return State((r[0], r[1]), (r[2], r[3]), (r[4], r[5]), (r[6], r[7]))

    def initial(self):
        return self.at(0.0)

    def step(self, tau, dt):
        self.k += 1
        return self.at(self.k * dt)


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m teleop_tap.device", description=__doc__.split("\n\n")[0])
    p.add_argument("recording", help="a CSV with t_s, q1, q2, qd1, qd2 (a run's master.csv)")
    p.add_argument("--role", default="master", choices=("master", "slave"), help="whose plant (default master)")
    p.add_argument("--instance", default="default", help="the run's instance (teleop run --instance)")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds to wait for the run to start")
    args = p.parse_args(argv)
    try:
        times, rows = read_recording(args.recording)
    except (OSError, ValueError) as e:
        print(f"device: {e}", file=sys.stderr)
        return 2
    print(f"device: replaying {len(rows)} rows ({times[0]}-{times[-1]} s) as the {args.role}", file=sys.stderr)
    ticks = ReplayDevice(times, rows).run(args.role, instance=args.instance, start_timeout_s=args.timeout)
    print(f"device: served {ticks} ticks", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
