"""Scenario files: the reference scenario, the Fourier axes, and every kind of bad file."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from common.errors import ScenarioError
from common.scenario import (
    FourierAxis,
    OperatorSpec,
    default_scenario_path,
    load_scenario,
    parse_scenario,
)

REPO = Path(__file__).resolve().parent.parent
PAPER = REPO / "scenarios" / "paper.toml"

GOOD = """\
name = "tiny"
center = [0.45, 0.0]

[operator]
stiffness = 600.0
damping = 40.0

[[skill]]
name = "A"
omega = 2.0
demo = 5.0
hands_off = 2.0
x  = { mean = 0.0, cos = [0.05], sin = [0.0] }
y  = { mean = 0.0, cos = [0.0],  sin = [0.05] }
fz = { mean = -10.0, cos = [3.0] }

[[skill]]
name = "B"
omega = 3.0
demo = 4.0
hands_off = 1.0
x  = { sin = [0.05] }
y  = { cos = [0.0, 0.03] }
fz = { mean = -5.0 }
"""


def write(tmp_path: Path, text: str, name: str = "bad.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def error_of(path: Path) -> str:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    return str(info.value)


# --- the reference scenario -------------------------------------------------------------------


def test_paper_loads_with_five_skills():
    sc = load_scenario(PAPER)
    assert sc.name == "paper"
    assert sc.center == (0.45, 0.0)
    assert sc.operator == OperatorSpec(600.0, 40.0)
    assert [s.name for s in sc.skills] == ["S1", "S2", "S3", "S4", "S5"]
    assert [s.omega for s in sc.skills] == [2.4, 2.4, 3.1, 1.5, 1.3]
    assert sc.path == str(PAPER)


def test_paper_start_times_are_cumulative():
    sc = load_scenario(PAPER)
    t = 0.0
    for s in sc.skills:
        assert s.t_start == pytest.approx(t)
        assert s.t_hands_off == pytest.approx(t + s.demo_s)
        assert s.t_end == pytest.approx(t + s.demo_s + s.hands_off_s)
        t = s.t_end
    assert sc.duration_s == pytest.approx(sum(s.demo_s + s.hands_off_s for s in sc.skills))
    assert sc.duration_s == pytest.approx(225.0)


def test_skill_at_windows():
    sc = load_scenario(PAPER)
    assert sc.skill_at(-0.001) is None
    assert sc.skill_at(0.0) == (0, sc.skills[0])
    assert sc.skill_at(44.999)[0] == 0  # S1's hands-off
    assert sc.skill_at(45.0)[0] == 1
    assert sc.skill_at(sc.duration_s - 1e-6)[0] == 4
    assert sc.skill_at(sc.duration_s) is None


def test_paper_s1_is_a_clockwise_circle():
    s1 = load_scenario(PAPER).skills[0]
    theta = np.linspace(0.0, 2.0 * np.pi, 101)
    p = s1.position(theta)
    assert p.shape == (2, 101)
    np.testing.assert_allclose(np.hypot(p[0], p[1]), 0.08, atol=1e-12)
    cross = p[0] * s1.position_rate(theta)[1] - p[1] * s1.position_rate(theta)[0]
    assert np.all(cross < 0)  # angular momentum about z negative: clockwise seen from above


def test_default_scenario_path_is_the_paper():
    path = default_scenario_path()
    assert path.is_file()
    assert load_scenario(path).name == "paper"


def test_good_file_defaults_and_uneven_harmonics(tmp_path):
    sc = load_scenario(write(tmp_path, GOOD, "good.toml"))
    b = sc.skills[1]
    assert b.t_start == pytest.approx(7.0)
    assert b.x == FourierAxis(0.0, (), (0.05,))
    assert b.y.cos == (0.0, 0.03) and b.y.sin == ()
    assert b.fz.value(1.234) == -5.0
    mean, cos, sin = b.coefficients()
    np.testing.assert_array_equal(mean, [0.0, 0.0, -5.0])
    np.testing.assert_array_equal(cos, [[0.0, 0.0], [0.0, 0.03], [0.0, 0.0]])
    np.testing.assert_array_equal(sin, [[0.05, 0.0], [0.0, 0.0], [0.0, 0.0]])


def test_operator_table_is_optional(tmp_path):
    text = GOOD.replace("[operator]\nstiffness = 600.0\ndamping = 40.0\n", "")
    assert load_scenario(write(tmp_path, text)).operator == OperatorSpec(600.0, 40.0)


# --- Fourier axes -----------------------------------------------------------------------------


def test_fourier_value_and_rate_analytic():
    ax = FourierAxis(mean=0.5, cos=(1.0, 0.0, -0.2), sin=(0.3, 0.7))
    for th in (0.0, 0.4, 2.0, -3.1):
        v = 0.5 + math.cos(th) - 0.2 * math.cos(3 * th)
        v += 0.3 * math.sin(th) + 0.7 * math.sin(2 * th)
        r = -math.sin(th) + 0.6 * math.sin(3 * th) + 0.3 * math.cos(th) + 1.4 * math.cos(2 * th)
        assert ax.value(th) == pytest.approx(v, abs=1e-14)
        assert ax.rate(th) == pytest.approx(r, abs=1e-14)
    assert isinstance(ax.value(0.1), float)
    assert ax.value(np.zeros((4, 3))).shape == (4, 3)
    assert FourierAxis(2.0).value(1.0) == 2.0 and FourierAxis(2.0).rate(1.0) == 0.0


coef = st.lists(st.floats(-1.0, 1.0), max_size=8)


@settings(max_examples=50, deadline=None)
@given(st.floats(-1.0, 1.0), coef, coef, st.floats(-10.0, 10.0))
def test_fourier_rate_matches_finite_difference(mean, c, s, theta):
    ax = FourierAxis(mean, tuple(c), tuple(s))
    h = 1e-6
    fd = (ax.value(theta + h) - ax.value(theta - h)) / (2 * h)
    assert ax.rate(theta) == pytest.approx(fd, abs=1e-6)


def test_vectorised_matches_scalar():
    ax = FourierAxis(0.1, (0.2, 0.3), (0.4,))
    th = np.linspace(-5, 5, 17)
    np.testing.assert_allclose(ax.value(th), [ax.value(t) for t in th], atol=1e-15)
    np.testing.assert_allclose(ax.rate(th), [ax.rate(t) for t in th], atol=1e-15)


# --- bad files --------------------------------------------------------------------------------


def test_missing_file(tmp_path):
    msg = error_of(tmp_path / "nowhere.toml")
    assert "nowhere.toml" in msg and "not found" in msg


def test_toml_syntax_error(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace('name = "tiny"', 'name = "tiny')))
    assert "bad.toml" in msg and "invalid TOML" in msg and "line 1" in msg


def test_unknown_top_level_key(tmp_path):
    msg = error_of(write(tmp_path, "speed = 3\n" + GOOD))
    assert "bad.toml: speed: unknown key 'speed' in top level" in msg
    assert "valid keys: name, center, operator, skill" in msg


def test_unknown_skill_key(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace("omega = 3.0", "omega = 3.0\nfreq = 1.0")))
    assert "bad.toml: skill[1].freq: unknown key 'freq' in skill[1]" in msg
    assert "valid keys: name, omega, demo, hands_off, x, y, fz" in msg


def test_unknown_axis_key(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace("x  = { sin", "x  = { amp = 1.0, sin")))
    assert "bad.toml: skill[1].x.amp: unknown key 'amp' in skill[1].x" in msg
    assert "valid keys: mean, cos, sin" in msg


def test_unknown_operator_key(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace("damping = 40.0", "damping = 40.0\nmass = 2.0")))
    assert "bad.toml: operator.mass: unknown key 'mass' in operator" in msg


def test_missing_omega(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace("omega = 2.0\n", "")))
    assert "bad.toml: skill[0].omega: missing required key in skill[0]" in msg


def test_missing_center(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace("center = [0.45, 0.0]\n", "")))
    assert "bad.toml: center: missing required key in top level" in msg


def test_negative_omega(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace("omega = 3.0", "omega = -1.0")))
    assert msg.endswith("bad.toml: skill[1].omega: must be a number > 0 and <= 20 rad/s, got -1.0")


def test_too_fast_omega(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace("omega = 3.0", "omega = 25")))
    assert "skill[1].omega: must be a number > 0 and <= 20 rad/s, got 25" in msg


def test_bool_is_not_a_number(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace("demo = 5.0", "demo = true")))
    assert "bad.toml: skill[0].demo: must be a number > 0 s, got True" in msg


def test_nan(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace("mean = -10.0", "mean = nan")))
    assert "bad.toml: skill[0].fz.mean: must be finite" in msg and "got nan" in msg


def test_inf_in_array(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace("cos = [3.0]", "cos = [3.0, inf]")))
    assert "bad.toml: skill[0].fz.cos[1]: must be finite" in msg and "got inf" in msg


def test_string_in_array(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace("cos = [3.0]", 'cos = ["3"]')))
    assert "bad.toml: skill[0].fz.cos[0]: must be a number, got '3'" in msg


def test_too_large_motion_amplitude(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace("cos = [0.05], sin = [0.0]", "cos = [0.2, 0.15]")))
    assert "bad.toml: skill[0].x: amplitude |mean| + Σ|cos| + Σ|sin| must be <= 0.3 m" in msg
    assert "got 0.35" in msg


def test_too_large_force_amplitude(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace("mean = -5.0", "mean = -160.0")))
    assert "bad.toml: skill[1].fz: amplitude" in msg and "<= 150 N, got 160.0" in msg


def test_too_many_harmonics(tmp_path):
    text = GOOD.replace("x  = { sin = [0.05] }", "x  = { sin = [0.0, 0, 0, 0, 0, 0, 0, 0, 0] }")
    msg = error_of(write(tmp_path, text))
    assert "bad.toml: skill[1].x.sin: must hold at most 8 harmonics" in msg


def test_no_skills(tmp_path):
    head = GOOD.split("[[skill]]")[0]
    msg = error_of(write(tmp_path, head))
    assert "bad.toml: skill: missing required key in top level" in msg
    msg = error_of(write(tmp_path, "skill = []\n" + head))
    assert "bad.toml: skill: must hold at least one skill, got []" in msg


def test_skill_as_single_table(tmp_path):
    text = GOOD.split("[[skill]]")[0] + "[skill]\n" + GOOD.split("[[skill]]")[1]
    msg = error_of(write(tmp_path, text))
    assert "bad.toml: skill: must be an array of tables ([[skill]])" in msg


def test_duplicate_skill_names(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace('name = "B"', 'name = "A"')))
    assert "bad.toml: skill[1].name: must be unique, already used by skill[0], got 'A'" in msg


def test_wrong_center_length(tmp_path):
    text = GOOD.replace("center = [0.45, 0.0]", "center = [0.45, 0.0, 0.1]")
    msg = error_of(write(tmp_path, text))
    assert "bad.toml: center: must be an array of 2 numbers [x, y] in m" in msg
    assert msg.endswith("got [0.45, 0.0, 0.1]")


def test_center_too_far(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace("center = [0.45, 0.0]", "center = [1.2, 0.0]")))
    assert "bad.toml: center: must lie within 1 m of the base, got [1.2, 0.0]" in msg


def test_operator_ranges(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace("stiffness = 600.0", "stiffness = 0.0")))
    assert "bad.toml: operator.stiffness: must be a number > 0 and <= 10000 N/m, got 0.0" in msg
    msg = error_of(write(tmp_path, GOOD.replace("damping = 40.0", "damping = -1")))
    assert "bad.toml: operator.damping: must be a number >= 0 and <= 1000 N s/m, got -1" in msg


def test_negative_hands_off_and_zero_allowed(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace("hands_off = 2.0", "hands_off = -0.5")))
    assert "bad.toml: skill[0].hands_off: must be a number >= 0 s, got -0.5" in msg
    sc = load_scenario(write(tmp_path, GOOD.replace("hands_off = 2.0", "hands_off = 0")))
    assert sc.skills[1].t_start == pytest.approx(5.0)


def test_wrong_type_name_and_axis(tmp_path):
    msg = error_of(write(tmp_path, GOOD.replace('name = "A"', "name = 3")))
    assert "bad.toml: skill[0].name: must be a non-empty string, got 3" in msg
    msg = error_of(write(tmp_path, GOOD.replace("fz = { mean = -5.0 }", "fz = -5.0")))
    assert "bad.toml: skill[1].fz: must be a table, got -5.0" in msg


def test_parse_scenario_names_its_source():
    with pytest.raises(ScenarioError, match=r"^<memory>: top level: must be a table"):
        parse_scenario([], "<memory>")  # type: ignore[arg-type]
