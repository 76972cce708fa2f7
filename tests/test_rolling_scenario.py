"""Rolling scenario files: the dough experiment, dispatch on ``kind``, and bad variants."""

from __future__ import annotations

import copy
import tomllib
import zlib
from pathlib import Path

import pytest

from common.errors import ScenarioError
from common.rolling_scenario import (
    Control,
    CorrectSpec,
    ExpectSpec,
    RollingScenario,
    load_any_scenario,
    load_rolling_scenario,
    parse_rolling_scenario,
)
from common.scenario import FourierAxis, Scenario, load_scenario

REPO = Path(__file__).resolve().parent.parent
DOUGH = REPO / "scenarios" / "dough.toml"
PAPER = REPO / "scenarios" / "paper.toml"
DRAWN = REPO / "scenarios" / "drawn-0.toml"


def dough_data() -> dict:
    return tomllib.loads(DOUGH.read_text())


def parse(data: dict, source: str = "dough.toml") -> RollingScenario:
    return parse_rolling_scenario(data, source, 0)


# --- the dough experiment -----------------------------------------------------------------------


def test_dough_loads_with_its_phases_and_doughs():
    sc = load_rolling_scenario(DOUGH)
    assert sc.name == "dough" and sc.center == (0.5, 0.0) and sc.path == str(DOUGH)
    assert [p.name for p in sc.phases] == [
        "demo-motion", "demo-force", "reproduce-medium", "fail-soft", "fail-stiff",
        "correct-soft", "replay-soft",
    ]  # fmt: skip
    assert list(sc.doughs) == ["medium", "soft-a", "soft-c", "soft-b", "stiff"]
    assert sc.doughs["soft-a"].yield_pa == 450.0
    soft_c = sc.doughs["soft-c"]
    assert (soft_c.thickness_m, soft_c.size_m, soft_c.seed) == (0.021, (0.19, 0.16), 3)
    assert sc.doughs["stiff"].modulus_pa == 40000.0
    assert sc.roller.offset_m == 0.11 and sc.roller.radius_m == 0.03
    assert sc.operator.reaction_s == 0.2 and sc.operator.perception_hz == 5.0
    assert sc.criteria.stuck_fy == 6.0 and sc.criteria.finished_thinning == 0.04
    assert sc.stroke.amplitude == 0.06 and sc.stroke.strokes == 3
    assert sc.crc == zlib.crc32(DOUGH.read_bytes())


def test_dough_phases_hold_what_the_file_says():
    sc = load_rolling_scenario(DOUGH)
    motion, force = sc.phases[0], sc.phases[1]
    assert motion.control is Control.TELEOPERATION and motion.learn == "motion"
    assert motion.fz == FourierAxis(-5.0) and motion.save is None and motion.skill is None
    assert force.control is Control.FORCE_TELEOPERATION and force.save == "demo"
    fail_soft = sc.phases[sc.phase_index("fail-soft")]
    assert fail_soft.control is Control.AUTONOMOUS and fail_soft.fz is None
    assert fail_soft.skill == "demo" and fail_soft.skill_file is None
    assert fail_soft.expect == ExpectSpec(stuck=True, fy_max_gt=6.0, fz_mean=(-6.0, -4.0))
    assert fail_soft.strokes == 3  # the [stroke] table's
    correct = sc.phases[sc.phase_index("correct-soft")]
    assert correct.control is Control.SHARED and correct.strokes == 4
    assert correct.correct == CorrectSpec(0.8, 3.0, 0.005, 0.02, (-0.01, 0.03), 200.0)
    assert correct.expect.after_stroke == 2 and correct.expect.effort_ratio_lt == 0.3
    assert correct.save == "soft" and sc.phases[-1].skill == "soft"
    assert sc.phases[2].expect.success is True and sc.phases[2].expect.stuck is None


def test_phase_index_and_skills_saved_before():
    sc = load_rolling_scenario(DOUGH)
    assert sc.phase_index("replay-soft") == 6
    with pytest.raises(KeyError, match="no phase 'nope'.*demo-motion"):
        sc.phase_index("nope")
    assert sc.skills_saved_before(0) == sc.skills_saved_before(1) == ()
    assert sc.skills_saved_before(2) == sc.skills_saved_before(5) == ("demo",)
    assert sc.skills_saved_before(6) == sc.skills_saved_before(7) == ("demo", "soft")
    with pytest.raises(IndexError):
        sc.skills_saved_before(8)


