"""The Rerun dashboard (``common.dashboard`` and its modules): ``--rerun`` parsing, decimated
batched logging of both stations into one recording, read back with Rerun's own reader (entity
paths of every view, sample counts at the decimation rates, the blueprint), and the merge of two
station files."""

from __future__ import annotations

import logging
import socket
from pathlib import Path

import numpy as np
import pytest

from common import dashboard as dash
from common.dashboard import is_due, samples_per_tick
from common.dashboard_logger import StationLogger
from common.dashboard_recording import (
    close_stream,
    merge_recordings,
    open_stream,
    read_blueprint_views,
    read_entity_counts,
    read_recording_ids,
)
from common.errors import ConfigError

DT = 1e-3  # 1 kHz ticks
SECONDS = 2.0
N_SCALAR = 200  # 2 s at 100 Hz
N_SPATIAL = 60  # 2 s at 30 Hz
N_CYCLES = 2  # one learned cycle per second
LINKS = np.cumsum(np.full((8, 3), 0.1), axis=0)  # 8 link-frame origins, base → tool


def view_entities(views: dict[str, list[str]]) -> set[str]:
    """The exact entity paths the blueprint's views name (``/world/**`` expanded by hand)."""
    paths = {q for queries in views.values() for q in queries if not q.endswith("/**")}
    return paths | {"/world/table"}


def simulate(loggers: list[StationLogger], seconds: float = SECONDS) -> None:
    """Synthetic 1 kHz loops: every tick asks the logger whether a row is due, as a station
    does; the student also reports a learned x-y cycle once per second."""
    theta = np.linspace(0.0, 2.0 * np.pi, 100)
    for k in range(round(seconds / DT)):
        t = k * DT
        for lg in loggers:
            if lg.due_scalar(k):
                lg.scalars(t, 1.7e9 + t, {n: np.sin(t + i) for i, n in enumerate(lg.scalar_paths)})
            if lg.due_spatial(k):
                force = np.array([0.0, 0.0, 10.0]) if lg.role == "student" else None
                lg.arm(t, 1.7e9 + t, LINKS + 0.01 * np.sin(t), contact_force=force)
            if lg.role == "student" and k % 1000 == 999:
                xy = np.c_[0.55 + 0.1 * np.cos(theta), 0.1 * np.sin(2 * theta)]
                lg.dmp_cycle(t, xy, 1.7e9 + t)
    for lg in loggers:
        lg.close()


def expected_counts(roles=dash.ROLES) -> dict[str, int]:
    counts = {}
    for role in roles:
        counts.update({f"/{role}/{n}": N_SCALAR for n in dash.DEFAULT_SCALARS[role]})
        counts[f"/{role}/arm"] = N_SPATIAL
    if "student" in roles:
        counts["/student/contact_force"] = N_SPATIAL
        counts["/student/dmp_xy"] = N_CYCLES
    return counts


# -- --rerun parsing ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, kind",
    [
        ("off", "off"),
        ("spawn", "spawn"),
        ("serve", "serve"),
        ("connect", "connect"),
        ("connect:rerun+http://127.0.0.1:9876/proxy", "connect"),
        ("save:out/run.rrd", "save"),
        (" save:run.rrd ", "save"),
    ],
)
def test_parse_mode_accepts(text, kind):
    cfg = dash.parse_mode(text)
    assert cfg.kind == kind
    assert cfg.enabled == (kind != "off")
    if kind == "save":
        assert cfg.path.suffix == ".rrd"


@pytest.mark.parametrize(
    "text",
    ["bogus", "save:", "save", "save:  ", "save:run.txt", "off:1", "spawn:x", "", "connect:x"],
)
def test_parse_mode_rejects(text):
    with pytest.raises(ConfigError, match="--rerun"):
        dash.parse_mode(text)


