"""The dough under the rolling pin: volume, sinkage, resistance, plastic flow, convergence, and
P2's phenomena (stuck on soft, rides on medium, barely thins on stiff) from the physics alone.

Figures measured with ``tests/dough_press.py`` (an ideal force source on a 5 kg carriage); the
bounds fail at a 1.5× change of the measured value unless the paper's threshold is tighter.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from common.dough import Dough, DoughConfig, RollerConfig
from tests.dough_press import CENTER, TABLE_Z, material, press, roll

SOFT, MEDIUM, STIFF = 450.0, 1200.0, 2500.0  # σ_y of scenarios/dough.toml's doughs (Pa)


@pytest.mark.parametrize(("yield_pa", "press_n"), [(SOFT, 2.0), (SOFT, 5.0), (MEDIUM, 5.0)])
def test_volume_is_conserved_stroke_after_stroke(yield_pa, press_n):
    dough, strokes = roll(material(yield_pa, ripple_m=0.0003, seed=4), press_n, strokes=6)
    assert dough.flowed_m3 > 1e-5  # it did flow (the soft dough at 2 N too)
    assert dough.summary(0.04).volume_error < 1e-12


def test_sinkage_is_deeper_in_softer_dough_and_grows_with_force():
    sink = {s: [press(material(s), n) for n in (1.0, 2.0, 3.0, 4.0, 5.0)] for s in (SOFT, MEDIUM)}
    for s in sink:
        assert np.all(np.diff(sink[s]) > 0.0)  # deeper with the force
    # the same 3 N: 4.24 mm in soft, 1.35 mm in medium (3.2×)
    assert 2.5 < sink[SOFT][2] / sink[MEDIUM][2] < 4.7
    at_3n = [press(material(s), 3.0) for s in (300.0, 450.0, 600.0, 900.0, 1200.0, 2500.0)]
    assert np.all(np.diff(at_3n) < 0.0)  # shallower with the yield stress


def test_rolling_resistance_grows_faster_than_the_force_and_falls_with_yield():
    def p50(yield_pa, press_n):
        _, strokes = roll(material(yield_pa), press_n, strokes=2)
        return float(np.median([s.fy_p50_n for s in strokes]))

    soft = [p50(SOFT, n) for n in (2.0, 3.0, 4.0, 5.0)]  # 0.36, 0.92, 1.74, 2.91 N
    ratio = np.array(soft) / np.array([2.0, 3.0, 4.0, 5.0])
    assert np.all(np.diff(ratio) > 0.0)  # |f_y|/N rises with N: superlinear
    assert 0.12 < ratio[0] < 0.27 and 0.39 < ratio[-1] < 0.87
    at_5n = [p50(s, 5.0) for s in (SOFT, 600.0, 900.0, MEDIUM, STIFF)]
    assert np.all(np.diff(at_5n) < 0.0)  # falls with the yield stress


def test_an_elastic_press_leaves_the_dough_as_it_was():
    dough = Dough(material(MEDIUM, ripple_m=0.0003), RollerConfig(), CENTER, TABLE_Z)
    h0 = dough.h.copy()
    z_rest = TABLE_Z + 0.020 + 0.03
    for k in range(400):  # 0.6 mm in and out again: p = E δ/h stays below σ_y
        depth = 0.0006 * np.sin(np.pi * k / 400)
        contact = dough.step(np.array([CENTER[0], 0.0, z_rest - depth]), np.zeros(3), 0.001)
        assert not contact.yielding
    assert contact.force[2] >= 0.0
    assert np.abs(dough.h - h0).max() <= 1e-12
    # the same press 3 mm deep does flow
    dough.step(np.array([CENTER[0], 0.0, z_rest - 0.003]), np.zeros(3), 0.001)
    assert np.abs(dough.h - h0).max() > 1e-6


def test_the_dough_thins_pass_after_pass_and_lengthens():
    dough, strokes = roll(material(MEDIUM), 5.0, strokes=4)
    thickness = [0.020] + [s.thickness_m for s in strokes]
    length = [0.16] + [s.length_m for s in strokes]
    thinning = -np.diff(thickness)  # 2.02, 1.91, 1.99, 1.80 mm per stroke
    assert np.all(thinning > 1.3e-3) and np.all(thinning < 3.0e-3)
    assert np.all(np.diff(length) > 0.0)  # 160 → 194 → 226 → 263 → 302 mm


def test_the_force_passes_through_the_axis_and_resists_the_motion():
    fresh = Dough(material(MEDIUM), RollerConfig(), CENTER, TABLE_Z)
    pin = np.array([CENTER[0], 0.0, TABLE_Z + 0.03 + 0.014])
    for _ in range(300):  # rolling +y into fresh dough: resisted along −y
        c = fresh.step(pin, np.array([0.0, 0.05, 0.0]), 0.001)
        pin[1] += 0.05e-3
    assert c.force[1] < -0.1 and c.force[2] > 1.0
    assert c.point[1:] == pytest.approx(pin[1:] - [0.05e-3, 0.0])  # on the axis
    sliding = fresh.step(pin, np.array([0.05, 0.0, 0.0]), 0.001, commit=False)
    assert sliding.force[0] < -0.1 * sliding.force[2]  # sliding along the axis: friction


@pytest.mark.parametrize("cell", [(0.01, 0.0005), (0.005, 0.001)])
def test_figures_converge_with_the_grid(cell):
    def figures(cell_m):  # pin 3 mm off the dough's centre line: partial edge slices
        _, s = roll(material(MEDIUM, cell_m=cell_m), 5.0, strokes=3, x_m=CENTER[0] + 0.003)
        return np.median([x.fy_p50_n for x in s]), 0.020 - s[-1].thickness_m

    ref, fine = figures((0.01, 0.001)), figures(cell)
    assert abs(fine[0] - ref[0]) <= 0.03 * ref[0]  # measured ≤ 1%
    assert abs(fine[1] - ref[1]) <= 0.03 * ref[1]


def test_soft_dough_under_the_demonstrated_force_gets_stuck():
    _, strokes = roll(material(SOFT), 5.0, strokes=4)
    assert max(s.fy_max_n for s in strokes[:2]) > 6.0  # P2 Fig. 8: > 6 N is stuck (7.30 N)
    assert strokes[-1].gap_min_m < 1.3e-3  # the pin bottoms out on the table (0.87 mm)
    assert strokes[-1].phi_max > 0.95  # and everything it displaces goes to the bow
    assert strokes[-1].thickness_m < 0.43 * 0.020  # squashed flat (5.7 mm left)


def test_soft_dough_under_a_light_force_rolls_and_medium_under_the_demonstrated_force():
    _, light = roll(material(SOFT), 2.0, strokes=4)
    assert max(s.fy_max_n for s in light) < 0.98  # P2 Fig. 9: < 1 N (0.66 N)
    assert 0.020 - light[-1].thickness_m > 3e-3  # and it thins
    _, medium = roll(material(MEDIUM), 5.0, strokes=4)
    assert max(s.fy_max_n for s in medium) < 2.0  # P2 Fig. 7 (1.54 N)
    assert min(s.gap_min_m for s in medium) > 8e-3  # riding, far from the table


def test_stiff_dough_barely_thins():
    _, strokes = roll(material(STIFF), 5.0, strokes=4)
    assert 0.020 - strokes[-1].thickness_m < 0.3e-3 * 4  # < 0.3 mm a stroke (0.0)
    assert max(s.fy_max_n for s in strokes) < 1.6  # viscoelastic resistance (1.06 N)


def test_rolling_is_deterministic():
    a, _ = roll(material(SOFT, ripple_m=0.0003, seed=7), 5.0, strokes=2)
    b, _ = roll(material(SOFT, ripple_m=0.0003, seed=7), 5.0, strokes=2)
    c, _ = roll(material(SOFT, ripple_m=0.0003, seed=8), 5.0, strokes=2)
    assert np.array_equal(a.h, b.h)
    assert not np.array_equal(a.h, c.h)  # another piece of dough


@pytest.mark.parametrize(
    ("kw", "field"),
    [
        ({"yield_pa": -1.0}, "yield_pa"),
        ({"yield_pa": 1000.0, "modulus_pa": 900.0}, "modulus_pa"),
        ({"thickness_m": 0.5}, "thickness_m"),
        ({"size_m": (0.2, 0.01)}, "size_m[1]"),
        ({"patch_m": (0.1, 0.4)}, "patch_m[0]"),
        ({"viscosity_pa_s": float("nan")}, "viscosity_pa_s"),
    ],
)
def test_bad_dough_configs_name_the_field(kw, field):
    with pytest.raises(ValueError, match="^" + re.escape(field) + " "):
        DoughConfig(**kw)


def test_bad_roller_configs_name_the_field():
    with pytest.raises(ValueError, match="^radius_m "):
        RollerConfig(radius_m=0.0)
