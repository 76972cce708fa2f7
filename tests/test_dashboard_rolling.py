"""The rolling stations' dashboard (``common.dashboard_rolling``): a short in-process run of a
correction on soft dough, saved to an ``.rrd`` and read back with Rerun's own reader: the pin
at the tool, the dough's profile and thickness thinning stroke after stroke, f_y and f_z with
P2's 2 N and 6 N lines, γ pressed and H learned, the phase's log, the rolling layout."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from common.dashboard import parse_mode
from common.dashboard_recording import read_blueprint_views, read_entity_counts
from common.dashboard_rolling import ROLLING_SCALARS
from common.rolling_scenario import load_rolling_scenario
from common.sim_model import SceneConfig
from student_station.dmp import DMPConfig
from student_station.rolling.config import RollingStudentConfig
from student_station.rolling.reference import StrokeReference
from student_station.rolling.skill import learn_motion
from student_station.rolling.skill_file import save_compliant
from teacher_station.config import TeacherConfig
from teleteach.rolling_run import run_rolling_inproc

DOUGH = Path(__file__).resolve().parent.parent / "scenarios" / "dough.toml"
STROKES = 2
ROLL = 3  # Stage.ROLL


def pressing_skill(path: Path, press_n: float = 5.0) -> Path:
    """A skill of dough.toml's stroke pressing ``press_n``, learned from a hand-written
    demonstration (what the demonstration phases would teach), saved to ``path``."""
    ref = StrokeReference((0.50, 0.0), 0.25, 0.06, 2.4, 3, -press_n)
    t = np.arange(0.0, 3 * 2.4, 0.001)
    xy = np.array([ref.at(ti).x[:2].copy() for ti in t])
    skill = learn_motion(t, xy, 3, -press_n, DMPConfig())
    return save_compliant(path, skill, {"phase": "test"})


def correction_scenario(tmp: Path) -> Path:
    """dough.toml with a single phase: the operator corrects the 5 N skill on soft dough."""
    skill = pressing_skill(tmp / "press.msgpack")
    text = DOUGH.read_text().split("[[phase]]")[0]
    text += (
        '[[phase]]\nname = "correct-soft"\ndough = "soft-c"\ncontrol = "shared"\n'
        f'skill = "{skill}"\nstrokes = {STROKES}\n'
        "correct = { fy_target = 0.8, start_fy = 3.0, gain = 0.005, max_rate = 0.02, "
        "lift = [-0.01, 0.03], device_gain = 200.0 }\n"
    )
    path = tmp / "correct.toml"
    path.write_text(text)
    return path


def read_series(path: Path, entity: str, component: str = "Scalars:scalars"):
    """(sim_time [s], rows) of ``entity``'s ``component``, in time order."""
    from rerun.chunk import RrdReader

    times, rows = [], []
    for chunk in RrdReader(str(path)).stream().to_chunks():
        if chunk.is_static or chunk.entity_path != entity:
            continue
        batch = chunk.to_record_batch()
        if component not in batch.schema.names:
            continue
        times += list(1e-9 * batch.column("sim_time").cast(pa.int64()).to_numpy())
        rows += batch.column(component).to_pylist()
    order = np.argsort(times, kind="stable")
    return np.asarray(times)[order], [rows[i] for i in order]


def scalars(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    t, rows = read_series(path, entity)
    return t, np.array([r[0] for r in rows])


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rolldash")
    scn = load_rolling_scenario(correction_scenario(tmp))
    rrd = tmp / "dashboard.rrd"
    teacher, student, info = run_rolling_inproc(
        scn,
        TeacherConfig(),
        RollingStudentConfig(),
        dashboard=parse_mode(f"save:{rrd}"),
        session="rolldash",
        max_s=30.0,
    )
    return {"rrd": rrd, "scn": scn, "student": student, "info": info}


def test_every_rolling_entity_is_logged_and_named_by_a_view(run):
    rrd = run["rrd"]
    assert run["student"].finished  # the phase ran to its end
    counts = read_entity_counts(rrd)
    for role, names in ROLLING_SCALARS.items():
        for name in names:
            if f"/{role}/{name}" != "/student/network/delay_ms":
                assert counts.get(f"/{role}/{name}", 0) > 0, f"/{role}/{name}"
    sim_s = run["info"]["sim_s"]
    assert abs(counts["/student/force/fy"] - 100 * sim_s) < 0.02 * 100 * sim_s  # 100 Hz
    assert abs(counts["/student/pin"] - 30 * sim_s) < 0.05 * 30 * sim_s  # 30 Hz
    assert 3 * sim_s < counts["/student/dough/profile"] < 6 * sim_s  # ~5 Hz
    views = read_blueprint_views(rrd)
    named = {q for queries in views.values() for q in queries}
    assert {"/student/pin", "/student/dough/profile", "/student/phase"} <= named
    assert "/student/force/stuck_fy" in named and "/teacher/correction/u_n" in named


def test_the_threshold_lines_are_at_2_and_6_n(run):
    for name, want in (("success_fy", 2.0), ("stuck_fy", 6.0)):
        _, v = scalars(run["rrd"], f"/student/force/{name}")
        assert len(v) > 100 and np.all(v == want), name


def test_the_pin_is_drawn_at_the_tool_along_base_x(run):
    _, strips = read_series(run["rrd"], "/student/pin", "LineStrips3D:strips")
    ends = np.array([row[0] for row in strips])  # (n, 2, 3)
    length = np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)
    assert np.allclose(length, run["scn"].roller.length_m, atol=1e-5)
    axis = (ends[:, 1] - ends[:, 0]) / length[:, None]
    assert np.all(np.abs(axis[:, 0]) > 0.99)  # along x, as the pin is held
    t_y, y = scalars(run["rrd"], "/student/position/y")
    t_p = read_series(run["rrd"], "/student/pin", "LineStrips3D:strips")[0]
    mid_y = ends[:, :, 1].mean(axis=1)
    assert np.max(np.abs(mid_y - np.interp(t_p, t_y, y))) < 0.005  # at the tool's y


