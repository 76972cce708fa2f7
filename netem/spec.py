"""The network impairment spec, in Linux ``tc netem`` vocabulary.

A spec is a string ``delay=50ms,jitter=10ms,loss=5%,burst=4,dup=1%,reorder=2%,rate=1mbit,seed=3``
(also ``dist=uniform``, ``limit=500``; ``""``, ``none`` or ``off`` for no impairment) or the same
keys in a TOML table. Units:

- time: ``us``, ``ms``, ``s`` (also ``usec``, ``msec``, ``sec``); a bare number is ms (tc: µs);
- probability: ``5%`` or the fraction ``0.05``; a bare number > 1 is refused as ambiguous;
- rate: ``bit``, ``kbit``, ``mbit``, ``gbit`` in bit/s, and ``bps``, ``kbps``, ``mbps``, ``gbps``
  in *bytes*/s (×8), both SI (×1000) as in tc; a bare number is bit/s.

A profile (:class:`~netem.profile.NetemProfile`) holds one config per direction. Every error is a
:class:`NetemError` naming the field and the bad value.
"""

from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass, fields
from typing import Any

from common.errors import ConfigError

DISTS = ("normal", "uniform")
DEFAULT_LIMIT = 1000
SPEC_KEYS = ("delay", "jitter", "dist", "loss", "burst", "dup", "reorder", "rate", "limit", "seed")
# TOML-only numeric aliases: the NetemConfig field names (so to_dict() reads back).
TABLE_ALIASES = {"delay_ms": "delay", "jitter_ms": "jitter", "rate_bps": "rate"}
NULL_WORDS = ("", "none", "off")

_TIME_UNITS = {
    "": 1.0,
    "us": 1e-3,
    "usec": 1e-3,
    "ms": 1.0,
    "msec": 1.0,
    "s": 1e3,
    "sec": 1e3,
}
_RATE_UNITS = {
    "": 1.0,
    "bit": 1.0,
    "kbit": 1e3,
    "mbit": 1e6,
    "gbit": 1e9,
    "bps": 8.0,
    "kbps": 8e3,
    "mbps": 8e6,
    "gbps": 8e9,
}
_NUMBER = re.compile(r"^([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*([A-Za-z%]*)$")
_INTEGER = re.compile(r"^[+-]?\d+$")


class NetemError(ConfigError):
    """A network impairment spec, table or profile is invalid (names the field and the value)."""


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


# Range check of one NetemConfig field: the problem as text, or None if the value is valid.
def _field_problem(name: str, value: Any) -> str | None:
    if name in ("delay_ms", "jitter_ms"):
        if not _is_number(value) or not math.isfinite(value) or value < 0:
            return f"expected a finite {name[:-3]} >= 0"
    elif name == "loss":
        if not _is_number(value) or not 0.0 <= value < 1.0:
            return "expected a loss rate in [0%, 100%)"
    elif name == "dup":
        if not _is_number(value) or not 0.0 <= value <= 1.0:
            return "expected a probability in [0%, 100%]"
    elif name == "reorder":
        if not _is_number(value) or not 0.0 <= value <= 0.5:
            return (
                "expected a probability in [0%, 50%] (a reordering swaps a message with its "
                "successor, so at most every other message can be held back)"
            )
    elif name == "burst":
        if value is not None and (not _is_number(value) or not math.isfinite(value) or value < 1):
            return "expected a mean burst length >= 1 (messages)"
    elif name == "rate_bps":
        if value is not None and (not _is_number(value) or not math.isfinite(value) or value <= 0):
            return "expected a finite rate > 0"
    elif name == "limit":
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            return "expected an integer queue length >= 1"
    elif name == "seed":
        if value is not None and (
            not isinstance(value, int) or isinstance(value, bool) or value < 0
        ):
            return "expected an integer seed >= 0"
    elif name == "dist":
        if value not in DISTS:
            return "expected one of " + ", ".join(DISTS)
    return None


def _fmt(x: float) -> str:
    return f"{x:.12g}"