@pytest.mark.parametrize(
    "field, value", [("scalar_hz", 0.0), ("spatial_hz", -1.0), ("batch_s", 0.0), ("web_port", 0)]
)
def test_config_rejects_bad_numbers(field, value):
    with pytest.raises(ConfigError, match=field):
        dash.parse_mode("off", **{field: value})


def test_part_path():
    assert dash.part_path(Path("/x/run.rrd"), "teacher") == Path("/x/run.teacher.rrd")


# -- logging and reading back -----------------------------------------------------------------


def test_both_stations_one_recording(tmp_path):
    """Lockstep: one process, one stream, both roots, every view's entities at the right rates,
    and the blueprint in the file."""
    cfg = dash.parse_mode(f"save:{tmp_path / 'one.rrd'}")
    stream = open_stream(cfg, "sess-one", None)
    assert stream is not None
    simulate([StationLogger(stream, role, cfg, DT) for role in dash.ROLES])
    close_stream(stream)

    assert read_recording_ids(cfg.path) == [("teleteach", "sess-one")]
    counts = read_entity_counts(cfg.path)
    assert counts == expected_counts()
    static = read_entity_counts(cfg.path, static=True)
    assert "/world/table" in static

    views = read_blueprint_views(cfg.path)
    assert len(views) == 11
    assert views["Learned DMP x-y, one strip per cycle"] == ["/student/dmp_xy"]
    logged = set(counts) | set(static)
    missing = view_entities(views) - logged - {"/teacher/contact_force"}  # teacher: no contact
    assert not missing, f"views name entities never logged: {missing}"


def test_station_files_merge_into_one_recording(tmp_path):
    """Two processes: each writes PATH.<role>.rrd with only its root; the merge is one
    recording with both roots and the blueprint."""
    cfg = dash.parse_mode(f"save:{tmp_path / 'two.rrd'}")
    parts = []
    for role in dash.ROLES:
        stream = open_stream(cfg, "sess-two", role)
        simulate([StationLogger(stream, role, cfg, DT)])
        close_stream(stream)
        part = dash.part_path(cfg.path, role)
        assert read_entity_counts(part) == expected_counts((role,))
        parts.append(part)
    assert not cfg.path.exists()

    merged = merge_recordings(parts, cfg.path)
    assert merged == cfg.path
    assert read_recording_ids(merged) == [("teleteach", "sess-two")]
    assert read_entity_counts(merged) == expected_counts()
    assert "/world/table" in read_entity_counts(merged, static=True)
    assert len(read_blueprint_views(merged)) == 11


