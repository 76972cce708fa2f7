"""Whether a Panda can follow a skill: the joint speeds its motion asks for on the table.

The Panda's joint speed limits (2.2-2.6 rad/s) bound its tool speed far below its 1.7 m/s
Cartesian limit in some directions: with the tool pointing down at the table, moving along x
(towards and away from the base) takes the elbow and shoulder together, and the arm cannot go
faster than 0.55-0.7 m/s that way (1.2-1.4 m/s along y). A skill asking more makes the joints
brake at 90% of their limits and the wrist saturate, and no controller can track it.
"""

from __future__ import annotations

import numpy as np

from common.dynamics import PandaDynamics
from common.errors import ScenarioError
from common.panda import DQ_MAX_RAD_S, PandaConfig
from common.scenario import Scenario, SkillSpec
from common.task_control import R_TOOL_DOWN

POINTS = 48  # samples of the shape over one period


def joint_speed_fraction(
    dyn: PandaDynamics, skill: SkillSpec, centre, z: float, q_seed: np.ndarray
) -> tuple[float, float]:
    """The largest |q̇_j| / q̇_max,j the skill's motion asks for over one period (the tool held
    pointing down: q̇ = J⁺ [v; 0] at the inverse kinematics of each point), and the tool speed
    (m/s) at that point."""
    theta = np.linspace(0.0, 2.0 * np.pi, POINTS, endpoint=False)
    px, py = skill.x.value(theta), skill.y.value(theta)
    vx, vy = skill.omega * skill.x.rate(theta), skill.omega * skill.y.rate(theta)
    worst, speed = 0.0, 0.0
    q = np.array(q_seed, dtype=float)
    for i in range(POINTS):
        target = np.array([centre[0] + px[i], centre[1] + py[i], z])
        q = dyn.inverse_kinematics(target, R_TOOL_DOWN, q)
        dyn.update(q, np.zeros(7))
        dq = np.linalg.pinv(dyn.J) @ np.array([vx[i], vy[i], 0.0, 0.0, 0.0, 0.0])
        frac = float(np.max(np.abs(dq) / DQ_MAX_RAD_S))
        if frac > worst:
            worst, speed = frac, float(np.hypot(vx[i], vy[i]))
    return worst, speed


def unreachable(
    dyn: PandaDynamics, scenario: Scenario, z: float, q_seed: np.ndarray, limit: float
) -> list[str]:
    """One line per skill of ``scenario`` whose motion asks more than ``limit`` of a joint's
    speed limit."""
    out = []
    for i, skill in enumerate(scenario.skills):
        frac, speed = joint_speed_fraction(dyn, skill, scenario.center, z, q_seed)
        if frac > limit:
            out.append(
                f"skill[{i}] ({skill.name}): its motion asks {100 * frac:.0f}% of a joint's speed"
                f" limit (tool at {speed:.2f} m/s); the Panda follows at most {100 * limit:.0f}%"
                " (slower, or a smaller amplitude along x)"
            )
    return out


def check_reach(
    scenario: Scenario,
    z: float,
    limit: float,
    panda: PandaConfig | None = None,
    dyn: PandaDynamics | None = None,
) -> None:
    """Raise :class:`ScenarioError` naming every skill the Panda cannot follow (``limit``:
    the fraction of a joint's speed limit a skill may ask, ``z`` the handle's height)."""
    dyn = dyn or PandaDynamics(panda or PandaConfig())
    q0 = np.array(dyn.cfg.q_nominal, dtype=float)
    start = np.array([scenario.center[0], scenario.center[1], z])
    q0 = dyn.inverse_kinematics(start, R_TOOL_DOWN, q0)
    problems = unreachable(dyn, scenario, z, q0, limit)
    if problems:
        raise ScenarioError(f"{scenario.name}: " + "; ".join(problems))
