"""Skill files: round trip bit for bit, clear errors for bad files."""

from __future__ import annotations

import math

import msgpack
import numpy as np
import pytest

from student_station.learner import LearnerConfig, SkillLearner, SkillPlayer
from student_station.skill_file import SkillFileError, load_skill, save_skill, skill_to_dict
from tests.synthetic import demonstration


@pytest.fixture(scope="module")
def skill():
    t, x, f = demonstration("eight_x", 2.0, 5 * 2 * math.pi / 2.0, np.random.default_rng(4))
    learner = SkillLearner(LearnerConfig(), 0.001)
    for i in range(len(t)):
        learner.step(x[i], f[i], 0.0, 0.001)
    return learner.skill()


def play(skill, n=4000):
    p = SkillPlayer(skill)
    return np.array([np.concatenate(p.step(0.001)) for _ in range(n)])


def test_a_loaded_skill_reproduces_the_reference_bit_for_bit(skill, tmp_path):
    path = save_skill(tmp_path / "s.msgpack", skill, {"scenario": "test"})
    loaded, meta = load_skill(path)
    assert meta == {"scenario": "test"}
    assert loaded.omega == skill.omega and loaded.dmp == skill.dmp
    assert np.array_equal(play(skill), play(loaded))


def test_bad_skill_files_give_clear_errors(skill, tmp_path):
    bad = tmp_path / "bad.msgpack"
    bad.write_bytes(b"\x00 not msgpack at all \xff")
    with pytest.raises(SkillFileError, match="bad.msgpack: not a msgpack skill file"):
        load_skill(bad)
    with pytest.raises(SkillFileError, match="no such file"):
        load_skill(tmp_path / "missing.msgpack")
    d = skill_to_dict(skill)
    for key, value, message in [
        ("schema", "other", "not a teleteach skill file"),
        ("v", 99, "version 99"),
        ("omega", float("nan"), "'omega' must be a finite number"),
        ("w_motion", [[1.0, 2.0]], "'w_motion' must have shape"),
        ("anchor", [0.0, float("inf"), 0.0], "'anchor' has non-finite values"),
        ("omega", -1.0, "omega must be > 0"),
    ]:
        broken = dict(d, **{key: value})
        bad.write_bytes(msgpack.packb(broken))
        with pytest.raises(SkillFileError, match=message):
            load_skill(bad)
    del d["x0"]
    bad.write_bytes(msgpack.packb(d))
    with pytest.raises(SkillFileError, match="missing field 'x0'"):
        load_skill(bad)
