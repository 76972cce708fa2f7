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
    assert b["dashboard_tick_ratio"] > 0  # the bench reports logging on / off
    assert b["dashboard_tick_us"]["on_us"] > 0 and b["dashboard_tick_us"]["off_us"] > 0
    sw = b["sweep"]
    assert sw["runs"] == 4 and sw["sim_s_per_wall_s"] > 0 and sw["speedup"] > 0
    q = b["learner_quality"]
    assert q["teleteach_rmse_mm"] > 0
    assert abs(q["teleteach_omega_rad_s"] / q["omega_rad_s"] - 1.0) < 0.02