def test_merge_rejects_missing_input_and_mixed_sessions(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        merge_recordings([tmp_path / "nope.rrd"], tmp_path / "out.rrd")
    cfg = dash.parse_mode(f"save:{tmp_path / 'mixed.rrd'}")
    for session, role in (("sess-a", "teacher"), ("sess-b", "student")):
        stream = open_stream(cfg, session, role)
        lg = StationLogger(stream, role, cfg, DT)
        lg.scalars(0.0, None, {lg.scalar_paths[0]: 1.0})
        lg.close()
        close_stream(stream)
    parts = [dash.part_path(cfg.path, role) for role in dash.ROLES]
    with pytest.raises(ConfigError, match="different recordings"):
        merge_recordings(parts, cfg.path)


def test_fallback_path_logs_the_same(tmp_path):
    """With the Arrow fast path off (plain send_columns), the same rows are logged."""
    counts = {}
    for fast in (True, False):
        cfg = dash.parse_mode(f"save:{tmp_path / f'fast{fast}.rrd'}")
        stream = open_stream(cfg, "sess-fb", None)
        simulate([StationLogger(stream, "student", cfg, DT, fast=fast)], seconds=0.5)
        close_stream(stream)
        counts[fast] = read_entity_counts(cfg.path)
    assert counts[True] == counts[False]
    assert counts[True]["/student/eta"] == 50
    assert counts[True]["/student/arm"] == 15


def test_rows_not_given_are_not_logged(tmp_path):
    cfg = dash.parse_mode(f"save:{tmp_path / 'part.rrd'}")
    stream = open_stream(cfg, "sess-part", "student")
    lg = StationLogger(stream, "student", cfg, DT, scalar_paths=["eta", "network/delay_ms"])
    for k in range(1000):
        if lg.due_scalar(k):
            values = {"eta": 0.5}
            if k % 20 == 0:  # a delay sample in every other row
                values["network/delay_ms"] = 50.0
            lg.scalars(k * DT, None, values)
    with pytest.raises(KeyError, match="unknown scalar"):
        lg.scalars(1.0, None, {"bogus": 1.0})
    lg.close()
    close_stream(stream)
    counts = read_entity_counts(dash.part_path(cfg.path, "student"))
    assert counts == {"/student/eta": 100, "/student/network/delay_ms": 50}


def test_batches_are_spread_over_calls(tmp_path):
    """A sealed batch is not sent in one go: each logging call sends at most one unit."""
    cfg = dash.parse_mode(f"save:{tmp_path / 'spread.rrd'}", batch_s=0.1)
    stream = open_stream(cfg, "sess-spread", None)
    lg = StationLogger(stream, "student", cfg, DT, entities_per_send=4)
    row = {n: 1.0 for n in lg.scalar_paths}
    for i in range(10):  # one batch of 10 rows → 13 entities in 4 units
        lg.scalars(i * 0.01, None, row)
    assert lg.units_sent == 1 and lg.pending == 3
    lg.scalars(0.1, None, row)
    assert lg.units_sent == 2 and lg.pending == 2
    lg.close()
    assert lg.pending == 0
    close_stream(stream)


# -- off and degraded modes -----------------------------------------------------------------


def test_off_is_a_no_op():
    cfg = dash.parse_mode("off")
    assert open_stream(cfg, "sess-off", "student") is None
    lg = StationLogger(None, "student", cfg, DT)
    assert not lg.due_scalar(0) and not lg.due_spatial(0)
    lg.scalars(0.0, 0.0, {"eta": 1.0})
    lg.arm(0.0, 0.0, LINKS)
    lg.dmp_cycle(0.0, np.zeros((5, 2)))
    lg.close()
    close_stream(None)


def test_spawn_without_display_degrades(monkeypatch, caplog):
    for var in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(var, raising=False)
    with socket.socket() as s:  # a port nothing listens on (no viewer to fall back to)
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cfg = dash.parse_mode("spawn", grpc_port=port)
    with caplog.at_level(logging.WARNING, logger="teleteach.dashboard"):
        assert open_stream(cfg, "sess-spawn", "teacher") is None
    assert "no display" in caplog.text


def test_decimation_is_exact_on_average():
    cfg = dash.parse_mode("off", scalar_hz=100.0, spatial_hz=30.0)
    r_s, r_a = samples_per_tick(DT, cfg.scalar_hz), samples_per_tick(DT, cfg.spatial_hz)
    ticks = range(10_000)
    assert sum(is_due(k, r_s) for k in ticks) == 1000
    assert sum(is_due(k, r_a) for k in ticks) == 300
    assert all(is_due(k, samples_per_tick(DT, 5000.0)) for k in range(10))


def test_a_station_logging_to_a_stalled_dashboard_never_blocks():
    """The logger only writes to the worker's pipe: a pipe nobody reads fills, and then frames
    are dropped and counted, every call returning at once."""
    import os

    from common.dashboard_worker import RemoteLogger

    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)
    try:
        lg = RemoteLogger(write_fd, "student", dash.parse_mode("save:x.rrd"), DT)
        values = {name: 1.0 for name in lg.scalar_paths}
        for k in range(20_000):  # a blocking write would hang here: nobody reads
            lg.scalars(k * DT, None, values)
        assert lg.dropped > 0 and lg.sent + lg.dropped == 20_000
    finally:
        os.close(read_fd)
        os.close(write_fd)
