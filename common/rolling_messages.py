"""The rolling stations' messages (P2): their fields, layouts and bounds.

Two more kinds of :mod:`common.messages`' schema, ``rolling_teacher`` and ``rolling_student``,
encoded, validated and counted like the periodic stations' (a periodic station rejects them by
their kind). Integers (mode, phase, stage…) travel as float64 and are bounded; the stations
round them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


def _equal(a: tuple, b: object) -> bool:
    if type(b) is not type(a):
        return NotImplemented
    return all(np.array_equal(u, v) for u, v in zip(a, b, strict=True))


class RollingTeacherState(NamedTuple):
    """The teacher arm as P2's haptic device. Vectors (3,), base frame, SI."""

    seq: int
    t: float  # sender time, s
    x: np.ndarray  # the handle's position, m
    xd: np.ndarray  # its velocity, m/s
    f_h: np.ndarray  # the operator's force on the handle, N
    mode: float  # the phase's control (rolling_spec.Control's order), 0-3
    gamma: float  # γ of P2 (11): 1 while the operator corrects (the button)
    u: np.ndarray  # the device output of P2 (22), N
    phase: float  # the scenario phase the teacher is in (−1: none yet)
    scn: float  # CRC-32 of the scenario file (both stations must run the same)
    done: float  # 1: the operator has finished its part of the phase

    __eq__ = _equal
    __hash__ = None  # type: ignore[assignment]


class RollingStudentState(NamedTuple):
    """The rolling student. Vectors (3,), base frame, SI."""

    seq: int
    t: float
    x: np.ndarray  # the pin's axis, m
    xd: np.ndarray
    f_kf: np.ndarray  # the Kalman-filtered contact force the pin applies to the dough, N
    phase: float  # the phase it works on (−1: none)
    stage: float  # rolling.Stage, 0-6 (6: the phase is done)
    stroke: float  # the stroke it is in (−1: not rolling)
    sphase: float  # the stroke's phase, [0, 1]
    beta: float  # β of P2 (20)
    delta_n: float  # δy of P2 (21)-(22), N
    h_n: float  # the learned correction Δ̂ at this phase, N
    dough: np.ndarray  # the operator's view of the dough: sinkage (m), thickness (m), thinning

    __eq__ = _equal
    __hash__ = None  # type: ignore[assignment]


ROLLING_LAYOUT = {
    "rolling_teacher": {
        "seq": "seq", "t": "scalar", "x": "vector", "xd": "vector", "f_h": "vector",
        "mode": "scalar", "gamma": "scalar", "u": "vector", "phase": "scalar", "scn": "scalar",
        "done": "scalar",
    },
    "rolling_student": {
        "seq": "seq", "t": "scalar", "x": "vector", "xd": "vector", "f_kf": "vector",
        "phase": "scalar", "stage": "scalar", "stroke": "scalar", "sphase": "scalar",
        "beta": "scalar", "delta_n": "scalar", "h_n": "scalar", "dough": "vector",
    },
}  # fmt: skip
ROLLING_CLASS = {"rolling_teacher": RollingTeacherState, "rolling_student": RollingStudentState}


def rolling_bounds(position_m: float, velocity_m_s: float, force_n: float) -> dict:
    """(lo, hi) of each rolling field from the limits of :class:`MessageLimits`."""
    return {
        "f_kf": (-force_n, force_n),
        "u": (-force_n, force_n),
        "mode": (0.0, 3.0),
        "gamma": (0.0, 1.0),
        "phase": (-1.0, 255.0),
        "scn": (0.0, 4294967295.0),
        "done": (0.0, 1.0),
        "stage": (0.0, 6.0),
        "stroke": (-1.0, 1000.0),
        "sphase": (0.0, 1.0),
        "beta": (0.0, 1.0),
        "delta_n": (-force_n, force_n),
        "h_n": (-force_n, force_n),
        "dough": (-position_m, position_m),
    }


def flatten(msg: RollingTeacherState | RollingStudentState, layout: dict) -> np.ndarray:
    """The message's values after seq, in layout order (vectors as three slots)."""
    out = []
    for name, shape in layout.items():
        if shape == "seq":
            continue
        value = getattr(msg, name)
        out.extend(np.asarray(value, dtype=float).tolist() if shape == "vector" else [value])
    return np.array(out, dtype=float)


def build(kind: str, seq: int, values: np.ndarray):
    """The message of kind ``kind`` from its values after seq (a decoded fixed payload)."""
    layout, fields, i = ROLLING_LAYOUT[kind], {"seq": seq}, 0
    v = values
    v.flags.writeable = False
    for name, shape in layout.items():
        if shape == "seq":
            continue
        if shape == "vector":
            fields[name] = v[i : i + 3]
            i += 3
        else:
            fields[name] = float(v[i])
            i += 1
    return ROLLING_CLASS[kind](**fields)
