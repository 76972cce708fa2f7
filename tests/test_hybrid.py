"""Hybrid force/position control, P2 (14)-(19): the selection's algebra, the independence of
the two subspaces, and the closed loop on a 5 kg point mass (``tests/rolling_plant.py``)
pressed along z on a stiff spring and on a yielding plateau, its force measured with 0.4 N of
noise through ``ForceKalman`` (without the robot)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from student_station.hybrid import HybridConfig, HybridForcePosition, SelectionConfig
from student_station.kalman import ForceKalman, ForceKalmanConfig
from tests.rolling_plant import DT, Plateau, PointMass, Spring, Stop, force_loop_radius, run_hybrid

F_D = np.array([0.0, 0.0, -5.0])  # press down with 5 N
X0 = np.array([0.4, 0.0, 0.0])


def press(surface, x_d=X0, seconds=3.0, stop=None, cfg=None, filtered=True):
    """The tool at rest at X0 (on the surface if its top is at 0), the controller pressing
    with F_D, the references held at ``x_d``."""
    plant = PointMass(surface, X0, stop=stop)
    kf = None
    if filtered:
        kf = ForceKalman(ForceKalmanConfig())
        kf.reset(plant.force())
    ctl = HybridForcePosition(HybridConfig() if cfg is None else cfg)
    return run_hybrid(plant, ctl, kf, np.asarray(x_d, dtype=float), F_D, seconds)


def last_second(values: np.ndarray) -> np.ndarray:
    return values[-round(1.0 / DT) :]


# -- the algebra -----------------------------------------------------------------------------
@pytest.mark.parametrize("s", [(True, True, False), (False, True, True), (True,) * 3, (False,) * 3])
def test_m_f_is_the_complement_of_m_p(s):
    """P2 (18)-(19): M_p = diag(s), M_f = I − M_p, both diagonal projectors, M_p M_f = 0."""
    sel = SelectionConfig(s)
    np.testing.assert_array_equal(sel.m_p, np.diag(np.array(s, dtype=float)))
    np.testing.assert_array_equal(sel.m_f + sel.m_p, np.eye(3))
    np.testing.assert_array_equal(sel.m_p @ sel.m_f, np.zeros((3, 3)))
    np.testing.assert_array_equal(sel.m_f @ sel.m_f, sel.m_f)


def outputs(ctl_inputs: list[dict], cfg: HybridConfig | None = None) -> np.ndarray:
    """f_task (ticks, 3) of a fresh controller over a sequence of ticks' inputs."""
    ctl = HybridForcePosition(HybridConfig() if cfg is None else cfg)
    return np.array([ctl.step(**kw, dt=DT) for kw in ctl_inputs])


def random_ticks(rng: np.random.Generator, n: int = 50) -> list[dict]:
    names = ("x", "xd", "x_d", "xd_d", "f_d", "f_meas")
    return [{k: rng.normal(size=3) for k in names} for _ in range(n)]


def test_position_axes_ignore_the_force_and_force_axes_ignore_the_position_reference():
    """Changing f_d and f_meas leaves x-y's output bit-identical and changes z's; changing x_d
    and ẋ_d leaves z's bit-identical and changes x-y's (the PI integrating over 50 ticks); a
    NaN force on the position axes reaches nothing."""
    rng = np.random.default_rng(0)
    ticks = random_ticks(rng)
    base = outputs(ticks)
    forces = [kw | {"f_d": kw["f_d"] + 3.0, "f_meas": kw["f_meas"] - 1.0} for kw in ticks]
    moved = [kw | {"x_d": kw["x_d"] + 0.1, "xd_d": kw["xd_d"] - 0.2} for kw in ticks]
    by_force, by_reference = outputs(forces), outputs(moved)
    np.testing.assert_array_equal(by_force[:, :2], base[:, :2])
    assert np.all(np.abs(by_force[:, 2] - base[:, 2]) > 1.0)
    np.testing.assert_array_equal(by_reference[:, 2], base[:, 2])
    assert np.all(np.abs(by_reference[:, :2] - base[:, :2]) > 1.0)
    nan = np.array([np.nan, np.nan, 0.0])
    lost = [kw | {"f_meas": kw["f_meas"] + nan, "f_d": kw["f_d"] + nan} for kw in ticks]
    np.testing.assert_array_equal(outputs(lost), base)


