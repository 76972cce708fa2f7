"""The dashboard of a real run: both stations in process log into one
recording with ``save:``; read back with Rerun's own API, it holds every view's entity paths of
the teacher and the student, each with the samples its decimation rate gives, the blueprint, and
the arms' meshes where the arms are."""

from __future__ import annotations

import numpy as np
import pytest
from rerun.chunk import RrdReader

from common.dashboard import parse_mode
from common.dashboard_blueprint import WORLD_OFFSET_M
from common.dashboard_meshes import ArmMeshes
from common.dashboard_recording import read_blueprint_views, read_entity_counts
from common.panda import PandaConfig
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
        if path.endswith("/**"):  # the meshes and the hand: their own test below
            prefix = path[:-2]
            assert any(p.startswith(prefix) for p in counts), (path, sorted(counts))
            continue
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
        "Frequencies",
        "η",
        "delay",
        "TDPA",
    ):
        assert part in titles, (part, titles)


def rows(path, entity: str, column: str) -> list:
    """One entity's column, row by row in simulated time (the temporal chunks of the file)."""
    out = []
    for chunk in RrdReader(str(path)).stream().to_chunks():
        if chunk.entity_path == entity and not chunk.is_static:
            batch = chunk.to_record_batch()
            times = batch.column("sim_time").to_pylist()
            out += zip(times, batch.column(column).to_pylist(), strict=True)
    return [value for _, value in sorted(out, key=lambda tv: tv[0])]


def test_meshes_are_drawn_where_the_arms_are(recording):
    """Placed by forward kinematics of the joint angles in the dashboard's process, every link
    mesh sits on the joint origin the station's own dynamics computed (the skeleton's points),
    and the tool point is where the hand mesh's frame puts it: the meshes draw the arm the
    station simulates."""
    counts = read_entity_counts(recording)
    static = read_entity_counts(recording, static=True)
    names = ArmMeshes().names
    offset = PandaConfig().tool_offset_m  # the tool point along the flange's axis
    for role in ("student", "teacher"):
        for name in names:
            entity = f"/{role}/robot/{name}"
            assert entity in static, entity  # the mesh itself
            assert counts[entity] == counts[f"/{role}/arm"], entity
        # base, joints 1-7, tool point (one strip a row)
        skeleton = np.array([s[0] for s in rows(recording, f"/{role}/arm", "LineStrips3D:strips")])
        assert len(skeleton) > 0
        for i in range(1, 8):
            t = rows(recording, f"/{role}/robot/panda_link{i}", "Transform3D:translation")
            assert np.allclose(np.array(t)[:, 0], skeleton[:, i], atol=1e-5), (role, i)
        hand_t = np.array(rows(recording, f"/{role}/robot/panda_hand", "Transform3D:translation"))
        hand_r = np.array(rows(recording, f"/{role}/robot/panda_hand", "Transform3D:mat3x3"))
        axis = hand_r[:, 0].reshape(-1, 3, 3, order="F")[:, :, 2]  # rerun stores column-major
        assert np.allclose(hand_t[:, 0] + offset * axis, skeleton[:, -1], atol=1e-5), role
        assert abs(skeleton[0, 0, 1] - WORLD_OFFSET_M[role][1]) < 1e-6  # each at its offset


def test_the_operators_hand_holds_the_teachers_handle(recording):
    """The hand is drawn only on the teacher, tied to the handle by its spring: the strip runs
    from the hand to the handle's tool point, a few cm at most (600 N/m, tens of N)."""
    assert not any(p.startswith("/student/operator") for p in read_entity_counts(recording))
    tools = [r[0][-1] for r in rows(recording, "/teacher/arm", "LineStrips3D:strips")]
    springs = rows(recording, "/teacher/operator/spring", "LineStrips3D:strips")
    held = [(s[0], t) for s, t in zip(springs, tools, strict=True) if s]
    assert len(held) > len(tools) / 2  # S1 is demonstrated from the start
    for (hand, handle), tool in held:
        assert np.allclose(handle, tool, atol=1e-6)
        assert 0.0 < np.linalg.norm(np.subtract(hand, handle)) < 0.1
