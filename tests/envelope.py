"""A seeded generator of skills and operators from the envelope (README, "What it can learn"):
what the student must learn. Each draw is a scenario dict with the skill's true base frequency.

The envelope: base frequency 0.8-4 rad/s; amplitudes 2-12 cm on each moving axis; ellipses,
lines along any direction in the plane, 1:2 and 1:3 Lissajous figures on either axis; contact
force oscillating at ω, 2ω or 3ω (or a mix), mean 4-20 N, swing up to 80% of the mean;
operator stiffness 300-1000 N/m, damping 20-60 N s/m; demonstrations of 30-50 s; and the
motion one the Panda can follow (its joint speed limits, :mod:`common.reach`).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from common.dynamics import PandaDynamics
from common.panda import PandaConfig
from common.reach import joint_speed_fraction
from common.safety import SafetyConfig
from common.scenario import parse_scenario
from common.task_control import R_TOOL_DOWN

KINDS = ("ellipse", "line", "lissajous")
CENTRE = (0.45, 0.0)
Z = 0.22  # the handle's height (TeacherConfig.start_z_m)


def _amp(rng) -> float:
    return float(rng.uniform(0.02, 0.12))


def _motion(kind: str, rng) -> tuple[dict, dict, str]:
    """x and y Fourier series of one drawn shape, and its description."""
    if kind == "ellipse":
        sense = float(rng.choice([-1.0, 1.0]))
        ax, ay = _amp(rng), _amp(rng)
        return {"cos": [ax]}, {"sin": [sense * ay]}, f"ellipse {ax * 100:.0f}x{ay * 100:.0f} cm"
    if kind == "line":
        theta = float(rng.uniform(0.0, math.pi))
        a = _amp(rng)
        x, y = a * math.cos(theta), a * math.sin(theta)
        return {"sin": [x]}, {"sin": [y]}, f"line {a * 100:.0f} cm at {math.degrees(theta):.0f}°"
    ratio = int(rng.choice([2, 3]))
    fast_axis = str(rng.choice(["x", "y"]))
    slow, fast = {"sin": [_amp(rng)]}, {"sin": [0.0] * (ratio - 1) + [_amp(rng)]}
    x, y = (slow, fast) if fast_axis == "y" else (fast, slow)
    return x, y, f"1:{ratio} Lissajous, fast along {fast_axis}"


def _force(rng) -> tuple[dict, str]:
    """fz (negative: pressing) with its swing at ω, 2ω, 3ω or a mix."""
    mean = float(rng.uniform(4.0, 20.0))
    swing = float(rng.uniform(0.0, 0.8)) * mean
    harmonics = [int(h) for h in rng.choice([1, 2, 3], size=int(rng.integers(1, 3)), replace=False)]
    share = rng.dirichlet(np.ones(len(harmonics)))
    cos = [0.0] * max(harmonics)
    for h, part in zip(harmonics, share, strict=True):
        cos[h - 1] = float(rng.choice([-1.0, 1.0])) * swing * float(part)
    desc = f"{mean:.0f} N ± {swing:.0f} at " + "+".join(f"{h}ω" for h in sorted(harmonics))
    return {"mean": -mean, "cos": cos}, desc


def draw_skill(rng, name: str, kind: str | None = None) -> tuple[dict, str]:
    """One skill table of a scenario and a one-line description."""
    kind = kind or str(rng.choice(KINDS))
    omega = float(rng.uniform(0.8, 4.0))
    x, y, shape = _motion(kind, rng)
    fz, force = _force(rng)
    skill = {
        "name": name,
        "omega": omega,
        "demo": float(rng.uniform(30.0, 50.0)),
        "hands_off": 8.0,
        "x": x,
        "y": y,
        "fz": fz,
    }
    return skill, f"{name}: {shape}, ω {omega:.2f} rad/s, {force}"


def reachable(skill: dict, fraction: float = SafetyConfig().reach_fraction) -> bool:
    """Whether the Panda can follow the skill's motion (:mod:`common.reach`): the envelope's
    fastest corners (12 cm at 3 × 4 rad/s, 1.4 m/s) are beyond its joint speed limits."""
    spec = parse_scenario({"name": "one", "center": list(CENTRE), "skill": [skill]}, "draw")
    return joint_speed_fraction(_dyn(), spec.skills[0], CENTRE, Z, _q0())[0] <= fraction


@functools.cache
def _dyn() -> PandaDynamics:
    return PandaDynamics(PandaConfig())


@functools.cache
def _q0() -> np.ndarray:
    start = np.array([CENTRE[0], CENTRE[1], Z])
    return _dyn().inverse_kinematics(start, R_TOOL_DOWN, np.array(PandaConfig().q_nominal))


def draw_scenario(seed: int, n_skills: int, kinds=None) -> tuple[dict, list[str]]:
    """A scenario of ``n_skills`` drawn skills the Panda can follow, with a drawn operator
    (``kinds``: one kind per skill, else drawn)."""
    rng = np.random.default_rng(seed)
    skills, lines = [], []
    for i in range(n_skills):
        while True:
            skill, line = draw_skill(rng, f"D{i + 1}", None if kinds is None else kinds[i])
            if reachable(skill):
                break
        skills.append(skill)
        lines.append(line)
    operator = {
        "stiffness": float(rng.uniform(300.0, 1000.0)),
        "damping": float(rng.uniform(20.0, 60.0)),
    }
    lines.append(f"operator {operator['stiffness']:.0f} N/m, {operator['damping']:.0f} N s/m")
    scenario = {
        "name": f"drawn-{seed}",
        "center": list(CENTRE),
        "operator": operator,
        "skill": skills,
    }
    return scenario, lines


def _series(axis: dict) -> str:
    def show(value):
        return [round(v, 4) for v in value] if isinstance(value, list) else round(value, 3)

    parts = [f"{key} = {show(axis[key])!r}" for key in ("mean", "cos", "sin") if key in axis]
    return "{ " + ", ".join(parts) + " }"


def to_toml(scenario: dict, lines: list[str]) -> str:
    """The scenario as a TOML file, each skill's description as its comment."""
    out = [f"# Drawn from the envelope by tests/envelope.py ({scenario['name']}).",
           f'name = "{scenario["name"]}"', f"center = {list(scenario['center'])!r}", "",
           "[operator]  # " + lines[-1]]  # fmt: skip
    out += [f"{key} = {value:.1f}" for key, value in scenario["operator"].items()]
    for skill, line in zip(scenario["skill"], lines, strict=False):
        out += ["", f"[[skill]]  # {line}", f'name = "{skill["name"]}"']
        out += [f"{key} = {skill[key]:.3f}" for key in ("omega", "demo", "hands_off")]
        out += [f"{axis} = {_series(skill[axis])}" for axis in ("x", "y", "fz")]
    return "\n".join(out) + "\n"


if __name__ == "__main__":  # python tests/envelope.py SEED N_SKILLS > scenario.toml
    import sys

    data, described = draw_scenario(int(sys.argv[1]), int(sys.argv[2]))
    print(to_toml(data, described), end="")
