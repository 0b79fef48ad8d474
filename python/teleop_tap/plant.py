"""Write an outside plant for one side of a Teleop run in Python (issue 27).

>>> from teleop_tap.plant import Plant, State
>>> class Damper(Plant):
...     def initial(self):
...         return State(q=(0.3, 0.4), qd=(0.0, 0.0))
...     def step(self, tau, dt):
...         ...                       # move the arm under tau for dt seconds
...         return State(q=..., qd=..., qdd=..., f_ext=...)
>>> Damper().run("slave", instance="lab")   # serves until the run ends

The run's scenario says ``[slave.plant] kind = "external"``; the side then
publishes its torque of each tick on ``slave_plant_torque`` and takes the
plant's state at the next tick from ``slave_plant_state`` (docs/WIRE.md). The
plant may start before or after the run: ``run`` publishes the initial state
at once (the service's history hands it to a side that subscribes later), then
answers each torque with ``step``'s state. It creates the services with the
settings Teleop's processes use and requires the wire layout it speaks
(another raises ``WireLayoutError`` naming both); it ends when the side says
DONE or STOPPED, and raises ``TimeoutError`` when no run drives it within
``start_timeout_s`` or the side falls silent for ``idle_s``.
"""

import collections
import math
import time

import iceoryx2 as iox2

from . import WireLayoutError, _instance_config
from .wire import N, PROCESSES, WIRE_LAYOUT_KEY, WIRE_LAYOUT_VERSION, PlantState, PlantTorque, Status

__all__ = ["Plant", "RunEnded", "State", "TwoLinkArm"]

_StateBase = collections.namedtuple("State", "q qd qdd f_ext", defaults=((0.0,) * N, (0.0,) * N))


class State(_StateBase):
    """A plant's state at a tick's start: joint tuples ``q`` (rad), ``qd``
    (rad/s), ``qdd`` (rad/s², with the previous tick's torque) and ``f_ext``
    (the outside torque on the arm, N·m, as measured; zero if there is none)."""

    __slots__ = ()


class RunEnded(RuntimeError):
    """The side stopped before the end of its run (STOPPED): the plant served
    ``ticks`` of them."""

    def __init__(self, message, ticks):
        super().__init__(message)
        self.ticks = ticks


# Teleop's settings of the plant services (docs/WIRE.md); a plant that
# creates them first must create them as the run opens them.
_PUBSUB = {"buffer": 64, "max_publishers": 1, "max_subscribers": 9}
_HISTORY = {"torque": 0, "state": 1}
_EVENT = {"max_notifiers": 4, "max_listeners": 2}
_ROLES = ("master", "slave")


class Plant:
    """Subclass and implement ``initial()`` and ``step(tau, dt)``, then ``run``."""

    def initial(self):
        """The state at tick 0 (``State``; ``qdd`` and ``f_ext`` default to 0)."""
        raise NotImplementedError

    def step(self, tau, dt):
        """Hold the torque tuple ``tau`` (N·m, already limited by the side) for
        ``dt`` seconds and return the ``State`` at the end."""
        raise NotImplementedError

    def run(self, role, instance="default", start_timeout_s=60.0, idle_s=10.0, name=None):
        """Serves ``role``'s plant services of ``instance`` until the side says
        DONE; returns the ticks served. Raises ``RunEnded`` if the side stopped
        early, ``TimeoutError`` if no run drives the plant within
        ``start_timeout_s`` or the side is silent for ``idle_s`` mid-run,
        ``ValueError`` for a state that is not ``N`` numbers a field. A
        non-finite number is sent as it is: the side faults on it (its safe
        state; nothing non-finite is recorded)."""
        if role not in _ROLES:
            raise ValueError(f"role {role!r}: allowed: master or slave")
        node_name = name or f"plant.python.{role}"
        if node_name.startswith("teleop."):
            raise ValueError(f"node name {node_name!r}: must not start with 'teleop.' (Teleop's own nodes)")
        link = _Link(instance, role, node_name)
        try:
            return link.serve(self, start_timeout_s, idle_s)
        finally:
            link.close()


def _check(state, k):
    if not isinstance(state, State):
        state = State(*state)
    for field, v in zip(State._fields, state):
        v = tuple(float(x) for x in v)
        if len(v) != N:
            raise ValueError(f"state of tick {k}: {field} has {len(v)} values: allowed: {N} (one a joint)")
    return state


