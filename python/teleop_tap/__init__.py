"""Tap a live Teleop run from Python (docs/WIRE.md).

>>> from teleop_tap import Tap
>>> with Tap("default") as tap:
...     tap.wait_attached(timeout_s=30)
...     for s in tap.samples():           # until the run ends
...         print(s.stream, s.seq, s.q)

A tap opens the run's services (never creates them), requires the wire
layout it speaks (``teleop.wire_layout``), and reads with the service's
1024-sample queue: a tap that falls behind loses its own oldest samples, never
the run's. The launcher lists it (``[launch] tap attached …``) and runs anyway.
"""

import collections
import ctypes
import struct
import time
import warnings

import iceoryx2 as iox2

from .wire import (
    PROCESSES,
    STATES,
    STATUS_STATES,
    WIRE_LAYOUT_KEY,
    WIRE_LAYOUT_VERSION,
    Control,
    Status,
    WireSample,
)

__all__ = [
    "STREAMS",
    "Sample",
    "Tap",
    "TapOverflowWarning",
    "WireLayoutError",
    "WIRE_LAYOUT_VERSION",
    "to_numpy",
]

#: The four sample streams, by service name: each side's samples as it
#: publishes them, and as the channel releases them to the other side.
STREAMS = ("master_to_channel", "slave_to_channel", "channel_to_slave", "channel_to_master")


class WireLayoutError(RuntimeError):
    """A service declares another wire layout than this package speaks."""


class TapOverflowWarning(UserWarning):
    """The tap fell behind: a stream's queue (1024 samples) was full when it
    read, so it lost samples of its own (never the run's). ``Tap.missed``
    counts the sequence numbers it never saw, per stream."""


_SampleBase = collections.namedtuple(
    "Sample",
    "stream seq t_s tick_mono_ns publish_ns release_ns due_ns state flags q qd qdd tau",
)


class Sample(_SampleBase):
    """One ``WireSample`` as received: ``stream`` (a name of STREAMS), ``seq``
    (the sender's tick), ``t_s`` (its tick time from the run's start, s; None
    before the tap saw START), the raw times (ns, CLOCK_MONOTONIC), ``state``
    (``tracking``, ``link_lost``, ``faulted``, ``stopped``), ``flags`` and the
    joint tuples ``q`` (rad), ``qd`` (rad/s), ``qdd`` (rad/s²), ``tau`` (N·m)."""

    __slots__ = ()

    @property
    def delay_ms(self):
        """The achieved delay of a released sample (ms): from the sender's tick
        to when the receiver may use it, its due tick (``due_ns``; the channel
        hands samples over up to its release lead early) or its release if that
        came later. None on the way in."""
        if not self.release_ns:
            return None
        return (max(self.release_ns, self.due_ns) - self.tick_mono_ns) / 1e6


# WireSample as one unpack (docs/WIRE.md): 5 u64, 2 u32, 4 × 2 f64. One C call
# per sample instead of a ctypes attribute access per field.
_WIRE = struct.Struct("<5Q2I8d")
#: A data service's queue per subscriber (docs/WIRE.md).
_QUEUE = 1024
assert _WIRE.size == ctypes.sizeof(WireSample)


def _instance_config(instance):
    cfg = iox2.config.default()
    # Set in place: cfg.global_cfg cannot be reassigned.
    cfg.global_cfg.prefix = iox2.FileName.new(f"teleop_{instance}_")
    return cfg


