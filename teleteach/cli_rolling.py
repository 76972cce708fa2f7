"""The rolling commands of ``teleteach`` (P2's dough): ``roll-eval``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from common.errors import TeleteachError
from teleteach.cli_helpers import _fail


def roll_eval(
    skill: Annotated[
        list[Path], typer.Option("--skill", help="Compliant skill file (repeat for more).")
    ],
    yield_pa: Annotated[
        list[float], typer.Option("--yield-pa", help="Dough yield stress σ_y, Pa (repeat).")
    ],
    out: Annotated[Path, typer.Option(help="Folder for results.json.")] = Path("runs/roll-eval"),
    scenario: Annotated[
        Path | None, typer.Option(help="Rolling scenario: stroke, pin, criteria, doughs.")
    ] = None,
    dough: Annotated[
        str | None, typer.Option(help="The scenario's dough to vary (default: its first).")
    ] = None,
    seed: Annotated[int, typer.Option(help="Sensor-noise seed.")] = 0,
) -> None:
    """Play library skills on doughs of the given yield stresses, in process (no teacher)."""
    from common.rolling_scenario import load_rolling_scenario
    from common.scenario import bundled_scenario
    from student_station.rolling.skill_file import load_compliant
    from teleteach.rolling_eval import roll_eval as run_eval
    from teleteach.rolling_eval import write_results

    try:
        scn = load_rolling_scenario(scenario or bundled_scenario("dough.toml"))
        skills = [(str(p), load_compliant(p)[0]) for p in skill]
        evals = run_eval(scn, skills, list(yield_pa), dough, seed)
    except TeleteachError as exc:
        raise _fail(exc) from None
    path = write_results(out, scn, evals)
    con = Console()
    for e in evals:
        verdict = "success" if e["success"] else ("stuck" if e["stuck"] else "not finished")
        if not e["stuck"] and e["finished"] and not e["success"]:
            verdict = "f_y too high"
        con.print(
            f"{Path(e['skill']).name}  σ_y {e['yield_pa']:7.0f} Pa  "
            f"f_y max {e['fy_max_n']:5.2f} N  f_z {e['fz_mean_n']:6.2f} N  "
            f"thinner {100 * e['thinning']:4.1f}%  {verdict}",
            soft_wrap=True,
        )
    con.print(f"results: {path}")
