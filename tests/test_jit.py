"""The compiled kernels: the suite runs them compiled (never numba's interpreter fallback),
each is compiled for its one signature when imported (never inside a control loop), and the
machine code is cached inside the Python environment."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

import common.dynamics
import common.task_control
import student_station.learner.afo
from common.jit import cache_is_empty

KERNELS = [
    common.dynamics.task_terms,
    common.task_control._task_torque,
    student_station.learner.afo.afo_step,
]


def test_kernels_are_compiled_once_for_their_signature():
    assert not numba.config.DISABLE_JIT
    for k in KERNELS:
        assert len(k.signatures) == 1, k  # compiled at import, for one signature


def test_a_call_outside_the_signature_is_refused_not_compiled():
    k = common.task_control._limit
    with pytest.raises(TypeError, match="No matching definition"):
        k(np.zeros(7, dtype=np.float32), np.zeros(7), 0.9, 20.0)
    assert len(k.signatures) == 1


def test_the_cache_lives_in_the_environment():
    root = Path(os.environ["NUMBA_CACHE_DIR"])
    assert root.resolve().is_relative_to(Path(sys.prefix).resolve())
    assert not cache_is_empty()
    assert any(root.rglob("*.nbc"))  # the machine code itself