@dataclass(frozen=True)
class NetemConfig:
    """The impairment of one direction. Normal jitter samples that would make the total delay
    negative are clipped to a zero delay (see :mod:`netem.model`)."""

    delay_ms: float = 0.0  # fixed one-way delay
    jitter_ms: float = 0.0  # std (normal) or half-width (uniform) of the delay variation
    dist: str = "normal"  # "normal" | "uniform"
    loss: float = 0.0  # loss rate, fraction in [0, 1)
    burst: float | None = None  # mean loss-burst length (>= 1): Gilbert–Elliott; None: Bernoulli
    dup: float = 0.0  # duplication probability
    reorder: float = 0.0  # probability a message is delivered right after its successor
    rate_bps: float | None = None  # link rate in bit/s (serialisation delay); None: unlimited
    limit: int = DEFAULT_LIMIT  # link queue length in messages (tail drop), with rate_bps only
    seed: int | None = None  # None: the caller's run seed is used

    def __post_init__(self) -> None:
        for f in fields(self):
            self._check(f.name)
        for name in ("delay_ms", "jitter_ms", "loss", "dup", "reorder", "burst", "rate_bps"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, float(value))
        if self.burst is not None:
            if self.loss == 0.0:
                raise NetemError(
                    f"burst: a mean loss-burst length needs loss > 0, got burst={self.burst!r} "
                    "with loss=0"
                )
            top = self.burst / (self.burst + 1.0)
            if self.loss > top:
                raise NetemError(
                    f"loss: a mean burst of {_fmt(self.burst)} allows a loss rate of at most "
                    f"burst/(burst+1) = {_fmt(100 * top)}%, got loss={self.loss!r}"
                )

    def _check(self, name: str) -> None:
        value = getattr(self, name)
        problem = _field_problem(name, value)
        if problem is not None:
            raise NetemError(f"{name}: {problem}, got {value!r}")

    @property
    def is_null(self) -> bool:
        """True if nothing is impaired (every message delivered at once, unchanged)."""
        return (
            self.delay_ms == 0.0
            and self.jitter_ms == 0.0
            and self.loss == 0.0
            and self.dup == 0.0
            and self.reorder == 0.0
            and self.rate_bps is None
        )

    def to_dict(self) -> dict:
        """JSON-friendly dict of every field (the ``"netem"`` entry of results.json)."""
        return asdict(self)

    def to_spec(self) -> str:
        """Canonical spec string of the non-default fields (``"none"`` if there are none)."""
        parts = []
        if self.delay_ms:
            parts.append(f"delay={_fmt(self.delay_ms)}ms")
        if self.jitter_ms:
            parts.append(f"jitter={_fmt(self.jitter_ms)}ms")
        if self.dist != "normal":
            parts.append(f"dist={self.dist}")
        if self.loss:
            parts.append(f"loss={_fmt(100 * self.loss)}%")
        if self.burst is not None:
            parts.append(f"burst={_fmt(self.burst)}")
        if self.dup:
            parts.append(f"dup={_fmt(100 * self.dup)}%")
        if self.reorder:
            parts.append(f"reorder={_fmt(100 * self.reorder)}%")
        if self.rate_bps is not None:
            for unit, scale in (("gbit", 1e9), ("mbit", 1e6), ("kbit", 1e3), ("bit", 1.0)):
                if self.rate_bps >= scale or unit == "bit":
                    parts.append(f"rate={_fmt(self.rate_bps / scale)}{unit}")
                    break
        if self.limit != DEFAULT_LIMIT:
            parts.append(f"limit={self.limit}")
        if self.seed is not None:
            parts.append(f"seed={self.seed}")
        return ",".join(parts) if parts else "none"


NULL = NetemConfig()


def _fail(where: str, key: str, value: Any, problem: str) -> NetemError:
    return NetemError(f"{where}.{key}: {problem}, got {value!r}")


# Split a number-with-unit string into (number, lower-case unit), or raise naming the field.
def _number_unit(raw: str, where: str, key: str, example: str) -> tuple[float, str]:
    m = _NUMBER.match(raw.strip())
    if m is None:
        raise _fail(where, key, raw, f"expected a number with an optional unit, e.g. {example}")
    return float(m.group(1)), m.group(2).lower()


# One spec or table value → (NetemConfig field, value); checks the unit and the range.
def _scaled(key: str, value: Any, where: str, example: str, units: dict, bad_unit: str) -> float:
    """A number, or a string of a number and one of ``units`` (its scale), e.g. ``example``."""
    if isinstance(value, str):
        x, unit = _number_unit(value, where, key, example)
        if unit not in units:
            raise _fail(where, key, value, bad_unit)
        return x * units[unit]
    if _is_number(value):
        return float(value)
    raise _fail(where, key, value, f"expected {_EXPECTED[key]}, e.g. {example}")


_EXPECTED = {
    "delay": "a time",
    "jitter": "a time",
    "burst": "a mean burst length",
    "rate": "a rate",
}


def _time(key: str, value: Any, where: str) -> float:
    return _scaled(key, value, where, "50ms", _TIME_UNITS, "unknown time unit; use us, ms or s")


def _probability(key: str, value: Any, where: str) -> float:
    if isinstance(value, str):
        x, unit = _number_unit(value, where, key, "5%")
        if unit not in ("", "%"):
            raise _fail(where, key, value, "unknown unit; use 5% or 0.05")
        if unit == "%":
            return x / 100.0
        if x > 1:
            raise _fail(where, key, value, "ambiguous probability; use 5% or 0.05")
        return x
    if _is_number(value):
        if value > 1:
            raise _fail(where, key, value, "ambiguous probability; use '5%' or 0.05")
        return float(value)
    raise _fail(where, key, value, "expected a probability, e.g. 5% or 0.05")


