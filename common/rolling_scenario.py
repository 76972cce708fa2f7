"""Rolling scenario files (P2 §IV, dough rolling): doughs, the hand's stroke and the phases.

A rolling scenario (``kind = "rolling"``) names the doughs, the rolling pin, the demonstrated
stroke and the phases run one after the other: teleoperated demonstrations that learn the
stroke and then the force, autonomous runs of a skill, and shared-control corrections that
save a corrected skill. Loading is pure (tomllib) and every error is a
:class:`~common.errors.ScenarioError` naming the file, the field path, what is expected and the
bad value, as for the periodic format of :mod:`common.scenario`. The values it gives are those
of :mod:`common.rolling_spec`, importable from here.
"""

from __future__ import annotations

import re
import tomllib
import zlib
from pathlib import Path
from typing import Any

from common.dough import DoughConfig, RollerConfig
from common.errors import ScenarioError
from common.rolling_spec import (
    Control,
    CorrectSpec,
    Criteria,
    ExpectSpec,
    PhaseSpec,
    RollingOperatorSpec,
    RollingScenario,
    StrokeSpec,
)
from common.scenario import (
    DAMPING_MAX_N_S_M,
    FORCE_AMPLITUDE_MAX_N,
    MOTION_AMPLITUDE_MAX_M,
    STIFFNESS_MAX_N_M,
    FourierAxis,
    Scenario,
    _Parser,
    parse_scenario,
)

DURATION_MAX_S = 60.0
STROKES_MAX = 100
LIFT_MAX_M = 0.1  # the correcting hand's excursion around its grasp height
SEED_MAX = 2**32 - 1
F_MAX = FORCE_AMPLITUDE_MAX_N

# A number's range: (lower bound, lower bound open, upper bound, unit).
_Range = tuple[float, bool, float, str]
_OPERATOR: dict[str, _Range] = {
    "stiffness": (0.0, True, STIFFNESS_MAX_N_M, "N/m"),
    "damping": (0.0, False, DAMPING_MAX_N_S_M, "N s/m"),
    "reaction_s": (0.0, False, 2.0, "s"),
    "perception_hz": (0.0, True, 100.0, "Hz"),
}
_ROLLER = {"radius": "radius_m", "length": "length_m", "mass": "mass_kg", "offset": "offset_m"}
_CRITERIA: dict[str, _Range] = {
    "stuck_fy": (0.0, True, F_MAX, "N"),
    "stuck_s": (0.0, True, DURATION_MAX_S, "s"),
    "success_fy": (0.0, True, F_MAX, "N"),
    "finished_thinning": (0.0, True, 1.0, ""),
}
_STROKE: dict[str, _Range] = {
    "amplitude": (0.0, True, MOTION_AMPLITUDE_MAX_M, "m"),
    "duration": (0.0, True, DURATION_MAX_S, "s"),
    "approach_speed": (0.0, True, 0.5, "m/s"),
    "hover": (0.0, True, 0.3, "m"),
}
_CORRECT: dict[str, _Range] = {
    "fy_target": (0.0, True, F_MAX, "N"),
    "start_fy": (0.0, True, F_MAX, "N"),
    "gain": (0.0, True, 1.0, "m/(N s)"),
    "max_rate": (0.0, True, 0.5, "m/s"),
    "device_gain": (0.0, True, STIFFNESS_MAX_N_M, "N/m"),
}
_EXPECT: dict[str, _Range] = {
    "fy_max_gt": (0.0, True, F_MAX, "N"),
    "fy_max_lt": (0.0, True, F_MAX, "N"),
    "effort_ratio_lt": (0.0, True, 10.0, ""),
    "motion_rmse_y_lt": (0.0, True, MOTION_AMPLITUDE_MAX_M, "m"),
}
_EXPECT_FLAGS = ("success", "stuck", "finished")
# A dough's TOML keys: scalars and [x, y] pairs, by the DoughConfig field each fills.
_DOUGH: dict[str, _Range] = {
    "yield_pa": (0.0, True, 1e5, "Pa"),
    "modulus_pa": (0.0, True, 1e7, "Pa"),
    "viscosity_pa_s": (0.0, False, 1e5, "Pa s"),
    "thickness": (0.0, True, 0.08, "m"),
    "hardening": (0.0, False, 2.0, ""),
    "ripple": (0.0, False, 0.02, "m"),
    "friction": (0.0, False, 2.0, ""),
}
_DOUGH_PAIRS: dict[str, _Range] = {
    "size": (0.0, True, 0.5, "m"),
    "cell": (0.0, True, 0.02, "m"),
    "patch": (0.0, True, 1.0, "m"),
}
_DOUGH_FIELDS = {"thickness": "thickness_m", "ripple": "ripple_m", "size": "size_m"}
_DOUGH_FIELDS |= {"cell": "cell_m", "patch": "patch_m"}
_DOUGH_REQUIRED = ("yield_pa", "modulus_pa", "viscosity_pa_s", "thickness", "size", "seed")
_DOUGH_KEYS = tuple(dict.fromkeys((*_DOUGH_REQUIRED, *_DOUGH, *_DOUGH_PAIRS)))
_TOP = ("name", "kind", "center", "operator", "roller", "criteria", "dough", "stroke", "phase")
_PHASE = ("name", "dough", "control", "fz", "learn", "save", "skill", "strokes", "correct")
_PHASE += ("expect",)
_SKILL_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
_HAND = (Control.TELEOPERATION, Control.FORCE_TELEOPERATION)
_CONTROLS = tuple(c.value for c in Control)


