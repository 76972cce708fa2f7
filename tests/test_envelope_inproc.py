"""Skills the project has never seen, drawn from the envelope (:mod:`tests.envelope`), taught
one after another in process by a drawn operator: each skill's base frequency is found within 2%
and its shape reproduced hands-off, nothing diverges and no safety limit is crossed.

The draw is ``TELETEACH_ENVELOPE_SEED`` (default 2: a 1:2 Lissajous figure at 1.76 rad/s, an
8 × 12 cm ellipse at 2.94 rad/s and a line at 3.52 rad/s; 150 s simulated, about a minute).
Other seeds check other draws: ``TELETEACH_ENVELOPE_SEED=7 uv run pytest -m slow -k envelope``.
The contact force of fast, wide skills is not yet reproduced within the 2 N of `learned`
(docs/decisions.md, "Fast wide skills"): its miss is bounded here, and `learned` is not asserted.
"""

from __future__ import annotations

import os

import pytest

from common.scenario import parse_scenario
from student_station.config import StudentConfig
from teacher_station.config import TeacherConfig
from teleteach.experiment import run_one_inproc
from tests.envelope import draw_scenario

pytestmark = pytest.mark.slow

SEED = int(os.environ.get("TELETEACH_ENVELOPE_SEED", "2"))
N_SKILLS = 3


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    data, lines = draw_scenario(SEED, N_SKILLS)
    print("\n" + "\n".join(lines))
    scenario = parse_scenario(data, f"drawn-{SEED}")
    out = tmp_path_factory.mktemp("envelope")
    return run_one_inproc(scenario, TeacherConfig(), StudentConfig(), 0, out)


def test_each_drawn_skill_is_found_and_its_shape_reproduced(drawn):
    for s in drawn["skills"]:
        print(
            f"{s['name']}: Ω {s['omega_learned']:.3f}/{s['omega_true']:.3f}, cycles "
            f"{s['cycles_to_learn']}, motion {1e3 * s['motion_rmse_m']:.1f} mm, force "
            f"{s['force_rmse_n']:.2f} N"
        )
    for s in drawn["skills"]:
        assert s["t_autonomous"] is not None, s  # the robot took over
        assert s["cycles_to_learn"] <= 12.0, s
        assert s["eta_min_hands_off"] >= 0.9, s
        assert abs(s["omega_learned"] / s["omega_true"] - 1.0) <= 0.02, s
        assert s["motion_rmse_m"] <= 0.01, s
        assert s["force_rmse_n"] <= 4.0, s


def test_nothing_diverges_and_no_limit_is_crossed(drawn):
    assert not drawn["passivity"]["diverged"]
    for role in ("teacher", "student"):
        counts = {k: v["count"] for k, v in drawn["safety"][role].items() if k != "releases"}
        assert not any(counts.values()), (role, counts)
