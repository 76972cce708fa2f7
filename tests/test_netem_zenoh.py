"""Teaching over an impaired link between two real processes: ``teleteach demo``
with ``delay=50ms,jitter=10ms,loss=5%,burst=3`` in both directions and TDPA on; the student still
learns S1. 45 s in real time."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from common.scenario import default_scenario_path
from tests.test_tdpa_inproc import CHANNEL_TOLERANCE_J

pytestmark = [pytest.mark.integration, pytest.mark.slow]

SPEC = "delay=50ms,jitter=10ms,loss=5%,burst=3"


def s1_scenario(tmp_path):
    """The paper's S1 alone, as a user would cut it out of paper.toml."""
    text = default_scenario_path().read_text()
    head, *skills = text.split("[[skill]]")
    path = tmp_path / "s1.toml"
    path.write_text(head.replace('name = "paper"', 'name = "s1"') + "[[skill]]" + skills[0])
    return path


def test_the_student_learns_s1_over_an_impaired_zenoh_link(tmp_path):
    out = tmp_path / "demo"
    cmd = [sys.executable, "-m", "teleteach", "demo", "--scenario", str(s1_scenario(tmp_path))]
    cmd += ["--netem", SPEC, "--tdpa", "on", "--out", str(out)]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:] + result.stdout[-2000:]
    results = json.loads((out / "results.json").read_text())
    (s1,) = results["skills"]
    print("\nS1:", {k: s1[k] for k in ("learned", "cycles_to_learn", "motion_rmse_m")})
    print("network:", {k: v for k, v in results["network"].items() if k != "impairment"})
    assert s1["learned"], s1
    assert results["tdpa"] is True and results["netem"]["label"] == SPEC
    net = results["network"]
    # the impairment really was there: ~5% lost each way, the delay ≥ 50 ms one way
    assert 0.03 < net["lost"] / net["sent"] < 0.08
    assert net["mean_delay_ms"] > 50.0
    for direction in ("to_student", "to_teacher"):
        assert net["impairment"][direction]["loss_rate"] == pytest.approx(0.05, abs=0.02)
    pas = results["passivity"]
    assert not pas["diverged"]
    # the channel's energy from both processes' flows at the same instants (their shared clock)
    assert pas["min_channel_energy_j"] >= -CHANNEL_TOLERANCE_J, pas
    # the demo's default dashboard: both station processes in one recording file
    from common.dashboard_recording import read_entity_counts, read_recording_ids

    rrd = out / "dashboard.rrd"
    assert results["dashboard"] == str(rrd)
    assert len(read_recording_ids(rrd)) == 1  # one recording, named after the session
    roots = {p.split("/")[1] for p in read_entity_counts(rrd)}
    assert {"student", "teacher"} <= roots
    assert not list(out.glob("dashboard.*.rrd"))  # the parts were merged away