def test_fourier_force_and_defaults():
    d = dough_data()
    d["phase"][1]["fz"] = {"mean": -5.0, "cos": [0.0], "sin": [-0.5]}
    for key in ("operator", "roller", "criteria"):
        del d[key]
    del d["dough"]["medium"]["seed"]
    d["dough"]["medium"] |= {"seed": 0, "hardening": 0.5, "ripple": 0.0, "cell": [0.005, 0.001]}
    sc = parse(d)
    assert sc.phases[1].fz == FourierAxis(-5.0, (0.0,), (-0.5,))
    assert sc.operator.stiffness == 600.0 and sc.criteria.success_fy == 2.0
    assert sc.roller.length_m == 0.26
    medium = sc.doughs["medium"]
    assert (medium.hardening, medium.ripple_m, medium.cell_m) == (0.5, 0.0, (0.005, 0.001))


def test_skill_file_relative_to_the_scenario(tmp_path):
    (tmp_path / "skills").mkdir()
    (tmp_path / "skills" / "soft-1.msgpack").write_bytes(b"\x00")
    d = dough_data()
    d["phase"][6]["skill"] = "skills/soft-1.msgpack"
    sc = parse(d, str(tmp_path / "dough.toml"))
    assert sc.phases[6].skill == "skills/soft-1.msgpack"
    assert sc.phases[6].skill_file == tmp_path / "skills" / "soft-1.msgpack"
    d["phase"][6]["skill"] = "skills/other.msgpack"
    with pytest.raises(ScenarioError, match="is no skill file .*other.msgpack not found"):
        parse(d, str(tmp_path / "dough.toml"))


# --- load_any_scenario --------------------------------------------------------------------------


def test_any_scenario_dispatches_on_kind(tmp_path):
    rolling = load_any_scenario(DOUGH)
    assert isinstance(rolling, RollingScenario) and rolling == load_rolling_scenario(DOUGH)
    for path in (PAPER, DRAWN):
        periodic = load_any_scenario(path)
        assert isinstance(periodic, Scenario) and periodic == load_scenario(path)
    assert len(load_any_scenario(PAPER).skills) == 5
    explicit = tmp_path / "paper.toml"
    explicit.write_text('kind = "periodic"\n' + PAPER.read_text())
    assert load_any_scenario(explicit).skills == load_scenario(PAPER).skills


def test_any_scenario_bad_kind_and_bad_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(DOUGH.read_text().replace('kind = "rolling"', 'kind = "roll"'))
    with pytest.raises(ScenarioError) as info:
        load_any_scenario(bad)
    assert str(info.value) == f"{bad}: kind: must be one of periodic, rolling, got 'roll'"
    with pytest.raises(ScenarioError, match="nowhere.toml: scenario file not found"):
        load_any_scenario(tmp_path / "nowhere.toml")
    bad.write_text(DOUGH.read_text().replace('name = "dough"', 'name = "dough'))
    with pytest.raises(ScenarioError, match="bad.toml: invalid TOML"):
        load_rolling_scenario(bad)
    bad.write_bytes(b'name = "\xff"\n')
    with pytest.raises(ScenarioError, match="bad.toml: invalid TOML"):
        load_any_scenario(bad)
    periodic_with_phase = tmp_path / "p.toml"
    periodic_with_phase.write_text(PAPER.read_text() + '\n[[phase]]\nname = "x"\n')
    with pytest.raises(ScenarioError, match="p.toml: phase: unknown key 'phase' in top level"):
        load_any_scenario(periodic_with_phase)


def test_crc_tells_two_files_apart(tmp_path):
    other = tmp_path / "dough.toml"
    other.write_text(DOUGH.read_text().replace("strokes = 4", "strokes = 5"))
    crc = load_rolling_scenario(other).crc
    assert crc == zlib.crc32(other.read_bytes()) and crc != load_rolling_scenario(DOUGH).crc
    assert 0 <= crc < 2**32


