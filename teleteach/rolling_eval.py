"""``teleteach roll-eval``: library skills played on doughs of given yield stresses, in process.

Each (skill, σ_y) pair is one autonomous phase of the rolling student alone (no teacher): the
scenario's stroke setup and criteria, a fresh piece of its base dough with σ_y replaced (E kept
in the same ratio to σ_y), the skill's own strokes. The figures are those of a scenario phase
(:mod:`common.rolling_metrics`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from common.dough import DoughConfig
from common.errors import ScenarioError
from common.rolling_metrics import phase_figures
from common.rolling_spec import RollingScenario
from student_station.rolling.arm import RollingArmConfig
from student_station.rolling.controller import RollingControlConfig
from student_station.rolling.skill import CompliantSkill, SkillReference
from student_station.rolling.solo import COL, SoloRun, run_solo

ROLLED_HALF_M = 0.04  # the rolled zone: the middle ±4 cm of the stroke


def arm_config(scn: RollingScenario, seed: int = 0) -> RollingArmConfig:
    """The rolling arm a scenario sets up: its pin, its stuck criterion."""
    control = RollingControlConfig(
        stuck_fy_n=scn.criteria.stuck_fy, stuck_s=scn.criteria.stuck_s,
        approach_speed_m_s=scn.stroke.approach_speed,
    )  # fmt: skip
    return RollingArmConfig(control=control, roller=scn.roller, seed=seed)


def dough_with_yield(base: DoughConfig, yield_pa: float) -> DoughConfig:
    """``base`` with σ_y = ``yield_pa`` and E scaled with it."""
    ratio = base.modulus_pa / base.yield_pa
    try:
        return dataclasses.replace(base, yield_pa=yield_pa, modulus_pa=ratio * yield_pa)
    except ValueError as exc:
        raise ScenarioError(f"--yield-pa {yield_pa}: {exc}") from None


def play(
    scn: RollingScenario, skill: CompliantSkill, dough: DoughConfig, seed: int = 0
) -> tuple[SoloRun, dict]:
    """One autonomous phase of ``skill`` on ``dough``: the run and its figures."""
    cfg = arm_config(scn, seed)
    # the pin's axis on the dough's top: where it hovers from (z is force-controlled)
    z = cfg.scene.table_height_m + dough.thickness_m + cfg.roller.radius_m
    ref = SkillReference(skill, z)
    run = run_solo(cfg, dough, ref, scn.center, hover_m=scn.stroke.hover)
    tr = run.trace
    end = run.dough.summary(ROLLED_HALF_M).mean_thickness_m
    figures = phase_figures(
        tr[:, COL["t"]], tr[:, COL["stage"]], tr[:, COL["stroke"]],
        tr[:, COL["f_kf_x"] : COL["f_kf_z"] + 1], tr[:, COL["u_x"] : COL["u_z"] + 1],
        run.thickness0_m, end, scn.criteria,
    )  # fmt: skip
    figures["volume_error"] = run.dough.summary(ROLLED_HALF_M).volume_error
    figures["crossings"] = list(run.crossings)
    return run, figures


def roll_eval(
    scn: RollingScenario,
    skills: list[tuple[str, CompliantSkill]],
    yields_pa: list[float],
    base: str | None = None,
    seed: int = 0,
) -> list[dict]:
    """Every skill on every σ_y: ``rolling.evals`` of results.json."""
    name = base if base is not None else next(iter(scn.doughs))
    if name not in scn.doughs:
        valid = ", ".join(scn.doughs)
        raise ScenarioError(f"--dough {name!r}: not a dough of {scn.path} (doughs: {valid})")
    evals = []
    for label, skill in skills:
        for y in yields_pa:
            _, fig = play(scn, skill, dough_with_yield(scn.doughs[name], y), seed)
            keys = ("fy_max_n", "fz_mean_n", "stuck", "finished", "success", "thinning")
            evals.append({"skill": label, "yield_pa": float(y), **{k: fig[k] for k in keys}})
    return evals


def write_results(out: Path, scn: RollingScenario, evals: list[dict]) -> Path:
    import json

    out.mkdir(parents=True, exist_ok=True)
    path = out / "results.json"
    body = {"scenario": scn.name, "rolling": {"scenario": scn.name, "evals": evals}}
    path.write_text(json.dumps(body, indent=2))
    return path
