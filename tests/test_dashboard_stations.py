"""The dashboard of a real run: both stations in process log into one
recording with ``save:``; read back with Rerun's own API, it holds every view's entity paths of
the teacher and the student, each with the samples its decimation rate gives, and the blueprint."""

from __future__ import annotations

import pytest

from common.dashboard import parse_mode
from common.dashboard_recording import read_blueprint_views, read_entity_counts
from student_station.config import StudentConfig
from teacher_station.config import TeacherConfig
from teleteach.runtime import run_inproc

DURATION_S = 3.0


@pytest.fixture(scope="module")
def recording(tmp_path_factory, paper):
    path = tmp_path_factory.mktemp("dash") / "run.rrd"
    cfg = parse_mode(f"save:{path}")
    run_inproc(paper, TeacherConfig(), StudentConfig(), DURATION_S, dashboard=cfg, session="t1")
    return path


def test_every_view_has_its_entities_at_their_rates(recording):
    counts = read_entity_counts(recording)
    views = read_blueprint_views(recording)
    queried = {q.split(" ")[-1] for qs in views.values() for q in qs}
    named = {q for q in queried if q.startswith(("/student", "/teacher"))}
    # every time series and spatial entity of the blueprint was logged, by both stations
    assert {p.split("/")[1] for p in named} == {"student", "teacher"}
    scalar_rows = DURATION_S * 100.0  # 100 Hz
    arm_rows = DURATION_S * 30.0  # 30 Hz
    for path in sorted(named):
        if path.endswith("dmp_xy"):
            continue  # one strip per learned cycle, below
        assert path in counts, (path, sorted(counts))
        if "/frequency/" in path and not path.endswith("omega"):
            # an oscillator's ω is logged while its axis moves: x and y do in S1, z barely
            assert counts[path] <= scalar_rows + 1, (path, counts[path])
            continue
        expected = arm_rows if path.endswith(("/arm", "/contact_force")) else scalar_rows
        # delays exist from the first message on (a tick after the start)
        assert expected - 2 <= counts[path] <= expected + 1, (path, counts[path])
    for role in ("student", "teacher"):
        assert counts[f"/{role}/arm"] == pytest.approx(arm_rows, abs=1)
    assert counts["/student/frequency/x"] > scalar_rows / 2  # the circle's axes lock early
    assert counts["/student/frequency/y"] > scalar_rows / 2
    # at Ω ≈ 2 rad/s (the learner's start) 3 s hold about one full cycle of the DMP
    assert counts["/student/dmp_xy"] >= 1


def test_the_blueprint_is_in_the_recording(recording):
    views = read_blueprint_views(recording)
    titles = " | ".join(views)
    for part in (
        "World",
        "DMP x-y",
        "x: SR position",
        "Contact force",
        "frequencies",
        "η",
        "delay",
        "TDPA",
    ):
        assert part in titles, (part, titles)
