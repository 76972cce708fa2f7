"""Skill files: a learned :class:`~student_station.learner.Skill` in msgpack, versioned.

Floats are stored as float64, so a loaded skill reproduces the saved one's reference bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from pathlib import Path

import msgpack
import numpy as np

from common.errors import TeleteachError
from student_station.learner.config import DMPConfig
from student_station.learner.skill import Skill

SCHEMA = "teleteach.skill"
VERSION = 1


class SkillFileError(TeleteachError):
    """A skill file cannot be read (names the file and what is wrong)."""


def skill_to_dict(skill: Skill, meta: dict | None = None) -> dict:
    return {
        "schema": SCHEMA,
        "v": VERSION,
        "omega": float(skill.omega),
        "anchor": skill.anchor.tolist(),
        "w_motion": skill.w_motion.tolist(),
        "w_force": skill.w_force.tolist(),
        "phase": float(skill.phase),
        "x0": skill.x0.tolist(),
        "xd0": skill.xd0.tolist(),
        "dmp": dataclasses.asdict(skill.dmp),
        "meta": dict(meta or {}),
    }


def save_skill(path: str | Path, skill: Skill, meta: dict | None = None) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(msgpack.packb(skill_to_dict(skill, meta), use_bin_type=True))
    return path


def array_field(d: dict, key: str, shape: tuple, where: str) -> np.ndarray:
    try:
        value = np.array(d[key], dtype=float)
    except KeyError:
        raise SkillFileError(f"{where}: missing field {key!r}") from None
    except (TypeError, ValueError):
        raise SkillFileError(f"{where}: field {key!r} is not an array of numbers") from None
    if value.shape != shape:
        raise SkillFileError(f"{where}: field {key!r} must have shape {shape}, got {value.shape}")
    if not np.all(np.isfinite(value)):
        raise SkillFileError(f"{where}: field {key!r} has non-finite values")
    return value


def _number(d: dict, key: str, where: str) -> float:
    value = d.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SkillFileError(f"{where}: field {key!r} must be a finite number, got {value!r}")
    return float(value)


def skill_from_dict(d: dict, where: str = "skill") -> tuple[Skill, dict]:
    if not isinstance(d, dict) or d.get("schema") != SCHEMA:
        raise SkillFileError(f"{where}: not a teleteach skill file (schema {SCHEMA!r} expected)")
    if d.get("v") != VERSION:
        raise SkillFileError(
            f"{where}: skill file version {d.get('v')!r}, this build reads {VERSION}"
        )
    dmp_raw = d.get("dmp")
    if not isinstance(dmp_raw, dict):
        raise SkillFileError(f"{where}: missing DMP parameters ('dmp')")
    try:
        dmp = DMPConfig(**dmp_raw)
    except (TypeError, ValueError) as exc:
        raise SkillFileError(f"{where}: bad DMP parameters: {exc}") from None
    n = dmp.n_basis
    try:
        skill = Skill(
            omega=_number(d, "omega", where),
            anchor=array_field(d, "anchor", (3,), where),
            w_motion=array_field(d, "w_motion", (3, n), where),
            w_force=array_field(d, "w_force", (3, n), where),
            phase=_number(d, "phase", where),
            x0=array_field(d, "x0", (3,), where),
            xd0=array_field(d, "xd0", (3,), where),
            dmp=dmp,
        )
    except ValueError as exc:
        raise SkillFileError(f"{where}: {exc}") from None
    meta = d.get("meta", {})
    return skill, meta if isinstance(meta, dict) else {}


def read_payload(path: str | Path):
    """The msgpack object of a skill file (any schema), or a SkillFileError naming the file."""
    path = Path(path)
    try:
        return msgpack.unpackb(path.read_bytes(), raw=False, strict_map_key=True)
    except FileNotFoundError:
        raise SkillFileError(f"{path}: no such file") from None
    except Exception as exc:  # msgpack raises several unrelated types on garbage
        raise SkillFileError(f"{path}: not a msgpack skill file ({type(exc).__name__})") from None


def load_skill(path: str | Path) -> tuple[Skill, dict]:
    return skill_from_dict(read_payload(path), str(path))


class SkillLibrary:
    """A folder of learned skills: one file per skill the student reached autonomy with, named
    by the scenario skill being demonstrated then and the time, e.g. ``S2-t062.4s.msgpack``.

    ``name_at(t)`` names the skill demonstrated at ``t`` s after the teacher appeared (None: the
    scenario is not known here, the file is called ``skill-…``). Files are written on a
    background thread, so a real-time loop never waits for the disk.
    """

    def __init__(self, folder: str | Path, name_at=None) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.name_at = name_at
        self.paths: list[Path] = []
        self._pending: list[threading.Thread] = []

    def path_for(self, t: float) -> Path:
        name = (self.name_at(t) if self.name_at is not None else None) or "skill"
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in name)
        path = self.folder / f"{safe}-t{t:05.1f}s.msgpack"
        k = 1
        while path in self.paths or path.exists():
            path = self.folder / f"{safe}-t{t:05.1f}s-{k}.msgpack"
            k += 1
        return path

    def save(self, skill: Skill, t: float) -> Path:
        path = self.path_for(t)
        self.paths.append(path)
        meta = {"t_s": float(t), "name": path.stem.split("-t")[0]}
        thread = threading.Thread(target=save_skill, args=(path, skill, meta), daemon=True)
        thread.start()
        self._pending.append(thread)
        return path

    def flush(self) -> list[Path]:
        """Wait for every pending write; the paths written so far."""
        for thread in self._pending:
            thread.join()
        self._pending.clear()
        return list(self.paths)
