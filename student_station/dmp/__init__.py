"""Discrete DMPs of P2 §III.A: canonical system (9), basis and forcing term (7)-(8), the
transformation system with its coupling term (6), (10), learning from a demonstration and its
strokes, and the chaining of segments (12)-(13). Pure numpy (and compiled kernels), no I/O."""

from student_station.dmp.basis import DiscreteBasis
from student_station.dmp.canonical import Canonical, phase
from student_station.dmp.config import DMPConfig
from student_station.dmp.dmp import DiscreteDMP
from student_station.dmp.fit import (
    Stroke,
    average_stroke,
    fit_forcing,
    scaled_dims,
    smooth_derivatives,
    split_strokes,
)
from student_station.dmp.sequence import Segment, StrokeSequence, strokes

__all__ = [
    "Canonical",
    "DMPConfig",
    "DiscreteBasis",
    "DiscreteDMP",
    "Segment",
    "Stroke",
    "StrokeSequence",
    "average_stroke",
    "fit_forcing",
    "phase",
    "scaled_dims",
    "smooth_derivatives",
    "split_strokes",
    "strokes",
]