def test_the_force_axis_is_damped_by_d_f_and_the_feedforward_is_optional():
    """At zero force error and rest the force axis commands f_d (feed-forward) or 0 (P2 (16)),
    less D_f ż when moving."""
    tick = {k: np.zeros(3) for k in ("x", "xd", "x_d", "xd_d")} | {"f_d": F_D, "f_meas": F_D}
    assert outputs([tick])[0, 2] == pytest.approx(-5.0, abs=1e-12)
    p2_form = replace(HybridConfig(), feedforward=False)
    assert outputs([tick], p2_form)[0, 2] == pytest.approx(0.0, abs=1e-12)
    moving = tick | {"xd": np.array([0.0, 0.0, 0.01])}
    cfg = HybridConfig()
    assert outputs([moving])[0, 2] == pytest.approx(-5.0 - cfg.d_f_n_s_m * 0.01, abs=1e-12)


def test_a_selection_change_restarts_the_pi_on_the_switched_axes_only():
    """y, z force-controlled for 100 ticks (integrals built up), then y to position and back:
    y's PI starts from zero like a fresh controller's; z's continues as if nothing switched."""
    rng = np.random.default_rng(1)
    ticks = random_ticks(rng, 200)
    yz, only_z = SelectionConfig((True, False, False)), SelectionConfig((True, True, False))
    switching = HybridForcePosition(replace(HybridConfig(), selection=yz))
    steady = HybridForcePosition(replace(HybridConfig(), selection=yz))
    fresh = HybridForcePosition(replace(HybridConfig(), selection=yz))
    for k, kw in enumerate(ticks):
        if k == 100:
            switching.set_selection(only_z)
        if k == 101:
            switching.set_selection(yz)
        a, b = switching.step(**kw, dt=DT), steady.step(**kw, dt=DT)
        assert a[2] == b[2]
        if k >= 101:
            c = fresh.step(**kw, dt=DT)
            assert a[1] == c[1] and a[1] != b[1]


# -- the closed loop -------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("surface", "err_bound", "std_bound"),
    [(Spring(), 0.05, 0.075), (Plateau(), 0.04, 0.12)],
    ids=["spring-20kN/m", "plateau-4N"],
)
def test_the_force_settles_at_f_d_without_chatter(surface, err_bound, std_bound):
    """f_z over the last of 3 s: mean − f_d measured −0.026 N (spring) and −0.021 N (plateau);
    std 0.048 N and 0.081 N, from 0.4 N of sensor noise (no chatter)."""
    f = last_second(press(surface).f[:, 2])
    assert abs(f.mean() - F_D[2]) <= err_bound
    assert f.std() <= std_bound


@pytest.mark.parametrize(
    ("surface", "bound"), [(Spring(), 0.045), (Plateau(), 0.05)], ids=["spring", "plateau"]
)
def test_a_5mm_lower_surface_leaves_the_steady_force_unchanged(surface, bound):
    """The same press on a surface 5 mm lower (the tool starts 5 mm above it, falls and lands):
    the last second's mean f_z moves by 0.022 N (spring) and 0.024 N (plateau); the bound is
    0.3 N. The landing is the force loop's, without an approach stage: it hits 18 N."""
    lower = replace(surface, top_m=surface.top_m - 0.005)
    on, below = press(surface).f[:, 2], press(lower, seconds=4.0).f[:, 2]
    assert abs(last_second(below).mean() - last_second(on).mean()) <= bound


def test_the_position_axes_follow_a_5mm_offset_and_press_a_stop_with_k_times_5mm():
    """x_d, y_d 5 mm off: the free tool moves there (to 1 µm) while pressing; against a rigid
    stop in x (1 MN/m) the stop feels K · 5 mm ± 5% (measured 9.98 N of 10 N)."""
    offset = X0 + np.array([0.005, 0.005, 0.0])
    run = press(Spring(), x_d=offset)
    np.testing.assert_allclose(run.x[-1, :2], offset[:2], atol=1e-6)
    assert abs(last_second(run.f[:, 2]).mean() - F_D[2]) <= 0.05
    k = HybridConfig().k_n_m[0]
    stopped = press(Spring(), x_d=X0 + np.array([0.005, 0.0, 0.0]), stop=Stop(x_m=X0[0]))
    assert last_second(stopped.f[:, 0]).mean() == pytest.approx(k * 0.005, rel=0.05)


