"""Impairment profiles: one :class:`~netem.spec.NetemConfig` per direction, from one spec (both
directions), ``"A | B"`` (teacher→student | student→teacher) or a ``.toml`` file.
Every error is a :class:`~netem.spec.NetemError` naming the field and the bad value.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from netem.spec import NetemConfig, NetemError, from_table, parse_spec


@dataclass(frozen=True)
class NetemProfile:
    """One impairment per direction."""

    to_student: NetemConfig  # teacher → student messages
    to_teacher: NetemConfig  # student → teacher messages
    label: str  # short human label: the canonical spec(s), "none" if nothing is impaired

    @property
    def is_null(self) -> bool:
        """True if neither direction is impaired."""
        return self.to_student.is_null and self.to_teacher.is_null

    def to_dict(self) -> dict:
        """JSON-friendly dict: label and both directions."""
        return {
            "label": self.label,
            "to_student": self.to_student.to_dict(),
            "to_teacher": self.to_teacher.to_dict(),
        }


# Canonical label of a pair of configs: one spec if both are equal, else "a | b".
def _label(to_student: NetemConfig, to_teacher: NetemConfig) -> str:
    a = "none" if to_student.is_null else to_student.to_spec()
    b = "none" if to_teacher.is_null else to_teacher.to_spec()
    return a if to_student == to_teacher or a == b == "none" else f"{a} | {b}"


# One direction of a TOML profile: a table, or a spec string.
def _direction(value: Any, where: str) -> NetemConfig:
    return parse_spec(value, where) if isinstance(value, str) else from_table(value, where)


def _profile_from_toml(path: Path) -> NetemProfile:
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except OSError as exc:
        raise NetemError(f"{path}: cannot read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise NetemError(f"{path}: not valid TOML: {exc}") from None
    label = data.pop("label", None)
    if label is not None and (not isinstance(label, str) or not label.strip()):
        raise NetemError(f"{path}: label: expected a non-empty string, got {label!r}")
    tables = {k: data.pop(k) for k in ("to_student", "to_teacher") if k in data}
    try:
        if tables and data:
            raise NetemError(
                f"{sorted(data)[0]}: a top-level key next to [to_student]/[to_teacher]; put the "
                "keys either at top level (both directions) or in the tables"
            )
        if tables:
            to_student, to_teacher = (
                _direction(tables.get(k, {}), k) for k in ("to_student", "to_teacher")
            )
        else:
            to_student = to_teacher = from_table(data, "netem")
    except NetemError as exc:
        raise NetemError(f"{path}: {exc}") from None
    return NetemProfile(to_student, to_teacher, label or _label(to_student, to_teacher))


def parse_profile(text: str) -> NetemProfile:
    """A profile from one spec (both directions), ``"teacher→student spec | student→teacher
    spec"``, or the path of a ``.toml`` file (flat keys, or tables ``[to_student]`` and/or
    ``[to_teacher]`` (or spec strings ``to_student = "delay=5ms"``), a missing one unimpaired, and
    an optional top-level ``label``)."""
    if not isinstance(text, str):
        raise NetemError(f"netem profile: expected a string, got {text!r}")
    stripped = text.strip()
    if stripped.lower().endswith(".toml"):
        path = Path(stripped).expanduser()
        if not path.is_file():
            raise NetemError(f"{path}: no such netem profile file")
        return _profile_from_toml(path)
    if "|" in stripped:
        parts = stripped.split("|")
        if len(parts) != 2:
            raise NetemError(
                f"netem profile {text!r}: expected at most one '|' (teacher→student | "
                f"student→teacher), got {len(parts) - 1}"
            )
        to_student = parse_spec(parts[0], "to_student")
        to_teacher = parse_spec(parts[1], "to_teacher")
    else:
        to_student = to_teacher = parse_spec(stripped)
    return NetemProfile(to_student, to_teacher, _label(to_student, to_teacher))
