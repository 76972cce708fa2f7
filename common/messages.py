"""Wire messages: the versioned msgpack schema and its validation.

:func:`encode` / :func:`decode` are pure; :class:`~common.receiver.Receiver` is the stateful
validator one station keeps for its peer's stream. Every rejection is a
:class:`~common.errors.MessageError` whose ``kind`` is the counter it belongs to.
"""

from __future__ import annotations

import math
import reprlib
from dataclasses import dataclass, field
from typing import NamedTuple

import msgpack
import numpy as np

from common.codec import FixedLayout, pack, student_values, teacher_values, unpack
from common.errors import MessageError
from common.rolling_messages import (
    ROLLING_CLASS,
    ROLLING_LAYOUT,
    RollingStudentState,
    RollingTeacherState,
    build,
    flatten,
    rolling_bounds,
)

SCHEMA_VERSION = 2  # 2: the teacher's e_in_f (TDPA force channel)
KINDS = ("teacher", "student", "rolling_teacher", "rolling_student")

#: Rejections of the content of one message (results.json ``network.rejected``).
CONTENT_REJECTIONS = (
    "malformed",
    "version",
    "schema",
    "wrong_type",
    "wrong_length",
    "non_finite",
    "out_of_range",
)

_SEQ_END = 2**63
_repr = reprlib.Repr()  # bounded repr for details: hostile values can be deep or long
_repr.maxlevel, _repr.maxlist, _repr.maxdict = 2, 4, 4
_repr.maxstring = _repr.maxother = _repr.maxlong = 40


def _equal(a: tuple, b: object) -> bool:
    """Equality by value, numpy arrays compared element-wise."""
    if type(b) is not type(a):
        return NotImplemented
    return all(np.array_equal(u, v) for u, v in zip(a, b, strict=True))


class TeacherState(NamedTuple):
    """The teacher station's state. Vectors are float64 arrays of shape (3,), base frame, SI.
    Immutable; equal by value; not hashable."""

    seq: int
    t: float  # sender time, s
    x: np.ndarray  # TR end-effector position, m
    xd: np.ndarray  # TR end-effector velocity, m/s
    f_h: np.ndarray  # operator force on the TR, N
    e_in: float = 0.0  # TDPA: cumulative energy into the channel at this port, J (>= 0)
    e_out: float = 0.0  # TDPA: cumulative energy out of the channel at this port, J (>= 0)
    e_in_f: float = 0.0  # TDPA: cumulative energy into the forwarded-force channel, J (>= 0)

    __eq__ = _equal
    __hash__ = None  # type: ignore[assignment]


class StudentState(NamedTuple):
    """The student station's state. Vectors are float64 arrays of shape (3,), base frame, SI.
    Immutable; equal by value; not hashable."""

    seq: int
    t: float  # sender time, s
    x: np.ndarray  # SR end-effector position, m
    xd: np.ndarray  # SR end-effector velocity, m/s
    f_ext: np.ndarray  # contact force the SR applies to its environment, N (-z = pressing down)
    eta: float  # autonomy level, P1 (18)-(21), in [0, 1]
    x_ref: np.ndarray  # learned motion reference (DMP), m
    f_ref: np.ndarray  # learned force reference, N
    omega: float  # learned base frequency, rad/s (>= 0)
    e_in: float = 0.0  # TDPA, J, as in TeacherState
    e_out: float = 0.0

    __eq__ = _equal
    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True)
