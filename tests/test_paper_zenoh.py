"""The paper scenario over Zenoh with two real processes, ``teleteach demo`` as a user runs it:
all five skills learned. 225 s in real time."""

from __future__ import annotations

import json

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def test_teleteach_demo_learns_all_five_skills_over_zenoh(background_demo):
    # ``teleteach demo`` as a user runs it, started when the tests were collected, alone on the
    # machine: every other test waits for it (tests/conftest.py)
    out, stdout = background_demo["out"], background_demo["stdout"]
    assert background_demo["returncode"] == 0, background_demo["stderr"][-2000:] + stdout[-2000:]
    results = json.loads((out / "results.json").read_text())
    assert results["transport"] == "zenoh" and results["sim_s"] >= 224.0
    rows = [
        f"{s['name']}: learned {s['learned']}, cycles {s['cycles_to_learn']}, "
        f"Ω {s['omega_learned']}, motion {s['motion_rmse_m']}, force {s['force_rmse_n']}"
        for s in results["skills"]
    ]
    print("\n" + "\n".join(rows))
    print("loop:", {r: results["loop"][r]["on_time_fraction"] for r in ("teacher", "student")})
    # what a failed run leaves to read (its folder is removed): every skill's record, the
    # limits crossed, the link and the demo's own summary
    print("skills:", json.dumps(results["skills"]))
    print("safety:", json.dumps(results["safety"]))
    print("network:", json.dumps(results["network"]))
    print(stdout[-3000:])
    assert [s["name"] for s in results["skills"]] == ["S1", "S2", "S3", "S4", "S5"]
    # the bound here is "learned"; the ≤ 8 cycles bound is the in-process
    # test's: over Zenoh S3's hand-over varies with the timing (7.3 and 10.3 cycles measured)
    for s in results["skills"]:
        assert s["learned"], s
    names = {p.name.split("-t")[0] for p in (out / "skills").glob("*.msgpack")}
    assert names == {"S1", "S2", "S3", "S4", "S5"}  # the student process saved each one
    assert not results["passivity"]["diverged"]
    assert "cycles" in stdout  # the per-skill table