def load_rolling_scenario(path: str | Path) -> RollingScenario:
    """Read and validate a rolling scenario TOML file."""
    data, crc = _read(path)
    return parse_rolling_scenario(data, str(path), crc)


def load_any_scenario(path: str | Path) -> Scenario | RollingScenario:
    """Read a scenario TOML file once and parse it by its ``kind`` (absent = periodic)."""
    source = str(path)
    data, crc = _read(path)
    kind = data.get("kind", "periodic")
    if kind == "periodic":
        data.pop("kind", None)
        return parse_scenario(data, source)
    if kind == "rolling":
        return parse_rolling_scenario(data, source, crc)
    raise ScenarioError(f"{source}: kind: must be one of periodic, rolling, got {kind!r}")


def _read(path: str | Path) -> tuple[dict, int]:
    source = str(path)
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        raise ScenarioError(f"{source}: scenario file not found") from None
    except OSError as exc:
        raise ScenarioError(f"{source}: cannot read scenario file: {exc}") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ScenarioError(f"{source}: invalid TOML: {exc}") from None
    return data, zlib.crc32(raw)


def parse_rolling_scenario(data: dict, source: str, crc: int) -> RollingScenario:
    """Validate a parsed rolling scenario table. ``source`` names it in the errors and
    relative skill files are found from its directory; ``crc`` is the file's zlib.crc32."""
    p = _RollingParser(source)
    p.keys(data, "", _TOP, required=("name", "kind", "center", "dough", "stroke", "phase"))
    if data["kind"] != "rolling":
        p.fail("kind", "must be 'rolling' for a rolling scenario", data["kind"])
    doughs = p.doughs(data["dough"], "dough")
    stroke = p.stroke(data["stroke"], "stroke")
    return RollingScenario(
        name=p.name(data["name"], "name"),
        center=p.center(data["center"], "center"),
        operator=RollingOperatorSpec(**p.table(data.get("operator", {}), "operator", _OPERATOR)),
        roller=p.roller(data.get("roller", {}), "roller"),
        criteria=p.criteria(data.get("criteria", {}), "criteria"),
        doughs=doughs,
        stroke=stroke,
        phases=p.phases(data["phase"], "phase", doughs, stroke),
        path=source,
        crc=int(crc),
    )


def _fmt(v: float) -> str:
    """1e5 as ``1e5``, 1.5e4 as ``1.5e4``, smaller numbers as ``%g``."""
    if abs(v) < 1e4:
        return f"{v:g}"
    mantissa, exponent = f"{v:e}".split("e")
    return f"{mantissa.rstrip('0').rstrip('.')}e{int(exponent)}"