class MessageLimits:
    """Magnitude limits a received message must respect (per vector component)."""

    max_bytes: int = 4096
    max_position_m: float = 3.0
    max_velocity_m_s: float = 10.0
    max_force_n: float = 1000.0
    max_omega_rad_s: float = 100.0
    max_energy_j: float = 1e9
    max_age_s: float | None = 1.0  # stale if receiver_now - t exceeds it; None disables
    max_future_s: float = 1.0  # t more than this ahead of receiver_now is out_of_range
    # (lo, hi) per bounded field, derived once from the limits above.
    _bounds: dict[str, tuple[float, float]] = field(init=False, repr=False, compare=False)
    _slot_bounds: dict[str, tuple[np.ndarray, np.ndarray]] = field(
        init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        if type(self.max_bytes) is not int or self.max_bytes <= 0:
            raise ValueError(f"max_bytes must be a positive int, got {self.max_bytes!r}")
        for name in (
            "max_position_m",
            "max_velocity_m_s",
            "max_force_n",
            "max_omega_rad_s",
            "max_energy_j",
            "max_age_s",
            "max_future_s",
        ):
            value = getattr(self, name)
            if value is None and name == "max_age_s":
                continue
            if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
                raise ValueError(f"{name} must be a positive number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
        p, v, f = self.max_position_m, self.max_velocity_m_s, self.max_force_n
        e = (0.0, float(self.max_energy_j))
        bounds = {
            "x": (-p, p),
            "xd": (-v, v),
            "f_h": (-f, f),
            "f_ext": (-f, f),
            "x_ref": (-p, p),
            "f_ref": (-f, f),
            "eta": (0.0, 1.0),
            "omega": (0.0, float(self.max_omega_rad_s)),
            "e_in": e,
            "e_out": e,
            "e_in_f": e,
            **rolling_bounds(p, v, f),
        }
        object.__setattr__(self, "_bounds", bounds)
        # the same per value slot of each kind's fixed layout, after seq (no bound: finite)
        slot_bounds = {}
        for kind, fixed in _FIXED.items():
            names = [slot.partition("[")[0] for slot in fixed.slots[1:]]
            free = (-math.inf, math.inf)
            lo = np.array([bounds.get(n, free)[0] for n in names])
            hi = np.array([bounds.get(n, free)[1] for n in names])
            slot_bounds[kind] = (lo, hi)
        object.__setattr__(self, "_slot_bounds", slot_bounds)


Message = TeacherState | StudentState | RollingTeacherState | RollingStudentState

# Field layout per kind, in dataclass order: name -> "seq" | "scalar" | "vector".
_LAYOUT = {
    "teacher": {
        "seq": "seq",
        "t": "scalar",
        "x": "vector",
        "xd": "vector",
        "f_h": "vector",
        "e_in": "scalar",
        "e_out": "scalar",
        "e_in_f": "scalar",
    },
    "student": {
        "seq": "seq",
        "t": "scalar",
        "x": "vector",
        "xd": "vector",
        "f_ext": "vector",
        "eta": "scalar",
        "x_ref": "vector",
        "f_ref": "vector",
        "omega": "scalar",
        "e_in": "scalar",
        "e_out": "scalar",
    },
    **ROLLING_LAYOUT,
}
_CLASS = {"teacher": TeacherState, "student": StudentState, **ROLLING_CLASS}
_ROLLING_KIND = {RollingTeacherState: "rolling_teacher", RollingStudentState: "rolling_student"}
_KEYS = {kind: frozenset(layout) | {"v", "k"} for kind, layout in _LAYOUT.items()}
_FIXED = {kind: FixedLayout(kind, SCHEMA_VERSION, layout) for kind, layout in _LAYOUT.items()}


def encode(msg: Message) -> bytes:
    """The msgpack payload of ``msg``: a map of the field names plus ``v`` and ``k``, in the
    fixed layout of :mod:`common.codec` (every number a float64, ``seq`` a uint64)."""
    if type(msg) is TeacherState:
        fixed = _FIXED["teacher"]
        values = np.empty(len(fixed.slots) - 1)
        teacher_values(msg.t, msg.x, msg.xd, msg.f_h, msg.e_in, msg.e_out, msg.e_in_f, values)
    elif type(msg) is StudentState:
        fixed = _FIXED["student"]
        values = np.empty(len(fixed.slots) - 1)
        student_values(
            msg.t, msg.x, msg.xd, msg.f_ext, msg.eta, msg.x_ref, msg.f_ref, msg.omega, msg.e_in,
            msg.e_out, values,
        )  # fmt: skip
    elif type(msg) in _ROLLING_KIND:
        kind = _ROLLING_KIND[type(msg)]
        fixed = _FIXED[kind]
        values = flatten(msg, _LAYOUT[kind])
    else:
        raise TypeError(f"encode expects a station message, got {type(msg).__name__}")
    seq = int(msg.seq)
    if not 0 <= seq < _SEQ_END:
        raise ValueError(f"seq must be in [0, 2**63), got {seq}")
    out = np.empty(fixed.size, dtype=np.uint8)
    pack(fixed.template, fixed.offsets, seq, values, out)
    return out.tobytes()


def _from_values(expect: str, seq: int, v: np.ndarray) -> Message:
    """The message of a fixed-layout payload's values (field order after seq)."""
    if expect in ROLLING_LAYOUT:
        return build(expect, seq, v)
    s = v.tolist()
    v.flags.writeable = False  # a decoded message is shared (Receiver.last)
    if expect == "teacher":  # t, x, xd, f_h, e_in, e_out, e_in_f
        return TeacherState(seq, s[0], v[1:4], v[4:7], v[7:10], s[10], s[11], s[12])
    # t, x, xd, f_ext, eta, x_ref, f_ref, omega, e_in, e_out
    return StudentState(
        seq, s[0], v[1:4], v[4:7], v[7:10], s[10], v[11:14], v[14:17], s[17], s[18], s[19]
    )


def decode(payload: bytes, expect: str, limits: MessageLimits) -> Message:
    """Parse and validate one payload from a ``expect`` ("teacher"/"student") peer.

    Raises only :class:`MessageError` (for any payload); ValueError for an unknown ``expect``.
    """
    layout = _LAYOUT.get(expect)
    if layout is None:
        raise ValueError(f"expect must be one of {KINDS}, got {expect!r}")
    fixed = _FIXED[expect]
    size_ok = len(payload) == fixed.size <= limits.max_bytes if type(payload) is bytes else False
    if size_ok:  # what the stations send
        values = np.empty(len(fixed.slots) - 1)
        lo, hi = limits._slot_bounds[expect]
        buf = np.frombuffer(payload, dtype=np.uint8)
        seq = unpack(buf, fixed.template, fixed.mask, fixed.offsets, values, lo, hi)
        if seq >= 0:
            return _from_values(expect, seq, values)
    data = _unpack(payload, limits.max_bytes)
    _check_header(data, expect)
    bounds = limits._bounds
    values = {}
    for name, shape in layout.items():
        raw = data[name]
        if shape == "vector":
            values[name] = _vector(name, raw, bounds[name])
        elif shape == "scalar":
            values[name] = _scalar(name, raw, bounds.get(name))
        else:
            values[name] = _seq(raw)
    return _CLASS[expect](**values)


def _unpack(payload: bytes, max_bytes: int) -> dict:
    if isinstance(payload, memoryview):
        size = payload.nbytes
    elif isinstance(payload, bytes | bytearray):
        size = len(payload)
    else:
        raise MessageError("malformed", f"payload must be bytes, got {type(payload).__name__}")
    if size > max_bytes:
        raise MessageError("malformed", f"payload of {size} bytes exceeds max_bytes={max_bytes}")
    try:
        data = msgpack.unpackb(
            payload,
            raw=False,
            strict_map_key=True,
            max_str_len=256,
            max_bin_len=256,
            max_array_len=64,
            max_map_len=64,
            max_ext_len=64,
        )
    except Exception as exc:  # msgpack raises ValueError subclasses, UnicodeError, StackError...
        raise MessageError("malformed", f"payload is not one msgpack object: {exc!r}") from None
    if type(data) is not dict:
        raise MessageError("malformed", f"payload must be a msgpack map, got {_show(data)}")
    return data


def _check_header(data: dict, expect: str) -> None:
    expected = _KEYS[expect]
    keys_ok = data.keys() == expected
    if not keys_ok:
        bad_keys = [key for key in data if type(key) is not str]
        if bad_keys:
            raise MessageError("malformed", f"map keys must be strings, got {_show(bad_keys)}")
    if "v" not in data:
        raise MessageError("version", f"v (schema version) missing, expected {SCHEMA_VERSION}")
    v = data["v"]
    if type(v) is not int or v != SCHEMA_VERSION:
        raise MessageError("version", f"v = {_show(v)}, expected {SCHEMA_VERSION}")
    if "k" not in data:
        raise MessageError("schema", f"k (message kind) missing, expected {expect!r}")
    k = data["k"]
    if type(k) is not str or k != expect:
        raise MessageError("schema", f"k = {_show(k)}, expected {expect!r}")
    if not keys_ok:
        missing = sorted(expected - data.keys())
        if missing:
            raise MessageError("schema", f"field(s) {', '.join(missing)} missing")
        unknown = sorted(map(_show, data.keys() - expected))
        raise MessageError("schema", f"unknown field(s) {', '.join(unknown)}")


def _seq(raw: object) -> int:
    if type(raw) is not int or not 0 <= raw < _SEQ_END:
        raise MessageError("wrong_type", f"seq must be an int in [0, 2**63), got {_show(raw)}")
    return raw


def _number(name: str, raw: object) -> float:
    """A finite float from a msgpack int or float (never a bool)."""
    if type(raw) is float:
        value = raw
    elif type(raw) is int:
        value = float(raw)  # msgpack ints are at most 64 bits: always representable
    else:
        raise MessageError("wrong_type", f"{name} must be a number, got {_show(raw)}")
    if not math.isfinite(value):
        raise MessageError("non_finite", f"{name} = {value!r} is not finite")
    return value


def _scalar(name: str, raw: object, bound: tuple[float, float] | None) -> float:
    value = _number(name, raw)
    if bound is not None and not bound[0] <= value <= bound[1]:
        raise MessageError("out_of_range", f"{name} = {value!r} outside [{bound[0]}, {bound[1]}]")
    return value


def _vector(name: str, raw: object, bound: tuple[float, float]) -> np.ndarray:
    if type(raw) is not list:
        raise MessageError("wrong_type", f"{name} must be a list of 3 numbers, got {_show(raw)}")
    if len(raw) != 3:
        raise MessageError("wrong_length", f"{name} must have 3 components, got {len(raw)}")
    lo, hi = bound
    for item in raw:
        # Fast path: a float in range is finite. Anything else is explained by _scalar.
        if type(item) is not float or not lo <= item <= hi:
            for i, each in enumerate(raw):
                _scalar(f"{name}[{i}]", each, bound)
            break
    out = np.array(raw, dtype=np.float64)
    out.flags.writeable = False  # a decoded message is shared (Receiver.last): keep it immutable
    return out


def _show(value: object) -> str:
    """A short, safe repr of a (possibly hostile) decoded value."""
    return f"{_repr.repr(value)} ({type(value).__name__})"