class _Link:
    """The plant's end of one side's plant services."""

    def __init__(self, instance, role, node_name):
        self.instance, self.role = instance, role
        self.config = _instance_config(instance)
        self.node = (
            iox2.NodeBuilder.new().name(iox2.NodeName.new(node_name)).config(self.config).create(iox2.ServiceType.Ipc)
        )
        self.torques = self._pubsub("torque", PlantTorque).subscriber_builder().create()
        self.states = self._pubsub("state", PlantState).publisher_builder().create()
        self.wake = self._event("wake").listener_builder().create()
        self.ready = self._event("ready").notifier_builder().create()
        self.status = None

    def _name(self, leaf):
        return iox2.ServiceName.new(f"teleop/{self.instance}/{leaf}")

    def _verifier(self):
        return iox2.AttributeVerifier.new().require(
            iox2.AttributeKey.new(WIRE_LAYOUT_KEY), iox2.AttributeValue.new(str(WIRE_LAYOUT_VERSION))
        )

    def _layout_error(self, leaf, pattern, e):
        details = iox2.Service.details(self._name(leaf), self.config, pattern, iox2.ServiceType.Ipc)
        found = "none"
        if details is not None:
            attributes = details.attributes() if callable(details.attributes) else details.attributes
            values = attributes.key_values(iox2.AttributeKey.new(WIRE_LAYOUT_KEY))
            found = values[0].to_string() if values else "none"
        return WireLayoutError(
            f"service teleop/{self.instance}/{leaf} has wire layout {found} ({WIRE_LAYOUT_KEY}); "
            f"this teleop_tap speaks layout {WIRE_LAYOUT_VERSION} (docs/WIRE.md)"
        )

    def _pubsub(self, what, payload):
        leaf = f"{self.role}_plant_{what}"
        builder = (
            self.node.service_builder(self._name(leaf))
            .publish_subscribe(payload)
            .subscriber_max_buffer_size(_PUBSUB["buffer"])
            .history_size(_HISTORY[what])
            .max_publishers(_PUBSUB["max_publishers"])
            .max_subscribers(_PUBSUB["max_subscribers"])
            .enable_safe_overflow(True)
        )
        return self._retry(leaf, iox2.MessagingPattern.PublishSubscribe, builder)

    def _event(self, what):
        leaf = f"{self.role}_plant_{what}"
        builder = (
            self.node.service_builder(self._name(leaf))
            .event()
            .max_notifiers(_EVENT["max_notifiers"])
            .max_listeners(_EVENT["max_listeners"])
        )
        return self._retry(leaf, iox2.MessagingPattern.Event, builder)

    def _retry(self, leaf, pattern, builder):
        # The run may be creating the same service at this instant: retry a second.
        for attempt in range(50):
            try:
                return builder.open_or_create_with_attributes(self._verifier())
            except Exception as e:  # iceoryx2's open-or-create errors have no common base
                if "IncompatibleAttributes" in str(e):
                    raise self._layout_error(leaf, pattern, e) from e
                if attempt == 49:
                    raise
                time.sleep(0.02)

    def _side_ended(self):
        """``done``/``stopped`` once the side said so, else None."""
        if self.status is None:
            try:
                factory = self.node.service_builder(self._name("status")).publish_subscribe(Status).open()
            except Exception:
                return None  # not created yet: the run has not started
            self.status = factory.subscriber_builder().create()
        ended = None
        while True:
            got = self.status.receive()
            if got is None:
                return ended
            p = got.payload().contents
            if PROCESSES.get(p.process) == self.role and p.state in (2, 3):
                ended = "done" if p.state == 2 else "stopped"
            got.delete()

    def _publish(self, k, state):
        msg = PlantState(seq=k, publish_ns=time.monotonic_ns())
        for field in State._fields:
            getattr(msg, field)[:] = tuple(float(x) for x in getattr(state, field))
        self.states.send_copy(msg)
        self.ready.notify()

    def serve(self, plant, start_timeout_s, idle_s):
        self._publish(0, _check(plant.initial(), 0))
        k, started = 0, time.monotonic()
        tau_prev = (0.0,) * N
        self.held_without_torque = 0
        last = started
        while True:
            got_any = False
            while True:
                got = self.torques.receive()
                if got is None:
                    break
                t = got.payload().contents
                seq, dt, tau = t.seq, t.period_ns * 1e-9, tuple(t.tau)
                got.delete()
                if seq < k:
                    raise RuntimeError(
                        f"{self.role}_plant_torque: a torque for tick {seq} while the plant is at tick {k}: "
                        "allowed: one torque a tick, in order (is another run driving it?)"
                    )
                # Real time: torques lost while this plant was not reading (past
                # the buffer): it moves through their ticks with the previous
                # torque, as a drive holds its last command (docs/WIRE.md).
                while k < seq:
                    _check(plant.step(tau_prev, dt), k + 1)
                    self.held_without_torque += 1
                    k += 1
                tau_prev = tau
                state = _check(plant.step(tau, dt), k + 1)
                k += 1
                self._publish(k, state)
                got_any = True
            now = time.monotonic()
            if got_any:
                last = now
            ended = self._side_ended()
            if ended == "done":
                return k
            if ended == "stopped":
                raise RunEnded(f"the {self.role} stopped at tick {k}, before the end of its run", k)
            if k == 0 and now - started > start_timeout_s:
                raise TimeoutError(
                    f"instance {self.instance!r}: no run drove the {self.role}'s plant within {start_timeout_s} s "
                    f'(is `teleop run` started with [{self.role}.plant] kind = "external" on this instance?)'
                )
            if k > 0 and now - last > idle_s:
                raise TimeoutError(f"the {self.role} sent no torque for {idle_s} s at tick {k}: the run is gone")
            self.states.update_connections()
            self.wake.timed_wait(iox2.Duration.from_millis(2))

    def close(self):
        for port in (self.torques, self.states, self.wake, self.ready, self.status):
            if port is not None:
                port.delete()
        self.node = None


