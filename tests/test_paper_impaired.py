"""The paper scenario over an impaired channel, in process: 50 ms one way with
10 ms of jitter and 5% loss in bursts of 3, in both directions, TDPA on: all five skills are
still learned. 225 s simulated, about 3 minutes."""

from __future__ import annotations

import pytest

from tests.paper_runs import IMPAIRED
from tests.test_tdpa_inproc import CHANNEL_TOLERANCE_J

pytestmark = pytest.mark.slow


def test_all_five_skills_are_learned_over_a_bad_link_with_tdpa(paper_runs):
    _, results = paper_runs("impaired")  # run_one_inproc, TDPA on at both ends, IMPAIRED
    rows = [
        f"{s['name']}: learned {s['learned']}, cycles {s['cycles_to_learn']}, "
        f"Ω {s['omega_learned']}, motion {s['motion_rmse_m']}, force {s['force_rmse_n']}"
        for s in results["skills"]
    ]
    print("\n" + "\n".join(rows))
    assert results["tdpa"] is True and results["netem"]["label"] == IMPAIRED
    for s in results["skills"]:
        assert s["learned"], s
    net = results["network"]
    assert 0.03 < net["lost"] / net["sent"] < 0.07  # the loss was there
    assert 50.0 < net["mean_delay_ms"] < 55.0  # 50 ms, the jitter, one lockstep tick
    pas = results["passivity"]
    assert not pas["diverged"]
    assert pas["min_channel_energy_j"] >= -CHANNEL_TOLERANCE_J, pas  # from both ends at once
