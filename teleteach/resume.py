"""Which skill a student starts from: ``--skill FILE``, or with ``--resume`` the newest skill of
its ``--skills`` library (a student restarted after a crash takes over where it was)."""

from __future__ import annotations

from pathlib import Path

from common.errors import ConfigError
from common.scenario import load_scenario, scenario_namer
from student_station.learner.skill import Skill
from student_station.skill_file import SkillLibrary, load_skill

SKILL_SUFFIX = ".msgpack"


def last_saved(folder: Path) -> Path | None:
    """The skill file of ``folder`` written last (modification time, then name), or None."""
    files = [p for p in folder.glob(f"*{SKILL_SUFFIX}") if p.is_file()]
    if not files:
        return None
    return max(files, key=lambda p: (p.stat().st_mtime_ns, p.name))


def student_skills(
    skill: Path | None, skills: Path | None, scenario: Path | None, resume: bool, say=print
) -> tuple[Skill | None, SkillLibrary | None]:
    """The skill to start from (None: learn from scratch) and the library to save into."""
    if resume and skill is not None:
        raise ConfigError("--resume starts from the --skills folder's last skill: drop --skill")
    if resume and skills is None:
        raise ConfigError("--resume needs --skills DIR (the library to resume from)")
    if resume:
        path = last_saved(skills) if skills.is_dir() else None
        if path is None:
            say(f"student: no saved skill in {skills}: learning from scratch")
        else:
            say(f"student: resuming from {path}")
            skill = path
    start = load_skill(skill)[0] if skill is not None else None
    library = None
    if skills is not None:
        scn = load_scenario(scenario) if scenario is not None else None
        library = SkillLibrary(skills, scenario_namer(scn) if scn is not None else None)
    return start, library
