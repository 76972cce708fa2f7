"""``teleteach bench --json`` reports every figure it promises (not their values:
tests never assert wall-clock times)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


@pytest.mark.integration
def test_bench_reports_its_figures():
    out = subprocess.run(
        [sys.executable, "-m", "teleteach", "bench", "--json", "--quick"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    b = json.loads(out.stdout)
    for key in ("floor_us", "learner_tick_us"):
        assert b[key]["median"] > 0 and b[key]["p99"] >= b[key]["median"]
    for role in ("teacher", "student"):
        assert b["station_tick_us"][role]["median"] > 0
        assert set(b["breakdown_by_station_us"][role]) == {
            "physics",
            "dynamics",
            "control",
            "messaging",
            "logging",
        }
    assert set(b["breakdown_us"]) >= {"physics", "dynamics", "control", "messaging"}
    assert b["rtt_us"]["ratio"] > 0 and b["rtt_us"]["bare_zenoh"]["median"] > 0
    assert b["inproc_realtime_factor"] > 0
    assert 0.0 <= b["deadline_misses"]["project"] <= 1.0
    assert 0.0 <= b["deadline_misses"]["bare_loop"] <= 1.0
    ps = b["paper_scenario"]
    assert ps["realtime_factor"] > 0 and ps["sim_s"] > 0
    assert ps["tick_us"]["student"]["p99"] >= ps["tick_us"]["student"]["median"] > 0
    assert b["netem_us_per_message"] > 0 and b["netem_vs_decode"]["ratio"] > 0
    assert b["tdpa_us_per_message"] > 0
    mac = b["hmac_seal_open_us"]
    assert mac["seal"] > 0 and mac["open"] > 0 and mac["ratio"] > 0 and mac["overhead_bytes"] == 33
    tls = b["tls_rtt_over_tcp"]
    assert tls["ratio"] > 0 and tls["tls"]["median"] > 0 and tls["tcp"]["median"] > 0
    assert b["dashboard_tick_ratio"] > 0  # the bench reports logging on / off
    assert b["dashboard_tick_us"]["on_us"] > 0 and b["dashboard_tick_us"]["off_us"] > 0
    assert b["rolling_dashboard_tick_ratio"] > 0  # the same for the rolling stations
    assert b["rolling_dashboard_tick_us"]["on_us"] > 0
    sw = b["sweep"]
    assert sw["runs"] == 4 and sw["sim_s_per_wall_s"] > 0 and sw["speedup"] > 0
    q = b["learner_quality"]
    assert q["teleteach_rmse_mm"] > 0
    assert abs(q["teleteach_omega_rad_s"] / q["omega_rad_s"] - 1.0) < 0.02
    _check_rolling(b)


def _check_rolling(b: dict) -> None:
    """P2's figures: per-call stats, the rolling tick's ratios, the shortened dough scenario."""
    for key in ("dough_us", "kalman_us", "lwpr_update_us", "rolling_student_tick_us"):
        st = b[key]
        assert st["p99"] >= st["median"] > 0 and st["mean"] > 0, key
    assert b["dough_us"]["calls"] == 1000
    assert 4.0 < b["dough_us"]["fz_mean_n"] < 6.0  # the pin pressed 5 N into the dough
    assert b["kalman_us"]["steady"]  # timed on the steady-state gain path
    assert 1.0 <= b["lwpr_update_us"]["fields_per_update"] <= 50.0
    tick = b["rolling_student_tick_us"]
    assert 2160 <= tick["ticks"] <= 2400 and not tick["stuck"]  # one 2.4 s stroke of ROLL
    assert tick["sim_s"] > 2.4 and tick["all_stages"]["median"] > 0
    assert b["rolling_tick_over_floor"] == pytest.approx(tick["median"] / b["floor_us"]["median"])
    assert b["rolling_over_p1_student"] == pytest.approx(
        tick["median"] / b["station_tick_us"]["student"]["median"]
    )
    rs = b["rolling_scenario"]
    assert rs["scenario"] == "dough" and rs["phases"] == 7
    assert rs["sim_s"] == pytest.approx(2.0) and rs["wall_s"] > 0
    assert rs["realtime_factor"] == pytest.approx(rs["sim_s"] / rs["wall_s"])
    assert 0 <= rs["phases_passed"] <= rs["phases_done"] <= rs["phases"]
    assert len(rs["phases_failed"]) == rs["phases_done"] - rs["phases_passed"]
    assert rs["student_sections_us"]["control"]["median"] > 0
    for name in ("rolling_tick_over_floor", "rolling_over_p1_student", "dough_median_us"):
        assert b["targets"][name]["value"] > 0 and isinstance(b["targets"][name]["met"], bool)
    # the table without --json shows the same figures, P2's too
    from io import StringIO

    from rich.console import Console

    from teleteach.bench_report import print_bench

    text = StringIO()
    print_bench(b, Console(file=text, width=200))
    for row in ("floor: mj_step", "student tick", "dough step", "LWPR update", "dough scenario"):
        assert row in text.getvalue(), row