# --- bad variants -------------------------------------------------------------------------------


def put(*keys_value):
    """A mutation setting data[k0][k1]... to the last argument."""
    *keys, value = keys_value

    def mutate(d: dict) -> None:
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value

    return mutate


def drop(*keys):
    """A mutation deleting data[k0][k1]...."""

    def mutate(d: dict) -> None:
        for k in keys[:-1]:
            d = d[k]
        del d[keys[-1]]

    return mutate


def both(first, second):
    """Two mutations, one after the other."""
    return lambda d: (first(d), second(d))


CONTROLS = "teleoperation, force_teleoperation, autonomous, shared"
BAD = [
    (put("phase", 5, "skill", "soft"),
     "phase[5].skill: 'soft' is not saved by an earlier phase (saved: demo)"),
    (put("phase", 1, "skill", "demo"), "phase[1].skill: only allowed with control = "
     "'autonomous' or 'shared', got 'demo'"),
    (drop("phase", 2, "skill"), "phase[2].skill: missing required key in phase[2] "
     "(required with control = 'autonomous')"),
    (put("dough", "medium", "yield_pa", -1),
     "dough.medium.yield_pa: must be a number > 0 and <= 1e5 Pa, got -1"),
    (put("dough", "medium", "modulus_pa", 1000.0),
     "dough.medium.modulus_pa: must be a number in [1260.0, "),
    (put("dough", "soft-a", "thickness", 0.001),
     "dough.soft-a.thickness: must be a number in [0.002, 0.08] m, got 0.001"),
    (put("dough", "stiff", "ripple", 0.01), "dough.stiff.ripple: must be a number in [0.0, "),
    (put("dough", "medium", "size", [0.35, 0.16]), "dough.medium.patch[0]: must be a number"),
    (put("dough", "medium", "size", [0.2]),
     "dough.medium.size: must be an array of 2 numbers [x, y] in m, got [0.2]"),
    (put("dough", "soft-b", "seed", 1.5), "dough.soft-b.seed: must be an integer >= 0"),
    (drop("dough", "stiff", "seed"), "dough.stiff.seed: missing required key in dough.stiff"),
    (put("dough", "medium", "colour", "white"), "dough.medium.colour: unknown key 'colour' in "
     "dough.medium; valid keys: yield_pa, modulus_pa, viscosity_pa_s, thickness, size, seed, "
     "hardening, ripple, friction, cell, patch"),
    (put("speed", 3), "speed: unknown key 'speed' in top level; valid keys: name, kind, center, "
     "operator, roller, criteria, dough, stroke, phase"),
    (put("phase", 2, "force", 1.0), "phase[2].force: unknown key 'force' in phase[2]; "
     "valid keys: name, dough, control, fz, learn, save, skill, strokes, correct, expect"),
    (put("phase", 3, "dough", "hard"), "phase[3].dough: must be one of the doughs medium, "
     "soft-a, soft-c, soft-b, stiff, got 'hard'"),
    (put("phase", 2, "correct", {"gain": 0.01}),
     "phase[2].correct: only allowed with control = 'shared', got {'gain': 0.01}"),
    (drop("phase", 5, "correct"), "phase[5].correct: missing required key in phase[5] "
     "(required with control = 'shared')"),
    (drop("phase", 0), "phase[0].learn: 'force' needs an earlier phase with learn = 'motion', "
     "got 'force'"),
    (both(drop("phase", 0, "learn"), drop("phase", 1, "learn")),
     "phase[1].control: 'force_teleoperation' needs an earlier phase that learned 'motion'"),
    (put("phase", 1, "learn", "motion"), "phase[1].learn: 'motion' needs control = "
     "'teleoperation' (this phase: 'force_teleoperation'), got 'motion'"),
    (put("phase", 0, "learn", "all"), "phase[0].learn: must be one of motion, force, got 'all'"),
    (put("phase", 0, "control", "teleop"),
     f"phase[0].control: must be one of {CONTROLS}, got 'teleop'"),
    (put("kind", "periodic"), "kind: must be 'rolling' for a rolling scenario, got 'periodic'"),
    (put("phase", 5, "save", "demo"), "phase[5].save: must be unique, saved by phase[1], "
     "got 'demo'"),
    (put("phase", 2, "save", "x"), "phase[2].save: needs a phase that produces a skill "
     "(learn = 'force' or control = 'shared'), got 'x'"),
    (put("phase", 5, "save", "../soft"), "phase[5].save: must be a name of letters"),
    (put("phase", 4, "name", "fail-soft"), "phase[4].name: must be unique, used by phase[3]"),
    (drop("phase", 0, "fz"), "phase[0].fz: missing required key in phase[0] "
     "(required with control = 'teleoperation')"),
    (put("phase", 3, "fz", -5.0), "phase[3].fz: only allowed with control = 'teleoperation' "
     "or 'force_teleoperation', got -5.0"),
    (put("phase", 0, "fz", -200), "phase[0].fz: must be a number >= -150 and <= 150 N, "
     "got -200"),
    (put("phase", 1, "fz", {"mean": -1.0, "sin": [2.0]}),
     "phase[1].fz: must press down (< 0 N) all along the stroke"),
    (put("phase", 1, "fz", {"mean": -5.0, "amp": 1.0}),
     "phase[1].fz.amp: unknown key 'amp' in phase[1].fz; valid keys: mean, cos, sin"),
    (put("phase", 2, "strokes", 0), "phase[2].strokes: must be an integer >= 1 and <= 100, got 0"),
    (put("phase", 5, "correct", "lift", [0.01, 0.03]),
     "phase[5].correct.lift: must be [lo, hi] m with lo < 0 < hi, got [0.01, 0.03]"),
    (put("phase", 5, "correct", "gain", 0),
     "phase[5].correct.gain: must be a number > 0 and <= 1 m/(N s), got 0"),
    (put("phase", 5, "correct", "fy_target", 3.5),
     "phase[5].correct.fy_target: must be below start_fy (3 N), got 3.5"),
    (drop("phase", 5, "correct", "device_gain"), "phase[5].correct.device_gain: missing "
     "required key in phase[5].correct"),
    (put("phase", 3, "expect", "fz_mean", [-4.0, -6.0]),
     "phase[3].expect.fz_mean: must be [lo, hi] with lo < hi (N), got [-4.0, -6.0]"),
    (put("phase", 5, "expect", "after_stroke", 6),
     "phase[5].expect.after_stroke: must be an integer >= 0 and <= 3, got 6"),
    (put("phase", 2, "expect", "success", "yes"),
     "phase[2].expect.success: must be true or false, got 'yes'"),
    (put("phase", 2, "expect", "effort_ratio_lt", 0.3),
     "phase[2].expect.effort_ratio_lt: only allowed with control = 'shared', got 0.3"),
    (put("phase", 3, "expect", "fy_max_lt", 5.0),
     "phase[3].expect.fy_max_gt: must be below fy_max_lt (5 N), got 6.0"),
    (put("stroke", "duration", 0), "stroke.duration: must be a number > 0 and <= 60 s, got 0"),
    (put("stroke", "amplitude", 0.4),
     "stroke.amplitude: must be a number > 0 and <= 0.3 m, got 0.4"),
    (put("center", [1.2, 0.0]), "center: must lie within 1 m of the base, got [1.2, 0.0]"),
    (put("operator", "reaction_s", -0.1),
     "operator.reaction_s: must be a number >= 0 and <= 2 s, got -0.1"),
    (put("roller", "radius", 0.5), "roller.radius: must be a number in [0.005, 0.1] m, got 0.5"),
    (put("criteria", "success_fy", 7.0),
     "criteria.success_fy: must be below stuck_fy (6 N), got 7.0"),
    (put("phase", []), "phase: must hold at least one phase, got []"),
    (put("dough", {}), "dough: must hold at least one [dough.<name>] table, got {}"),
]  # fmt: skip


@pytest.mark.parametrize(("mutate", "expected"), BAD, ids=[e.split(":")[0] for _, e in BAD])
def test_bad_variant_names_the_file_and_the_field(mutate, expected):
    d = copy.deepcopy(dough_data())
    mutate(d)
    with pytest.raises(ScenarioError) as info:
        parse(d)
    assert str(info.value).startswith(f"dough.toml: {expected}")