def _burst(key: str, value: Any, where: str) -> float | None:
    if value is None:
        return None
    bad = "expected a bare number of messages, e.g. 4"
    return _scaled(key, value, where, "4", {"": 1.0}, bad)


def _rate(key: str, value: Any, where: str) -> float | None:
    if value is None:
        return None
    bad = "unknown rate unit; use bit, kbit, mbit, gbit or bps, kbps, mbps"
    return _scaled(key, value, where, "1mbit", _RATE_UNITS, bad)


def _integer(key: str, value: Any, where: str) -> int | None:
    if value is None and key == "seed":
        return None
    if isinstance(value, str):
        if not _INTEGER.match(value.strip()):
            raise _fail(where, key, value, "expected an integer")
        return int(value.strip())
    if isinstance(value, int):
        return value
    raise _fail(where, key, value, "expected an integer")


def _dist(key: str, value: Any, where: str) -> str:
    if not isinstance(value, str):
        raise _fail(where, key, value, "expected one of " + ", ".join(DISTS))
    return value.strip().lower()


# The converter of each key's value, and the NetemConfig field it fills.
_CONVERTERS = {
    "delay": (_time, "delay_ms"),
    "jitter": (_time, "jitter_ms"),
    "loss": (_probability, "loss"),
    "dup": (_probability, "dup"),
    "reorder": (_probability, "reorder"),
    "burst": (_burst, "burst"),
    "rate": (_rate, "rate_bps"),
    "limit": (_integer, "limit"),
    "seed": (_integer, "seed"),
    "dist": (_dist, "dist"),
}


def _convert(key: str, value: Any, where: str) -> tuple[str, Any]:
    """The NetemConfig field named by ``key`` and its value, converted and range-checked."""
    if isinstance(value, bool):
        raise _fail(where, key, value, "expected a number or a string")
    if key not in _CONVERTERS:  # pragma: no cover - callers check the key first
        raise _fail(where, key, value, "unknown key")
    convert, name = _CONVERTERS[key]
    out = convert(key, value, where)
    if out is None:  # burst, rate and seed may be left unset
        return name, None
    problem = _field_problem(name, out)
    if problem is not None:
        raise _fail(where, key, value, problem)
    return name, out


# Build a NetemConfig from converted fields, naming `where` in cross-field errors.
def _build(values: dict[str, Any], where: str) -> NetemConfig:
    try:
        return NetemConfig(**values)
    except NetemError as exc:
        raise NetemError(f"{where}.{exc}") from None


def parse_spec(text: str, where: str = "netem") -> NetemConfig:
    """``"delay=50ms,jitter=10ms,loss=5%"`` → NetemConfig; ``""``, ``none``, ``off`` → NULL."""
    if not isinstance(text, str):
        raise NetemError(f"{where}: expected a spec string, got {text!r}")
    if text.strip().lower() in NULL_WORDS:
        return NULL
    given: dict[str, str] = {}
    values: dict[str, Any] = {}
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue  # a stray or trailing comma
        if "=" not in item:
            raise NetemError(
                f"{where}: {item!r}: expected key=value, e.g. delay=50ms; keys: "
                + ", ".join(SPEC_KEYS)
            )
        key, raw = (s.strip() for s in item.split("=", 1))
        key = key.lower()
        if key not in SPEC_KEYS:
            raise NetemError(
                f"{where}.{key}: unknown key (in {item!r}); valid keys: " + ", ".join(SPEC_KEYS)
            )
        if key in given:
            raise NetemError(f"{where}.{key}: given twice, {given[key]!r} and {raw!r}")
        given[key] = raw
        name, value = _convert(key, raw, where)
        values[name] = value
    return _build(values, where)


def from_table(table: dict, where: str = "netem") -> NetemConfig:
    """The spec's keys from a TOML table: numbers (delay/jitter in ms, rate in bit/s, loss etc. as
    fractions) or the spec's strings; also the field names ``delay_ms``, ``jitter_ms``, ``rate_bps``
    (so ``from_table(cfg.to_dict()) == cfg``)."""
    if not isinstance(table, dict):
        raise NetemError(f"{where}: expected a table, got {table!r}")
    values: dict[str, Any] = {}
    seen: dict[str, str] = {}
    for key, value in table.items():
        canon = TABLE_ALIASES.get(key, key)
        if canon not in SPEC_KEYS:
            valid = ", ".join(sorted(set(SPEC_KEYS) | set(TABLE_ALIASES)))
            raise NetemError(f"{where}.{key}: unknown key; valid keys of {where}: {valid}")
        if canon in seen:
            raise NetemError(f"{where}.{key}: the same setting as {where}.{seen[canon]}")
        seen[canon] = key
        if key in TABLE_ALIASES and value is not None and not _is_number(value):
            raise _fail(where, key, value, "expected a number")
        name, out = _convert(canon, value, where)
        values[name] = out
    return _build(values, where)