class TwoLinkArm(Plant):
    """The shipped two-link arm (MODEL §1) in plain Python, RK4 with the
    torque held (MODEL §7 step 5), as an example and a reference: the built-in
    plant's model with no outside torque, the paper's parameters unless given,
    ``substeps`` RK4 steps a tick."""

    def __init__(self, q0, qd0=(0.0, 0.0), m1=0.5, m2=1.0, l1=1.0, l2=0.8, g0=9.81,
                 viscous=(3.0, 4.0), coulomb=(5.0, 4.0), disturbance_gain=0.3, substeps=10):
        self.q, self.qd = tuple(q0), tuple(qd0)
        self.m1, self.m2, self.l1, self.l2, self.g0 = m1, m2, l1, l2, g0
        self.viscous, self.coulomb, self.gain, self.substeps = viscous, coulomb, disturbance_gain, substeps
        self.a = (m1 + m2) * l1 * l1 + m2 * l2 * l2
        self.b = m2 * l1 * l2
        self.d = m2 * l2 * l2
        self.k = 0

    def initial(self):
        return State(self.q, self.qd)

    def acceleration(self, t, q, qd, tau):
        """``q''`` of MODEL §1: ``M^-1 (tau - C q' - F q' - fc(q') - g - tau_d)``."""
        s2, c2 = math.sin(q[1]), math.cos(q[1])
        h = self.b * s2
        m11, m12, m22 = self.a + 2.0 * self.b * c2, self.d + self.b * c2, self.d
        cor = (-h * qd[1] * qd[0] - h * (qd[0] + qd[1]) * qd[1], h * qd[0] * qd[0])
        c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
        g2 = self.m2 * self.g0 * self.l2 * c12
        grav = ((self.m1 + self.m2) * self.g0 * self.l1 * c1 + g2, g2)
        sign = lambda x: (x > 0) - (x < 0)  # noqa: E731
        fric = tuple(self.viscous[j] * qd[j] + self.coulomb[j] * sign(qd[j]) for j in range(2))
        dist = tuple(self.gain * math.sin(t) * q[j] * qd[j] for j in range(2))
        r = tuple(tau[j] - cor[j] - fric[j] - grav[j] - dist[j] for j in range(2))
        det = m11 * m22 - m12 * m12
        return ((m22 * r[0] - m12 * r[1]) / det, (m11 * r[1] - m12 * r[0]) / det)

    def step(self, tau, dt):
        h = dt / self.substeps
        t0 = self.k * dt
        q, qd = self.q, self.qd
        add = lambda x, y, s: (x[0] + s * y[0], x[1] + s * y[1])  # noqa: E731
        for i in range(self.substeps):
            t = t0 + i * h
            k1q, k1v = qd, self.acceleration(t, q, qd, tau)
            q2, v2 = add(q, k1q, 0.5 * h), add(qd, k1v, 0.5 * h)
            k2q, k2v = v2, self.acceleration(t + 0.5 * h, q2, v2, tau)
            q3, v3 = add(q, k2q, 0.5 * h), add(qd, k2v, 0.5 * h)
            k3q, k3v = v3, self.acceleration(t + 0.5 * h, q3, v3, tau)
            q4, v4 = add(q, k3q, h), add(qd, k3v, h)
            k4q, k4v = v4, self.acceleration(t0 + (i + 1) * h, q4, v4, tau)
            q = tuple(q[j] + (k1q[j] + 2 * k2q[j] + 2 * k3q[j] + k4q[j]) * (h / 6.0) for j in range(2))
            qd = tuple(qd[j] + (k1v[j] + 2 * k2v[j] + 2 * k3v[j] + k4v[j]) * (h / 6.0) for j in range(2))
        self.k += 1
        self.q, self.qd = q, qd
        qdd = self.acceleration(self.k * dt, q, qd, tau)
        return State(q, qd, qdd)
