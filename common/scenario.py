"""Scenario files: periodic skills demonstrated one after the other, loaded from TOML.

Each skill gives x, y (m, offsets from the workspace centre) and the normal force fz (N, negative =
pressing down) as Fourier series in the demonstrated phase θ = ω (t − t_start). Loading is pure
(tomllib + numpy) and every error is a :class:`~common.errors.ScenarioError` naming the file, the
field path, the bad value and what is expected.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from common.errors import ScenarioError

MAX_HARMONICS = 8
OMEGA_MAX_RAD_S = 20.0
CENTER_MAX_M = 1.0
MOTION_AMPLITUDE_MAX_M = 0.3
FORCE_AMPLITUDE_MAX_N = 150.0
STIFFNESS_MAX_N_M = 1e4
DAMPING_MAX_N_S_M = 1e3
DEFAULT_STIFFNESS_N_M = 600.0
DEFAULT_DAMPING_N_S_M = 40.0

_TOP_KEYS = ("name", "center", "operator", "skill")
_OPERATOR_KEYS = ("stiffness", "damping")
_SKILL_KEYS = ("name", "omega", "demo", "hands_off", "x", "y", "fz")
_AXIS_KEYS = ("mean", "cos", "sin")


@dataclass(frozen=True)
class FourierAxis:
    """``mean + Σ_k cos[k-1]·cos(kθ) + sin[k-1]·sin(kθ)``; missing harmonics are 0."""

    mean: float = 0.0
    cos: tuple[float, ...] = ()
    sin: tuple[float, ...] = ()

    @property
    def harmonics(self) -> int:
        """Highest harmonic present."""
        return max(len(self.cos), len(self.sin))

    @property
    def bound(self) -> float:
        """Upper bound of |value(θ)|: |mean| + Σ|cos| + Σ|sin|."""
        return abs(self.mean) + sum(map(abs, self.cos)) + sum(map(abs, self.sin))

    def padded(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The cos and sin amplitudes as two (n,) arrays, zero-padded (n >= harmonics)."""
        a, b = np.zeros(n), np.zeros(n)
        a[: len(self.cos)] = self.cos
        b[: len(self.sin)] = self.sin
        return a, b

    def value(self, theta: float | np.ndarray) -> float | np.ndarray:
        """The series at phase θ (rad); same shape as ``theta``."""
        a, b = self.padded(self.harmonics)
        kt = np.multiply.outer(np.asarray(theta, dtype=float), np.arange(1, a.size + 1))
        return _scalar(self.mean + np.cos(kt) @ a + np.sin(kt) @ b)

    def rate(self, theta: float | np.ndarray) -> float | np.ndarray:
        """dvalue/dθ at phase θ; same shape as ``theta``."""
        a, b = self.padded(self.harmonics)
        k = np.arange(1, a.size + 1)
        kt = np.multiply.outer(np.asarray(theta, dtype=float), k)
        return _scalar(np.cos(kt) @ (k * b) - np.sin(kt) @ (k * a))


def _scalar(v: np.ndarray) -> float | np.ndarray:
    return float(v) if np.ndim(v) == 0 else v


@dataclass(frozen=True)
class OperatorSpec:
    """The operator's hand on the teacher robot's handle."""

    stiffness: float = DEFAULT_STIFFNESS_N_M  # N/m
    damping: float = DEFAULT_DAMPING_N_S_M  # N s/m