class _RollingParser(_Parser):
    """The periodic parser's checks plus the rolling format's tables."""

    def ranged(self, value: Any, path: str, r: _Range) -> float:
        lo, lo_open, hi, unit = r
        expected = f"a number {'>' if lo_open else '>='} {_fmt(lo)} and <= {_fmt(hi)} {unit}"
        expected = expected.rstrip()
        v = self.number(value, path, expected)
        if not ((v > lo if lo_open else v >= lo) and v <= hi):
            self.fail(path, f"must be {expected}", value)
        return v

    def table(self, t: Any, path: str, ranges: dict[str, _Range]) -> dict:
        """The numbers of table ``t`` (only ``ranges``' keys), by key."""
        self.keys(t, path, tuple(ranges), required=())
        return {k: self.ranged(v, f"{path}.{k}", ranges[k]) for k, v in t.items()}

    def integer(self, value: Any, path: str, lo: int, hi: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            self.fail(path, f"must be an integer >= {lo} and <= {hi}", value)
        return value

    def choice(self, value: Any, path: str, valid: tuple[str, ...], what: str = "one of") -> str:
        if not isinstance(value, str) or value not in valid:
            self.fail(path, f"must be {what} {', '.join(valid)}", value)
        return value

    def pair(self, value: Any, path: str, r: _Range, what: str) -> tuple[float, float]:
        if not isinstance(value, list) or len(value) != 2:
            self.fail(path, f"must be an array of 2 numbers {what} in {r[3]}", value)
        a, b = (self.ranged(v, f"{path}[{k}]", r) for k, v in enumerate(value))
        return a, b

    def interval(self, value: Any, path: str, bound: float, unit: str) -> tuple[float, float]:
        lo, hi = self.pair(value, path, (-bound, False, bound, unit), "[lo, hi]")
        if not lo < hi:
            self.fail(path, f"must be [lo, hi] with lo < hi ({unit})", value)
        return lo, hi

    def config(self, cls: type, kwargs: dict, path: str, fields: dict[str, str]) -> Any:
        """``cls(**kwargs)``; its ValueError names the field by its TOML key under ``path``."""
        try:
            return cls(**kwargs)
        except ValueError as exc:
            m = re.match(r"(\w+)(\[\d+\])? (.*)", str(exc), re.S)
            if m is None:
                raise ScenarioError(f"{self.source}: {path}: {exc}") from None
            key = {f: k for k, f in fields.items()}.get(m[1], m[1])
            raise ScenarioError(f"{self.source}: {path}.{key}{m[2] or ''}: {m[3]}") from None

    def below(self, path: str, value: float, other: str, bound: float, unit: str) -> None:
        if value >= bound:
            self.fail(path, f"must be below {other} ({bound:g} {unit})", value)

    def roller(self, t: Any, path: str) -> RollerConfig:
        self.keys(t, path, tuple(_ROLLER), required=())
        kwargs = {_ROLLER[k]: self.number(v, f"{path}.{k}") for k, v in t.items()}
        return self.config(RollerConfig, kwargs, path, _ROLLER)

    def criteria(self, t: Any, path: str) -> Criteria:
        c = Criteria(**self.table(t, path, _CRITERIA))
        self.below(f"{path}.success_fy", c.success_fy, "stuck_fy", c.stuck_fy, "N")
        return c

    def doughs(self, t: Any, path: str) -> dict[str, DoughConfig]:
        if not isinstance(t, dict) or not t:
            self.fail(path, "must hold at least one [dough.<name>] table", t)
        return {self.name(k, f"{path}.{k}"): self.dough(v, f"{path}.{k}") for k, v in t.items()}

    def dough(self, t: Any, path: str) -> DoughConfig:
        self.keys(t, path, _DOUGH_KEYS, _DOUGH_REQUIRED)
        kwargs: dict[str, Any] = {"seed": self.integer(t["seed"], f"{path}.seed", 0, SEED_MAX)}
        for key, v in t.items():
            f = _DOUGH_FIELDS.get(key, key)
            if key in _DOUGH:
                kwargs[f] = self.ranged(v, f"{path}.{key}", _DOUGH[key])
            elif key in _DOUGH_PAIRS:
                kwargs[f] = self.pair(v, f"{path}.{key}", _DOUGH_PAIRS[key], "[x, y]")
        return self.config(DoughConfig, kwargs, path, _DOUGH_FIELDS)

    def stroke(self, t: Any, path: str) -> StrokeSpec:
        keys = (*_STROKE, "strokes")
        self.keys(t, path, keys, required=keys)
        strokes = self.integer(t["strokes"], f"{path}.strokes", 1, STROKES_MAX)
        rest = {k: v for k, v in t.items() if k != "strokes"}
        return StrokeSpec(strokes=strokes, **self.table(rest, path, _STROKE))

    def phases(self, raw: Any, path: str, doughs: dict, stroke: StrokeSpec) -> tuple:
        if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
            self.fail(path, "must be an array of tables ([[phase]])", raw)
        if not raw:
            self.fail(path, "must hold at least one phase", raw)
        done: list[PhaseSpec] = []
        for i, t in enumerate(raw):
            done.append(self.phase(t, f"{path}[{i}]", doughs, stroke, done))
        return tuple(done)

    def phase(self, t: dict, path: str, doughs: dict, stroke: StrokeSpec, earlier: list):
        self.keys(t, path, _PHASE, required=("name", "dough", "control"))
        name = self.name(t["name"], f"{path}.name")
        names = [q.name for q in earlier]
        if name in names:
            self.fail(f"{path}.name", f"must be unique, used by phase[{names.index(name)}]", name)
        dough = self.choice(t["dough"], f"{path}.dough", tuple(doughs), "one of the doughs")
        control = Control(self.choice(t["control"], f"{path}.control", _CONTROLS))
        strokes = self.integer(t.get("strokes", stroke.strokes), f"{path}.strokes", 1, STROKES_MAX)
        learn = self.learn(t, path, control, earlier)
        skill, skill_file = self.skill(t, path, control, earlier)
        fz, save = self.fz(t, path, control), self.save(t, path, control, learn, earlier)
        expect = self.expect(t.get("expect", {}), f"{path}.expect", control, strokes)
        correct = self.correct(t, path, control)
        return PhaseSpec(
            name, dough, control, fz, learn, save, skill, skill_file, strokes, correct, expect
        )

    def allowed(self, t: dict, path: str, key: str, control: Control, ok: tuple) -> bool:
        """Whether phase ``t`` has ``key``: required with the controls ``ok``, refused with
        the others."""
        if key in t and control not in ok:
            names = " or ".join(repr(c.value) for c in ok)
            self.fail(f"{path}.{key}", f"only allowed with control = {names}", t[key])
        if key not in t and control in ok:
            raise ScenarioError(
                f"{self.source}: {path}.{key}: missing required key in {path} "
                f"(required with control = {control.value!r})"
            )
        return key in t

    def learn(self, t: dict, path: str, control: Control, earlier: list) -> str | None:
        motion = any(q.learn == "motion" for q in earlier)
        learn = t.get("learn")
        if learn is not None:
            self.choice(learn, f"{path}.learn", ("motion", "force"))
            needs = Control.TELEOPERATION if learn == "motion" else Control.FORCE_TELEOPERATION
            if control is not needs:
                why = f"{learn!r} needs control = {needs.value!r} (this phase: {control.value!r})"
                self.fail(f"{path}.learn", why, learn)
            if learn == "force" and not motion:
                why = "'force' needs an earlier phase with learn = 'motion'"
                self.fail(f"{path}.learn", why, learn)
        if control is Control.FORCE_TELEOPERATION and not motion:
            why = "'force_teleoperation' needs an earlier phase that learned 'motion' (x-y)"
            self.fail(f"{path}.control", why, control.value)
        return learn

    def fz(self, t: dict, path: str, control: Control) -> FourierAxis | None:
        if not self.allowed(t, path, "fz", control, _HAND):
            return None
        value = t["fz"]
        if isinstance(value, dict):
            axis = self.axis(value, f"{path}.fz", F_MAX, "N")
        else:
            axis = FourierAxis(self.ranged(value, f"{path}.fz", (-F_MAX, False, F_MAX, "N")))
        if axis.mean + (axis.bound - abs(axis.mean)) >= 0.0:
            why = "must press down (< 0 N) all along the stroke: mean + Σ|cos| + Σ|sin| < 0"
            self.fail(f"{path}.fz", why, value)
        return axis

    def skill(self, t: dict, path: str, control: Control, earlier: list) -> tuple:
        if not self.allowed(t, path, "skill", control, (Control.AUTONOMOUS, Control.SHARED)):
            return None, None
        skill = self.name(t["skill"], f"{path}.skill")
        saved = [q.save for q in earlier if q.save is not None]
        if skill in saved:
            return skill, None
        file = Path(skill)
        file = file if file.is_absolute() else Path(self.source).parent / file
        if not file.is_file():
            raise ScenarioError(
                f"{self.source}: {path}.skill: {skill!r} is not saved by an earlier phase "
                f"(saved: {', '.join(saved) or 'none'}) and is no skill file ({file} not found)"
            )
        return skill, file

    def save(self, t: dict, path: str, control: Control, learn: str | None, earlier: list):
        save = t.get("save")
        if save is None:
            return None
        if not isinstance(save, str) or _SKILL_NAME.fullmatch(save) is None:
            self.fail(f"{path}.save", "must be a name of letters, digits, '_', '-', '.'", save)
        if learn != "force" and control is not Control.SHARED:
            why = "needs a phase that produces a skill (learn = 'force' or control = 'shared')"
            self.fail(f"{path}.save", why, save)
        saved = [q.save for q in earlier]
        if save in saved:
            self.fail(f"{path}.save", f"must be unique, saved by phase[{saved.index(save)}]", save)
        return save

    def correct(self, t: dict, path: str, control: Control) -> CorrectSpec | None:
        if not self.allowed(t, path, "correct", control, (Control.SHARED,)):
            return None
        t, path = t["correct"], f"{path}.correct"
        keys = (*_CORRECT, "lift")
        self.keys(t, path, (*keys, "relax"), required=keys)
        lift = self.interval(t["lift"], f"{path}.lift", LIFT_MAX_M, "m")
        if not lift[0] < 0.0 < lift[1]:
            self.fail(f"{path}.lift", "must be [lo, hi] m with lo < 0 < hi", t["lift"])
        rest = {k: v for k, v in t.items() if k not in ("lift", "relax")}
        relax = self.ranged(t.get("relax", 1.0), f"{path}.relax", (0.0, True, 1.0, ""))
        c = CorrectSpec(lift=lift, relax=relax, **self.table(rest, path, _CORRECT))
        self.below(f"{path}.fy_target", c.fy_target, "start_fy", c.start_fy, "N")
        return c

    def expect(self, t: Any, path: str, control: Control, strokes: int) -> ExpectSpec:
        self.keys(t, path, (*_EXPECT_FLAGS, *_EXPECT, "after_stroke", "fz_mean"), required=())
        kwargs: dict[str, Any] = {}
        for key, v in t.items():
            if key in _EXPECT_FLAGS:
                if not isinstance(v, bool):
                    self.fail(f"{path}.{key}", "must be true or false", v)
                kwargs[key] = v
            elif key in _EXPECT:
                kwargs[key] = self.ranged(v, f"{path}.{key}", _EXPECT[key])
        if "after_stroke" in t:
            n = strokes - 1  # the bounds need a stroke after it
            kwargs["after_stroke"] = self.integer(t["after_stroke"], f"{path}.after_stroke", 0, n)
        if "fz_mean" in t:
            kwargs["fz_mean"] = self.interval(t["fz_mean"], f"{path}.fz_mean", F_MAX, "N")
        e = ExpectSpec(**kwargs)
        if e.effort_ratio_lt is not None and control is not Control.SHARED:
            v = e.effort_ratio_lt
            self.fail(f"{path}.effort_ratio_lt", "only allowed with control = 'shared'", v)
        if e.fy_max_gt is not None and e.fy_max_lt is not None:
            self.below(f"{path}.fy_max_gt", e.fy_max_gt, "fy_max_lt", e.fy_max_lt, "N")
        return e