# -- stability of the force loop -------------------------------------------------------------
def marginal(fn, lo: float = 0.0, hi: float = 500.0) -> float:
    """The gain at which ``fn(gain)`` (a spectral radius) crosses 1, by bisection."""
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if fn(mid) < 1.0 else (lo, mid)
    return lo


@pytest.mark.parametrize(
    ("m", "k_e", "d_f", "k_fp"),
    [(5.0, 2e4, 100.0, 0.0), (5.0, 2e4, 100.0, 2.0), (8.0, 1e5, 400, 0.5)],
)
def test_on_the_raw_force_the_integral_gain_is_bounded_by_routh(m, k_e, d_f, k_fp):
    """K_fi < D_f (1 + K_fp)/m (the derivation in HybridConfig): the 1 kHz loop's marginal
    gain is 2% above it, 5% on the stiffest contact (measured 20.4, 61.2, 78.9 /s)."""
    cfg = replace(HybridConfig(), d_f_n_s_m=d_f, k_fp=k_fp)
    k_fi = marginal(lambda g: force_loop_radius(m, k_e, replace(cfg, k_fi=g), None))
    assert k_fi == pytest.approx(d_f * (1.0 + k_fp) / m, rel=0.06)


@pytest.mark.parametrize("m", [5.0, 8.0])
@pytest.mark.parametrize(
    ("k_e", "c_e"), [(2e3, 20.0), (2e4, 200.0), (1e5, 600.0)]
)  # the dough (viscoelastic, τ_r = 10 ms) and the pin on the table (MuJoCo's contact)
def test_the_default_gains_are_stable_with_margin_through_the_filter(m, k_e, c_e):
    """Through ForceKalman, the defaults stay stable on the pin's contacts with K_fp × 1.5 or
    K_fi × 1.5 (m = 5-8 kg)."""
    cfg, kf = HybridConfig(), ForceKalmanConfig()
    assert force_loop_radius(m, k_e, cfg, kf, c_e) < 1.0
    assert force_loop_radius(m, k_e, replace(cfg, k_fp=1.5 * cfg.k_fp), kf, c_e) < 1.0
    assert force_loop_radius(m, k_e, replace(cfg, k_fi=1.5 * cfg.k_fi), kf, c_e) < 1.0


def test_the_filter_lag_bounds_the_proportional_gain_and_p1_gains_chatter_through_it():
    """K_fp = 2 with D_f = 100 (P1's force gains, the impedance's damping) is stable on the raw
    force but not through the filter on an undamped contact (marginal K_fp 0.29 at this K_fi
    on 20 kN/m, 5 kg, 0.47 as K_fi → 0): the simulated press chatters."""
    p1 = replace(HybridConfig(), d_f_n_s_m=100.0, k_fp=2.0, k_fi=10.0)
    kf = ForceKalmanConfig()
    k_fp = marginal(lambda g: force_loop_radius(5.0, 2e4, replace(p1, k_fp=g), kf), hi=10.0)
    assert 0.2 <= k_fp <= 0.43  # measured 0.29
    assert force_loop_radius(5.0, 2e4, p1, None) < 1.0
    undamped = Spring(c_n_s_m=0.0)
    raw = last_second(press(undamped, cfg=p1, filtered=False).f[:, 2])
    chatter = last_second(press(undamped, cfg=p1).f[:, 2])
    assert raw.std() <= 0.5 and chatter.std() >= 3.0


# -- configuration ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("k_n_m", (2000.0, -1.0, 2000.0)),
        ("k_n_m", (2000.0, 2000.0)),
        ("d_n_s_m", (100.0, 100.0, float("nan"))),
        ("d_f_n_s_m", -1.0),
        ("k_fp", 101.0),
        ("k_fi", -0.1),
        ("integral_limit_n", 1e3),
        ("feedforward", 1),
    ],
)
def test_bad_hybrid_config_values_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        HybridConfig(**{field: value})


@pytest.mark.parametrize("value", [(True, False), (1, 1, 0)])
def test_a_bad_selection_names_the_field(value):
    with pytest.raises(ValueError, match="position"):
        SelectionConfig(value)