def test_the_dough_thins_stroke_after_stroke(run):
    rrd = run["rrd"]
    t, h = scalars(rrd, "/student/dough/thickness_mm")
    ts, stroke = scalars(rrd, "/student/stroke")
    st = np.interp(t, ts, stroke).round()
    ok = ~np.isnan(h)
    first = h[ok][0]
    assert 18.0 < first < 22.0  # soft-c's 21 mm
    ends = [h[ok & (st == k)][-1] for k in range(STROKES)]
    assert first > ends[0] > ends[1], (first, ends)
    _, profiles = read_series(rrd, "/student/dough/profile", "LineStrips3D:strips")
    p0, p1 = np.array(profiles[0][0]), np.array(profiles[-1][0])
    assert np.allclose(p0[:, 1], p1[:, 1]) and np.all(np.diff(p0[:, 1]) > 0)  # along y
    rolled = np.abs(p0[:, 1]) <= 0.04  # the rolled zone (the dough's centre is at y = 0)
    top0, top1 = p0[rolled, 2].mean(), p1[rolled, 2].mean()
    assert top1 < top0 - 0.002  # its top is lower after rolling
    table_z = SceneConfig().table_height_m
    assert abs((top1 - table_z) - 1e-3 * ends[-1]) < 1e-3  # and agrees with the thickness


def test_f_y_and_f_z_are_the_filtered_force_and_gamma_toggles(run):
    rrd = run["rrd"]
    _, fy = scalars(rrd, "/student/force/fy")
    _, fy_abs = scalars(rrd, "/student/force/fy_abs")
    assert np.allclose(np.abs(fy), fy_abs)
    assert fy_abs.max() > 3.0  # the soft dough resists the 5 N press (γ is pressed at 3 N)
    _, fz = scalars(rrd, "/student/force/fz")
    assert fz.min() < -3.0  # pressing down
    tg, gamma = scalars(rrd, "/student/correction/gamma")
    assert set(np.unique(gamma)) == {0.0, 1.0}
    assert np.any(np.diff(gamma) > 0)  # pressed during the run
    _, h = scalars(rrd, "/student/correction/h_n")
    assert np.abs(h).max() > 0.1  # H took up part of the correction
    _, g_teacher = scalars(rrd, "/teacher/correction/gamma")
    assert g_teacher.max() == 1.0


def test_the_phase_log_names_the_phase_and_its_stages(run):
    _, rows = read_series(run["rrd"], "/student/phase", "TextLog:text")
    lines = [r[0] for r in rows]
    assert lines and all("correct-soft" in line and "shared" in line for line in lines)
    assert any("roll, stroke 1/2" in line for line in lines)
    assert any("roll, stroke 2/2" in line for line in lines)
    assert "retreat" in lines[-1] or "done" in lines[-1]


@pytest.mark.parametrize(
    "command",
    [
        ["demo"],
        ["student", "--listen", "tcp/127.0.0.1:1"],
        ["teacher", "--connect", "tcp/127.0.0.1:1"],
    ],
)
def test_a_bad_rerun_mode_on_a_rolling_scenario_exits_2_before_running(command, tmp_path):
    from typer.testing import CliRunner

    from teleteach.cli import app

    args = [*command, "--scenario", str(DOUGH), "--out", str(tmp_path), "--rerun", "save:x.txt"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, result.output
    assert "--rerun" in result.output and "must end in .rrd" in result.output
    assert not any(tmp_path.iterdir())  # nothing run, nothing written


def test_the_arms_are_drawn_with_their_meshes_and_the_pin_is_the_students_tool(run):
    """Both arms' links are placed at every pose; the student's tool is the pin (no pad drawn
    over it), the teacher's the handle's pad."""
    counts = read_entity_counts(run["rrd"])
    for role in ("student", "teacher"):
        for link in ("panda_link1", "panda_link7", "panda_hand"):
            assert counts[f"/{role}/robot/{link}"] == counts[f"/{role}/arm"] > 0, (role, link)
    assert "/student/robot/tool" not in counts
    assert counts["/teacher/robot/tool"] == counts["/teacher/arm"]
