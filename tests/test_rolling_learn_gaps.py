"""The stroke demonstration is learned on the tick grid: a real-time loop that skipped ticks
under load (coasting through them) leaves gaps in the phase's record, which the stroke's fit
(uniform samples) would refuse; interpolated over, they teach the same stroke."""

from __future__ import annotations

import numpy as np

from student_station.dmp import DMPConfig
from student_station.rolling.phase import _on_tick_grid
from student_station.rolling.reference import StrokeReference
from student_station.rolling.skill import learn_motion

DT = 0.001


def demonstration() -> tuple[np.ndarray, np.ndarray]:
    ref = StrokeReference((0.50, 0.0), 0.25, 0.06, 2.4, 3, -5.0)
    t = DT * np.arange(round(3 * 2.4 / DT))
    return t, np.array([ref.at(ti).x[:2].copy() for ti in t])


def test_a_record_with_skipped_ticks_teaches_the_same_stroke():
    t, xy = demonstration()
    whole = learn_motion(t, xy, 3, -5.0, DMPConfig())
    keep = np.ones(len(t), dtype=bool)
    keep[[1200, 1201, 1202, 3050, 5999]] = False  # 20-30 ms stalls, as under load
    t_grid, xy_grid = _on_tick_grid(t[keep], xy[keep], DT)
    assert len(t_grid) == len(t) and np.allclose(np.diff(t_grid), DT)
    gaps = learn_motion(t_grid, xy_grid, 3, -5.0, DMPConfig())
    assert gaps.tau_s == whole.tau_s
    assert np.allclose(gaps.start, whole.start, atol=1e-6)
    assert np.allclose(gaps.end, whole.end, atol=1e-6)
    scale = np.abs(whole.weights).max()
    assert np.abs(gaps.weights - whole.weights).max() < 0.01 * scale


def test_a_whole_record_is_used_as_it_is():
    t, xy = demonstration()
    t_grid, xy_grid = _on_tick_grid(t, xy, DT)
    assert t_grid is t and xy_grid is xy
