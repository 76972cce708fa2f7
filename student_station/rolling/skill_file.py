"""Compliant skill files: a :class:`~student_station.rolling.skill.CompliantSkill` in msgpack.

Schema ``teleteach.compliant_skill`` v1. Floats are stored as float64 (the LWPR state too), so
a loaded skill plays the saved one's reference bit for bit. Errors name the file and the field.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import msgpack

from student_station.correction import LWPR1D
from student_station.dmp import DMPConfig
from student_station.rolling.skill import CompliantSkill
from student_station.skill_file import SkillFileError, array_field, read_payload

SCHEMA = "teleteach.compliant_skill"
VERSION = 1


def compliant_to_dict(skill: CompliantSkill, meta: dict | None = None) -> dict:
    return {
        "schema": SCHEMA,
        "v": VERSION,
        "weights": skill.weights.tolist(),
        "tau_s": float(skill.tau_s),
        "start": skill.start.tolist(),
        "end": skill.end.tolist(),
        "strokes": int(skill.strokes),
        "dmp": dataclasses.asdict(skill.dmp),
        "correction": skill.correction,
        "h_baked": bool(skill.h_baked),
        "meta": dict(meta or {}),
    }


def save_compliant(path: str | Path, skill: CompliantSkill, meta: dict | None = None) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(msgpack.packb(compliant_to_dict(skill, meta), use_bin_type=True))
    return path


def compliant_from_dict(d: dict, where: str = "skill") -> tuple[CompliantSkill, dict]:
    if not isinstance(d, dict) or d.get("schema") != SCHEMA:
        raise SkillFileError(f"{where}: not a compliant skill file (schema {SCHEMA!r} expected)")
    if d.get("v") != VERSION:
        raise SkillFileError(f"{where}: field 'v': version {d.get('v')!r}, this build reads 1")
    try:
        dmp = DMPConfig(**d.get("dmp", {}))
    except (TypeError, ValueError) as exc:
        raise SkillFileError(f"{where}: field 'dmp': {exc}") from None
    tau = d.get("tau_s")
    if isinstance(tau, bool) or not isinstance(tau, int | float) or not 0.05 <= tau <= 60.0:
        raise SkillFileError(f"{where}: field 'tau_s' must be in [0.05, 60] s, got {tau!r}")
    k = d.get("strokes")
    if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= 1000:
        raise SkillFileError(f"{where}: field 'strokes' must be an integer in [1, 1000], got {k!r}")
    correction = d.get("correction")
    if correction is not None:
        try:
            LWPR1D.from_state(correction)
        except (TypeError, ValueError, KeyError) as exc:
            raise SkillFileError(f"{where}: field 'correction': {exc}") from None
    if not isinstance(d.get("h_baked"), bool):
        raise SkillFileError(f"{where}: field 'h_baked' must be true or false")
    skill = CompliantSkill(
        weights=array_field(d, "weights", (3, dmp.n_basis), where),
        tau_s=float(tau),
        start=array_field(d, "start", (3,), where),
        end=array_field(d, "end", (3,), where),
        strokes=k,
        dmp=dmp,
        correction=correction,
        h_baked=d["h_baked"],
    )
    if skill.end[1] == skill.start[1]:
        raise SkillFileError(f"{where}: field 'end': the stroke does not move along y")
    meta = d.get("meta", {})
    return skill, meta if isinstance(meta, dict) else {}


def load_compliant(path: str | Path) -> tuple[CompliantSkill, dict]:
    return compliant_from_dict(read_payload(path), str(path))
