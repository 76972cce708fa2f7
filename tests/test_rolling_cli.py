"""The rolling commands' bad input: a bad rolling scenario, a bad skill file and a teacher that
runs another scenario are refused with the file and the field, never half run."""

from __future__ import annotations

from pathlib import Path

import msgpack
import pytest
from typer.testing import CliRunner

from common.errors import StationError
from common.rolling_scenario import load_rolling_scenario
from student_station.rolling.config import RollingStudentConfig
from student_station.rolling.skill import CompliantSkill
from student_station.rolling.skill_file import compliant_to_dict, load_compliant, save_compliant
from student_station.skill_file import SkillFileError
from teacher_station.config import TeacherConfig
from teleteach.cli import app

runner = CliRunner()
DOUGH = Path(__file__).resolve().parent.parent / "scenarios" / "dough.toml"


def test_a_bad_rolling_scenario_exits_2_naming_the_file_and_the_field(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(DOUGH.read_text().replace("yield_pa = 1200.0", "yield_pa = -1.0"))
    for command in (["demo"], ["experiment", "--transport", "inproc"]):
        result = runner.invoke(app, [*command, "--scenario", str(bad), "--out", str(tmp_path)])
        assert result.exit_code == 2, result.output
        assert "bad.toml: dough.medium.yield_pa" in result.output


def a_skill():
    import numpy as np

    from student_station.dmp import DMPConfig

    n = DMPConfig().n_basis
    w = np.linspace(-1.0, 1.0, 3 * n).reshape(3, n)
    return CompliantSkill(w, 2.4, np.array([0.5, -0.06, -5.0]), np.array([0.5, 0.06, -5.0]), 3)


def test_a_skill_file_round_trips_bit_for_bit_and_bad_ones_name_the_field(tmp_path):
    skill = a_skill()
    path = save_compliant(tmp_path / "s.msgpack", skill, {"phase": "demo-force"})
    back, meta = load_compliant(path)
    assert (back.weights == skill.weights).all() and back.tau_s == skill.tau_s
    assert meta == {"phase": "demo-force"}
    for field, value, message in (
        ("tau_s", -1.0, "field 'tau_s' must be in [0.05, 60] s"),
        ("weights", [[1.0]], "field 'weights' must have shape (3, 50)"),
        ("v", 9, "field 'v': version 9"),
        ("h_baked", "yes", "field 'h_baked' must be true or false"),
        ("correction", {"version": 99}, "field 'correction'"),
    ):
        d = compliant_to_dict(skill)
        d[field] = value
        bad = tmp_path / f"bad-{field}.msgpack"
        bad.write_bytes(msgpack.packb(d))
        with pytest.raises(SkillFileError, match=rf"bad-{field}\.msgpack: .*{message[:20]}"):
            load_compliant(bad)
    result = runner.invoke(
        app, ["roll-eval", "--skill", str(tmp_path / "bad-tau_s.msgpack"), "--yield-pa", "400"]
    )
    assert result.exit_code == 2 and "field 'tau_s'" in result.output


def test_the_student_refuses_a_teacher_that_runs_another_scenario(tmp_path):
    ours = load_rolling_scenario(DOUGH)
    other_path = tmp_path / "other.toml"
    other_path.write_text(DOUGH.read_text().replace("strokes = 4", "strokes = 5"))
    theirs = load_rolling_scenario(other_path)
    assert theirs.crc != ours.crc
    from common.transport import InprocBus
    from student_station.rolling.station import RollingStudentStation
    from teacher_station.rolling.station import RollingTeacherStation

    bus = InprocBus()
    teacher = RollingTeacherStation(TeacherConfig(), theirs, bus.end("teacher"))
    student = RollingStudentStation(RollingStudentConfig(), ours, bus.end("student"))
    for _ in range(300):
        teacher.tick()
        student.tick()
        bus.flush()
    with pytest.raises(StationError, match=f"CRC {theirs.crc:08x}.*ours {ours.crc:08x}"):
        student.check()
    assert student.index == -1  # it never started a phase
