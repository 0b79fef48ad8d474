"""Teleop's wire payloads as ctypes structures (docs/WIRE.md, layout 1).

Each structure mirrors the Rust ``#[repr(C)]`` payload of the same iceoryx2
type name; ``python/tests/test_tap.py`` checks names, sizes, alignments and
field offsets against docs/WIRE.md, which ``runtime/tests/wire_doc.rs`` checks
against the Rust types.
"""

import ctypes

#: The layout version this package speaks (the services' attribute
#: ``teleop.wire_layout``).
WIRE_LAYOUT_VERSION = 1
#: The service attribute carrying the layout version.
WIRE_LAYOUT_KEY = "teleop.wire_layout"
#: Joints on the wire (the shipped 2-joint arm).
N = 2

_F64xN = ctypes.c_double * N


class WireSample(ctypes.Structure):
    """One side's state sample (MODEL §7 step 4); times in ns of CLOCK_MONOTONIC."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("tick_mono_ns", ctypes.c_uint64),
        ("publish_ns", ctypes.c_uint64),
        ("release_ns", ctypes.c_uint64),
        ("due_ns", ctypes.c_uint64),
        ("state", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("q", _F64xN),
        ("qd", _F64xN),
        ("qdd", _F64xN),
        ("tau", _F64xN),
    ]

    @staticmethod
    def type_name() -> str:
        return "teleop::WireSample"


class Grant(ctypes.Structure):
    """Virtual clock: the last tick a side may run."""

    _fields_ = [("tick", ctypes.c_uint64)]

    @staticmethod
    def type_name() -> str:
        return "teleop::Grant"


class Control(ctypes.Structure):
    """Launcher to processes: 1 START (with the epoch of tick 0), 2 STOP."""

    _fields_ = [("command", ctypes.c_uint32), ("reserved", ctypes.c_uint32), ("epoch_ns", ctypes.c_uint64)]

    @staticmethod
    def type_name() -> str:
        return "teleop::Control"


class Status(ctypes.Structure):
    """Processes to launcher: process 1 master, 2 slave, 3 channel; state 1 READY, 2 DONE, 3 STOPPED."""

    _fields_ = [("process", ctypes.c_uint32), ("state", ctypes.c_uint32), ("pid", ctypes.c_uint64)]

    @staticmethod
    def type_name() -> str:
        return "teleop::Status"


class ProfileState(ctypes.Structure):
    """Channel to taps: the delay profile in force per direction (history 1)."""

    _fields_ = [
        ("m2s_from_seq", ctypes.c_uint64),
        ("s2m_from_seq", ctypes.c_uint64),
        ("m2s_len", ctypes.c_uint32),
        ("s2m_len", ctypes.c_uint32),
        ("m2s_name", ctypes.c_uint8 * 48),
        ("s2m_name", ctypes.c_uint8 * 48),
    ]

    @staticmethod
    def type_name() -> str:
        return "teleop::ProfileState"

    def names(self):
        """``(m2s, s2m)`` profile names."""
        return (
            bytes(self.m2s_name[: self.m2s_len]).decode("utf-8", "replace"),
            bytes(self.s2m_name[: self.s2m_len]).decode("utf-8", "replace"),
        )


class ProfileRequest(ctypes.Structure):
    """``teleop profile set`` to channel."""

    _fields_ = [("directions", ctypes.c_uint32), ("len", ctypes.c_uint32), ("path", ctypes.c_uint8 * 1024)]

    @staticmethod
    def type_name() -> str:
        return "teleop::ProfileRequest"


class ProfileResponse(ctypes.Structure):
    """Channel to ``teleop profile set``."""

    _fields_ = [("accepted", ctypes.c_uint32), ("len", ctypes.c_uint32), ("message", ctypes.c_uint8 * 2048)]

    @staticmethod
    def type_name() -> str:
        return "teleop::ProfileResponse"


class PlantTorque(ctypes.Structure):
    """A side to its outside plant: hold ``tau`` over tick ``seq`` (issue 27)."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("tick_mono_ns", ctypes.c_uint64),
        ("period_ns", ctypes.c_uint64),
        ("tau", _F64xN),
    ]

    @staticmethod
    def type_name() -> str:
        return "teleop::PlantTorque"


class PlantState(ctypes.Structure):
    """An outside plant to its side: the arm's state at the start of tick ``seq``."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("publish_ns", ctypes.c_uint64),
        ("q", _F64xN),
        ("qd", _F64xN),
        ("qdd", _F64xN),
        ("f_ext", _F64xN),
    ]

    @staticmethod
    def type_name() -> str:
        return "teleop::PlantState"


#: Every payload, by its iceoryx2 type name.
PAYLOADS = {
    t.type_name(): t
    for t in (
        WireSample,
        Grant,
        Control,
        Status,
        ProfileState,
        ProfileRequest,
        ProfileResponse,
        PlantTorque,
        PlantState,
    )
}

#: ``WireSample.state`` codes.
STATES = {0: "tracking", 1: "link_lost", 2: "faulted", 3: "stopped"}
#: ``Status.process`` codes.
PROCESSES = {1: "master", 2: "slave", 3: "channel", 4: "bridge", 5: "master-plant", 6: "slave-plant"}
#: ``Status.state`` codes.
STATUS_STATES = {1: "ready", 2: "done", 3: "stopped"}


def rust_type(ctype) -> str:
    """The Rust spelling of a field's ctypes type (``u64``, ``[f64; 2]``), as docs/WIRE.md writes it."""
    if issubclass(ctype, ctypes.Array):
        return f"[{rust_type(ctype._type_)}; {ctype._length_}]"
    names = {
        ctypes.c_uint64: "u64",
        ctypes.c_uint32: "u32",
        ctypes.c_uint8: "u8",
        ctypes.c_double: "f64",
    }
    return names[ctype]