@dataclass(frozen=True)
class SkillSpec:
    """One periodic skill: demonstrated for ``demo_s`` from ``t_start``, then ``hands_off_s``."""

    name: str
    omega: float  # rad/s, base frequency
    demo_s: float
    hands_off_s: float
    x: FourierAxis  # m, offset from the centre
    y: FourierAxis  # m, offset from the centre
    fz: FourierAxis  # N, normal force, negative = pressing down
    t_start: float  # s, when the demo starts

    @property
    def t_hands_off(self) -> float:
        """Start of the hands-off window (end of the demo), s."""
        return self.t_start + self.demo_s

    @property
    def t_end(self) -> float:
        """End of the hands-off window, s."""
        return self.t_start + self.demo_s + self.hands_off_s

    def phase(self, t: float | np.ndarray) -> float | np.ndarray:
        """Demonstrated phase θ = ω (t − t_start), rad."""
        return self.omega * (t - self.t_start)

    def position(self, theta: float | np.ndarray) -> np.ndarray:
        """x-y offset from the centre at phase θ, m: shape (2,) + shape(θ)."""
        return np.array([self.x.value(theta), self.y.value(theta)])

    def position_rate(self, theta: float | np.ndarray) -> np.ndarray:
        """d position / dθ, m/rad: shape (2,) + shape(θ)."""
        return np.array([self.x.rate(theta), self.y.rate(theta)])

    def coefficients(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows x, y, fz: ``mean`` (3,), ``cos`` (3, n), ``sin`` (3, n), n = most harmonics."""
        axes = (self.x, self.y, self.fz)
        n = max(a.harmonics for a in axes)
        cs = [a.padded(n) for a in axes]
        return (
            np.array([a.mean for a in axes]),
            np.array([c for c, _ in cs]).reshape(3, n),
            np.array([s for _, s in cs]).reshape(3, n),
        )


@dataclass(frozen=True)
class Scenario:
    """Skills demonstrated one after the other around a workspace centre."""

    name: str
    center: tuple[float, float]  # m, base frame, on the table
    operator: OperatorSpec
    skills: tuple[SkillSpec, ...]
    path: str  # where it was loaded from

    @property
    def duration_s(self) -> float:
        """End of the last skill's hands-off window, s."""
        return self.skills[-1].t_end

    def skill_at(self, t: float) -> tuple[int, SkillSpec] | None:
        """The skill whose demo or hands-off window holds ``t`` (None before 0 or after the end)."""
        for i, skill in enumerate(self.skills):
            if skill.t_start <= t < skill.t_end:
                return i, skill
        return None


def scenario_namer(scenario: Scenario):
    """``t`` (s of scenario time) → the name of the skill demonstrated or run then, or None."""

    def name_at(t: float) -> str | None:
        hit = scenario.skill_at(t)
        return hit[1].name if hit is not None else None

    return name_at


def bundled_scenario(name: str) -> Path:
    """The packaged ``teleteach/scenarios/<name>`` if installed, else the repository's."""
    root = Path(__file__).resolve().parent.parent
    packaged = root / "teleteach" / "scenarios" / name
    return packaged if packaged.is_file() else root / "scenarios" / name


def default_scenario_path() -> Path:
    """The paper's scenario, ``paper.toml``."""
    return bundled_scenario("paper.toml")


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file."""
    source = str(path)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ScenarioError(f"{source}: scenario file not found") from None
    except OSError as exc:
        raise ScenarioError(f"{source}: cannot read scenario file: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: invalid TOML: {exc}") from None
    return parse_scenario(data, source)


def parse_scenario(data: dict, source: str) -> Scenario:
    """Validate a parsed scenario table; ``source`` names it in error messages."""
    p = _Parser(source)
    p.keys(data, "", _TOP_KEYS, required=("name", "center", "skill"))
    name = p.name(data["name"], "name")
    center = p.center(data["center"], "center")
    operator = p.operator(data.get("operator", {}), "operator")
    raw_skills = data["skill"]
    if not isinstance(raw_skills, list) or not all(isinstance(s, dict) for s in raw_skills):
        p.fail("skill", "must be an array of tables ([[skill]])", raw_skills)
    if not raw_skills:
        p.fail("skill", "must hold at least one skill", raw_skills)
    skills: list[SkillSpec] = []
    t = 0.0
    for i, raw in enumerate(raw_skills):
        skill = p.skill(raw, f"skill[{i}]", t)
        previous = [s.name for s in skills]
        if skill.name in previous:
            j = previous.index(skill.name)
            p.fail(f"skill[{i}].name", f"must be unique, already used by skill[{j}]", skill.name)
        skills.append(skill)
        t = skill.t_end
    return Scenario(name, center, operator, tuple(skills), source)


class _Parser:
    """Field checks that raise ScenarioError naming ``source`` and the field path."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, path: str, expected: str, got: Any) -> NoReturn:
        raise ScenarioError(f"{self.source}: {path}: {expected}, got {got!r}")

    def keys(
        self, table: Any, path: str, valid: tuple[str, ...], required: tuple[str, ...]
    ) -> None:
        where = path or "top level"
        if not isinstance(table, dict):
            self.fail(where, "must be a table", table)
        prefix = f"{self.source}: {path + '.' if path else ''}"
        for key in table:
            if key not in valid:
                raise ScenarioError(
                    f"{prefix}{key}: unknown key {key!r} in {where}; valid keys: {', '.join(valid)}"
                )
        for key in required:
            if key not in table:
                raise ScenarioError(
                    f"{prefix}{key}: missing required key in {where} "
                    f"(required: {', '.join(required)})"
                )

    def number(self, value: Any, path: str, expected: str = "a number") -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(path, f"must be {expected}", value)
        if not math.isfinite(value):
            self.fail(path, f"must be finite ({expected})", value)
        return float(value)

    def in_range(
        self, value: Any, path: str, lo: float, hi: float, lo_open: bool, unit: str
    ) -> float:
        op = ">" if lo_open else ">="
        upper = f" and <= {hi:g}" if math.isfinite(hi) else ""
        expected = f"a number {op} {lo:g}{upper} {unit}"
        v = self.number(value, path, expected)
        if not ((v > lo if lo_open else v >= lo) and v <= hi):
            self.fail(path, f"must be {expected}", value)
        return v

    def numbers(self, value: Any, path: str) -> tuple[float, ...]:
        if not isinstance(value, list):
            self.fail(path, "must be an array of numbers", value)
        if len(value) > MAX_HARMONICS:
            self.fail(path, f"must hold at most {MAX_HARMONICS} harmonics", value)
        return tuple(self.number(v, f"{path}[{k}]") for k, v in enumerate(value))

    def name(self, value: Any, path: str) -> str:
        if not isinstance(value, str) or not value.strip():
            self.fail(path, "must be a non-empty string", value)
        return value

    def center(self, value: Any, path: str) -> tuple[float, float]:
        if not isinstance(value, list) or len(value) != 2:
            self.fail(path, "must be an array of 2 numbers [x, y] in m", value)
        x, y = (self.number(v, f"{path}[{k}]") for k, v in enumerate(value))
        if math.hypot(x, y) > CENTER_MAX_M:
            self.fail(path, f"must lie within {CENTER_MAX_M:g} m of the base", value)
        return x, y

    def operator(self, table: Any, path: str) -> OperatorSpec:
        self.keys(table, path, _OPERATOR_KEYS, required=())
        stiffness = self.in_range(
            table.get("stiffness", DEFAULT_STIFFNESS_N_M),
            f"{path}.stiffness",
            0.0,
            STIFFNESS_MAX_N_M,
            True,
            "N/m",
        )
        damping = self.in_range(
            table.get("damping", DEFAULT_DAMPING_N_S_M),
            f"{path}.damping",
            0.0,
            DAMPING_MAX_N_S_M,
            False,
            "N s/m",
        )
        return OperatorSpec(stiffness, damping)

    def axis(self, table: Any, path: str, bound: float, unit: str) -> FourierAxis:
        self.keys(table, path, _AXIS_KEYS, required=())
        axis = FourierAxis(
            mean=self.number(table.get("mean", 0.0), f"{path}.mean"),
            cos=self.numbers(table.get("cos", []), f"{path}.cos"),
            sin=self.numbers(table.get("sin", []), f"{path}.sin"),
        )
        if axis.bound > bound:
            self.fail(
                path, f"amplitude |mean| + Σ|cos| + Σ|sin| must be <= {bound:g} {unit}", axis.bound
            )
        return axis

    def skill(self, table: Any, path: str, t_start: float) -> SkillSpec:
        self.keys(table, path, _SKILL_KEYS, required=_SKILL_KEYS)
        return SkillSpec(
            name=self.name(table["name"], f"{path}.name"),
            omega=self.in_range(
                table["omega"], f"{path}.omega", 0.0, OMEGA_MAX_RAD_S, True, "rad/s"
            ),
            demo_s=self.in_range(table["demo"], f"{path}.demo", 0.0, math.inf, True, "s"),
            hands_off_s=self.in_range(
                table["hands_off"], f"{path}.hands_off", 0.0, math.inf, False, "s"
            ),
            x=self.axis(table["x"], f"{path}.x", MOTION_AMPLITUDE_MAX_M, "m"),
            y=self.axis(table["y"], f"{path}.y", MOTION_AMPLITUDE_MAX_M, "m"),
            fz=self.axis(table["fz"], f"{path}.fz", FORCE_AMPLITUDE_MAX_N, "N"),
            t_start=t_start,
        )
