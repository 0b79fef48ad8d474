"""``python -m teleop_tap --instance NAME``: print a run's samples live."""

import argparse
import sys

from . import STREAMS, Tap


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m teleop_tap", description=__doc__)
    p.add_argument("--instance", default="default", help="the run's instance (teleop run --instance)")
    p.add_argument(
        "--stream",
        action="append",
        choices=STREAMS,
        help="a stream to print (repeatable; default: all four)",
    )
    p.add_argument("--every", type=int, default=1, help="print every Nth sample of each stream")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds to wait for a run to start")
    p.add_argument("--csv", action="store_true", help="CSV rows instead of aligned text")
    p.add_argument("--count", action="store_true", help="print nothing but the counts at the end")
    args = p.parse_args(argv)
    streams = tuple(args.stream or STREAMS)
    with Tap(args.instance) as tap:
        print(f"waiting for a run on instance {args.instance!r} ...", file=sys.stderr)
        tap.wait_attached(streams, timeout_s=args.timeout)
        print("attached; printing until the run ends", file=sys.stderr)
        if args.csv and not args.count:
            print("stream,seq,t_s,state,q1,q2,qd1,qd2,tau1,tau2,delay_ms")
        count = dict.fromkeys(streams, 0)
        for s in tap.samples():
            if s.stream not in count:
                continue
            count[s.stream] += 1
            if args.count or (count[s.stream] - 1) % args.every:
                continue
            d = "" if s.delay_ms is None else f"{s.delay_ms:.3f}"
            t = "" if s.t_s is None else f"{s.t_s:.3f}"
            if args.csv:
                print(f"{s.stream},{s.seq},{t},{s.state},{s.q[0]},{s.q[1]},{s.qd[0]},{s.qd[1]},{s.tau[0]},{s.tau[1]},{d}")
            else:
                print(
                    f"{s.stream:<18} k={s.seq:<7} t={t:>8}s {s.state:<9} "
                    f"q=({s.q[0]:+.4f}, {s.q[1]:+.4f}) tau=({s.tau[0]:+8.3f}, {s.tau[1]:+8.3f})"
                    + (f" delay={d} ms" if d else "")
                )
        ended = ", ".join(f"{k} {v}" for k, v in sorted(tap.ended.items()))
        print(f"the run ended ({ended}); samples: {count}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