class Tap:
    """A tap on one instance: a node named ``name`` (not ``teleop.*``, which
    marks Teleop's own nodes), attaching to each service as the run creates it."""

    def __init__(self, instance="default", name="tap.python"):
        if name.startswith("teleop."):
            raise ValueError(f"tap name {name!r}: must not start with 'teleop.' (Teleop's own nodes)")
        self.instance = instance
        self.config = _instance_config(instance)
        self.node = (
            iox2.NodeBuilder.new().name(iox2.NodeName.new(name)).config(self.config).create(iox2.ServiceType.Ipc)
        )
        self._subs = {}
        self._factories = {}
        self.epoch_ns = None
        self.ended = {}
        #: Per stream: sequence numbers this tap never saw between ones it did
        #: (its queue overflowed, or a sender held ticks).
        self.missed = {leaf: 0 for leaf in STREAMS}
        self._last_seq = {}
        self._warned = set()
        self._before_start = set()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        """Drops the subscribers and the node."""
        for s in self._subs.values():
            s.delete()
        self._subs.clear()
        self._factories.clear()
        self.node = None

    def _service_name(self, leaf):
        return iox2.ServiceName.new(f"teleop/{self.instance}/{leaf}")

    def _verifier(self):
        return iox2.AttributeVerifier.new().require(
            iox2.AttributeKey.new(WIRE_LAYOUT_KEY), iox2.AttributeValue.new(str(WIRE_LAYOUT_VERSION))
        )

    def _declared_layout(self, leaf):
        details = iox2.Service.details(
            self._service_name(leaf), self.config, iox2.MessagingPattern.PublishSubscribe, iox2.ServiceType.Ipc
        )
        if details is None:
            return None
        attributes = details.attributes() if callable(details.attributes) else details.attributes
        values = attributes.key_values(iox2.AttributeKey.new(WIRE_LAYOUT_KEY))
        return values[0].to_string() if values else "none"

    def _open(self, leaf, payload):
        try:
            factory = (
                self.node.service_builder(self._service_name(leaf))
                .publish_subscribe(payload)
                .open_with_attributes(self._verifier())
            )
        except iox2.PublishSubscribeOpenError as e:
            if "IncompatibleAttributes" in str(e):
                found = self._declared_layout(leaf)
                raise WireLayoutError(
                    f"service teleop/{self.instance}/{leaf} has wire layout {found} ({WIRE_LAYOUT_KEY}); "
                    f"this teleop_tap speaks layout {WIRE_LAYOUT_VERSION} (docs/WIRE.md)"
                ) from e
            return False  # not created yet (or being created): try again later
        self._factories[leaf] = factory
        self._subs[leaf] = factory.subscriber_builder().create()
        if leaf in STREAMS and self.epoch_ns is None:
            self._before_start.add(leaf)
        return True

    def attach(self, streams=STREAMS):
        """Opens what exists of ``streams`` and the control and status services;
        True once every stream asked for is attached."""
        for leaf, payload in [(s, WireSample) for s in streams] + [("control", Control), ("status", Status)]:
            if leaf not in self._subs:
                self._open(leaf, payload)
        return all(s in self._subs for s in streams)

    def wait_attached(self, streams=STREAMS, timeout_s=30.0, poll_s=0.01):
        """Waits for a run to create ``streams`` (a tap may start first)."""
        deadline = time.monotonic() + timeout_s
        while not self.attach(streams):
            if time.monotonic() > deadline:
                missing = [s for s in streams if s not in self._subs]
                raise TimeoutError(f"instance {self.instance!r}: no run created {missing} within {timeout_s} s")
            time.sleep(poll_s)

    def _sample(self, leaf, raw):
        seq, tick, publish, release, due, state, flags, q1, q2, qd1, qd2, qdd1, qdd2, t1, t2 = _WIRE.unpack(raw)
        t_s = None if self.epoch_ns is None else (tick - self.epoch_ns) / 1e9
        return Sample(
            leaf,
            seq,
            t_s,
            tick,
            publish,
            release,
            due,
            STATES.get(state, str(state)),
            flags,
            (q1, q2),
            (qd1, qd2),
            (qdd1, qdd2),
            (t1, t2),
        )

    def _control(self):
        for leaf in ("control", "status"):
            sub = self._subs.get(leaf)
            while sub is not None:
                got = sub.receive()
                if got is None:
                    break
                p = got.payload().contents
                if leaf == "control" and p.command == 1:
                    if self.epoch_ns is not None and self.epoch_ns != p.epoch_ns:
                        # The next run: its sequence numbers start again.
                        self._last_seq.clear()
                        self._before_start = set(self._subs) & set(STREAMS)
                    self.epoch_ns = p.epoch_ns
                elif leaf == "status" and p.state in (2, 3):
                    self.ended[PROCESSES.get(p.process, str(p.process))] = STATUS_STATES[p.state]
                got.delete()

    def poll(self):
        """Every sample received since the last call, stream by stream."""
        self._control()
        out = []
        for leaf in STREAMS:
            sub = self._subs.get(leaf)
            n = 0
            while sub is not None:
                got = sub.receive()
                if got is None:
                    break
                s = self._sample(leaf, ctypes.string_at(got.payload_ptr, _WIRE.size))
                got.delete()
                last = self._last_seq.get(leaf)
                if last is not None and s.seq > last + 1:
                    self.missed[leaf] += s.seq - last - 1
                elif last is None and leaf in self._before_start and s.seq > 0:
                    # Attached before the run started: everything before its
                    # first sample went through its queue and was lost there.
                    self.missed[leaf] += s.seq
                if last is None or s.seq > last:
                    self._last_seq[leaf] = s.seq
                out.append(s)
                n += 1
            if n >= _QUEUE and leaf not in self._warned:
                self._warned.add(leaf)
                warnings.warn(
                    TapOverflowWarning(
                        f"tap on {self.instance!r} fell behind on {leaf}: its queue of {_QUEUE} samples was "
                        f"full when read, so samples beyond it were lost (tap.missed counts the sequence "
                        f"numbers it never saw; poll more often)"
                    ),
                    stacklevel=2,
                )
        return out

    @property
    def run_ended(self):
        """True once both sides said DONE or STOPPED."""
        return "master" in self.ended and "slave" in self.ended

    def samples(self, until_end=True, poll_s=0.02, timeout_s=None):
        """Yields samples as they arrive, until the run ends (with
        ``until_end``) or ``timeout_s`` passes. It reads in batches and sleeps
        ``poll_s`` between them (20 ms: a queue holds 1024 samples, about a
        second at 1 kHz; few wake-ups leave the run's cores alone), and reads
        again at once only when a queue was near full."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            got = self.poll()
            yield from got
            if until_end and self.run_ended:
                yield from self.poll()
                return
            if deadline is not None and time.monotonic() > deadline:
                return
            if len(got) < 512:
                time.sleep(poll_s)


def to_numpy(samples):
    """The samples as a numpy structured array, one row a sample, with every
    field of ``Sample``: ``stream`` and ``state`` as names, ``t_s`` (NaN
    before the tap saw START), the raw times (ns), ``state_code`` (the wire's
    number), ``flags``, ``q``/``qd``/``qdd``/``tau`` of shape (n, 2), and
    ``delay_ms`` (the achieved delay of a released sample; NaN on the way in)."""
    import numpy as np

    codes = {v: k for k, v in STATES.items()}
    dtype = np.dtype(
        [
            ("stream", "U20"),
            ("seq", "u8"),
            ("t_s", "f8"),
            ("tick_mono_ns", "u8"),
            ("publish_ns", "u8"),
            ("release_ns", "u8"),
            ("due_ns", "u8"),
            ("state", "U12"),
            ("state_code", "u4"),
            ("flags", "u4"),
            ("q", "f8", (2,)),
            ("qd", "f8", (2,)),
            ("qdd", "f8", (2,)),
            ("tau", "f8", (2,)),
            ("delay_ms", "f8"),
        ]
    )
    rows = np.zeros(len(samples), dtype=dtype)
    nan = float("nan")
    for i, s in enumerate(samples):
        rows[i] = (
            s.stream,
            s.seq,
            nan if s.t_s is None else s.t_s,
            s.tick_mono_ns,
            s.publish_ns,
            s.release_ns,
            s.due_ns,
            s.state,
            codes.get(s.state, 0),
            s.flags,
            s.q,
            s.qd,
            s.qdd,
            s.tau,
            nan if s.delay_ms is None else s.delay_ms,
        )
    return rows
