"""PNG plots of one rolling run (P2 §IV, the dough): P2's Figs. 6-10 and a thickness summary.

Read from a run's directory: ``results.json`` (its ``rolling.phases``) and the student's trace
``student_trace.npz``. Each figure plots one or two named phases against the time from the
phase's start, with the ROLL stage shaded; forces are the Kalman-filtered ones, as the tool
applies them (pressing down is f_z < 0). A figure whose phase is not in the run is not written:
a :class:`MissingPhaseWarning` names the phase and the phases the run has.

Headless, like ``teleteach/plots.py``: :class:`matplotlib.figure.Figure` on an Agg canvas.
"""

from __future__ import annotations

import json
import textwrap
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from teleteach.plots import DPI

ROLL = 3  # the student controller's ROLL stage (rolling.Stage)
STUCK_FY_N = 6.0  # P2 Fig. 8: "larger than 6N ... the roller is stuck"
NORMAL_FY_N = 3.0  # P2 Fig. 8: "normally, the force should be within 3N"
CORRECTED_FY_N = 1.0  # P2 Fig. 9: "less than 1 N" once corrected
SUCCESS_FY_N = 2.0  # P2 Fig. 10: "less than 2N, which means that the task is successful"
AXES = "xyz"
COLOURS = ("tab:red", "tab:green", "tab:blue")
# a figure's margins around its axes, in inches: "top" is added below the title's lines
MARGINS_IN = {"left": 0.85, "right": 0.25, "top": 0.0, "bottom": 0.55, "hgap": 0.2, "wgap": 0.9}


class MissingPhaseWarning(UserWarning):
    """A figure's phase is not in the run: the figure is not written."""


@dataclass(frozen=True)
class Phase:
    """One phase of a run: its figures from results.json and its rows of the student's trace,
    ``t`` the time from the phase's first row in s."""

    name: str
    figures: dict
    t: np.ndarray
    rows: dict[str, np.ndarray]

    def roll_spans(self) -> list[tuple[float, float]]:
        """The (start, end) times of the ROLL stage's unbroken runs, in s."""
        roll = np.concatenate(([0], (self.rows["stage"] == ROLL).astype(int), [0]))
        edges = np.flatnonzero(np.diff(roll))
        return [(self.t[a], self.t[b - 1]) for a, b in zip(edges[::2], edges[1::2], strict=True)]

    def stroke_starts(self) -> np.ndarray:
        """The times the skill's stroke number steps up while rolling, in s."""
        roll = self.rows["stage"] == ROLL
        stroke = self.rows["stroke"]
        step = np.flatnonzero(roll[1:] & roll[:-1] & (stroke[1:] > stroke[:-1])) + 1
        return self.t[step]

    def since_start(self, t_abs_s: float | None) -> float | None:
        """A time of the run's clock as time from the phase's start."""
        return None if t_abs_s is None else t_abs_s - float(self.rows["t"][0])


@dataclass(frozen=True)
class Run:
    """A rolling run's results and the student's trace."""

    results: dict
    trace: dict[str, np.ndarray]

    @property
    def names(self) -> list[str]:
        return [p["name"] for p in self.results["rolling"]["phases"]]

    def phase(self, name: str, figure: str) -> Phase | None:
        """The named phase, or None with a :class:`MissingPhaseWarning` naming ``figure``."""
        names = self.names
        rows = self.trace["phase"] == names.index(name) if name in names else None
        if rows is None or not rows.any():
            why = "not in the run" if rows is None else "has no rows in the student's trace"
            warnings.warn(
                f"phase {name!r} {why} (the run's phases: {', '.join(names) or 'none'}); "
                f"{figure} not written",
                MissingPhaseWarning,
                stacklevel=3,
            )
            return None
        sel = {k: v[rows] for k, v in self.trace.items()}
        figures = self.results["rolling"]["phases"][names.index(name)]
        return Phase(name, figures, sel["t"] - sel["t"][0], sel)


def load_run(run_dir: Path) -> Run:
    """``results.json`` and ``student_trace.npz`` of a rolling run's directory."""
    results = json.loads((Path(run_dir) / "results.json").read_text())
    if "rolling" not in results:
        raise ValueError(f"{run_dir}/results.json has no 'rolling' section: not a rolling run")
    with np.load(Path(run_dir) / "student_trace.npz") as npz:
        trace = {k: npz[k] for k in npz.files}
    return Run(results, trace)


# -- drawing helpers ----------------------------------------------------------------------------
def _new(rows: int, cols: int = 1, height_in: float = 2.3) -> tuple[Figure, np.ndarray]:
    """A figure of rows × cols axes sharing x by column; its height is the axes' rows (the
    title's and the x labels' margins are added by :func:`_save`)."""
    fig = Figure(figsize=(7.5 * cols, height_in * rows))
    FigureCanvasAgg(fig)
    return fig, np.atleast_2d(fig.subplots(rows, cols, sharex="col", squeeze=False))


def _shade(ax: Axes, ph: Phase, label: bool = False) -> None:
    for i, (a, b) in enumerate(ph.roll_spans()):
        tag = "rolling (ROLL stage)" if label and i == 0 else None
        ax.axvspan(a, b, color="0.85", alpha=0.5, linewidth=0, zorder=0, label=tag)
    for i, t in enumerate(ph.stroke_starts()):
        tag = "next stroke" if label and i == 0 else None
        ax.axvline(t, color="0.5", linestyle=":", linewidth=0.9, zorder=0, label=tag)


def _levels(ax: Axes, levels: tuple[tuple[float, str, str], ...]) -> None:
    """Dashed lines at ±level for each (level in N, label, colour)."""
    for level, label, colour in levels:
        for sign in (1.0, -1.0):
            ax.axhline(sign * level, color=colour, linestyle="--", linewidth=1.0,
                       label=label if sign > 0 else None)  # fmt: skip


def _finish(ax: Axes, ylabel: str) -> None:
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8, framealpha=0.85)


def _save(fig: Figure, title: str, subtitle: str, path: Path, **margins_in: float) -> Path:
    """Title and subtitle (wrapped) on top, fixed margins in inches (``MARGINS_IN``, any of them
    overridden by ``margins_in``), the figure grown by them; written as PNG. Fixed margins
    rather than a layout engine: that would draw each figure twice."""
    m = {**MARGINS_IN, **margins_in}
    w, h = fig.get_size_inches()
    chars = round(11 * w)  # of the subtitle a line at 11 pt
    lines = [
        title,
        *(part for line in subtitle.splitlines() for part in textwrap.wrap(line, chars)),
    ]
    top = 0.15 + 0.21 * len(lines) + m["top"]
    total = h + top + m["bottom"]
    fig.set_size_inches(w, total)
    rows, cols = fig.axes[0].get_subplotspec().get_gridspec().get_geometry()
    axes_h = (h - m["hgap"] * (rows - 1)) / rows
    axes_w = (w - m["left"] - m["right"] - m["wgap"] * (cols - 1)) / cols
    fig.subplots_adjust(
        left=m["left"] / w, right=1.0 - m["right"] / w, bottom=m["bottom"] / total,
        top=1.0 - top / total, hspace=m["hgap"] / axes_h, wspace=m["wgap"] / axes_w,
    )  # fmt: skip
    fig.suptitle("\n".join(lines), fontsize=11, y=1.0 - 0.08 / total, va="top")
    fig.savefig(path, dpi=DPI)
    return path


def _outcome(ph: Phase) -> str:
    """One line of the phase's figures: dough, f_y max, f_z mean, stuck, thinning."""
    f = ph.figures
    dough = f.get("dough", {})
    stuck = f"stuck at {ph.since_start(f['t_stuck_s']):.1f} s" if f.get("stuck") else "not stuck"
    return (
        f"{ph.name}: dough {dough.get('name', '?')} (σ_y {dough.get('yield_pa', float('nan')):.0f}"
        f" Pa), max |f_y| {f['fy_max_n']:.2f} N, mean f_z {f['fz_mean_n']:.2f} N, {stuck}, "
        f"rolled zone {100 * f['thinning']:.0f} % thinner"
    )


def _contact(axes: np.ndarray, ph: Phase, levels: tuple, y_ref: Phase | None = None) -> None:
    """Three stacked panels: the pin's y, f_y with the ±levels, f_z with its reference f_d."""
    ay, afy, afz = axes
    _shade(ay, ph, label=True)
    ay.plot(ph.t, ph.rows["x"][:, 1], color=COLOURS[1], label="y (pin)")
    if y_ref is not None:
        ay.plot(y_ref.t, y_ref.rows["x"][:, 1], color="0.4", linestyle=":",
                label=f"y in {y_ref.name} (the demonstration)")  # fmt: skip
    _finish(ay, "y (m)")
    _shade(afy, ph)
    afy.plot(ph.t, ph.rows["f_kf"][:, 1], color=COLOURS[1], label="f_y (filtered)")
    _levels(afy, levels)
    _finish(afy, "f_y (N)")
    _shade(afz, ph)
    afz.plot(ph.t, ph.rows["f_kf"][:, 2], color=COLOURS[2], label="f_z (filtered)")
    roll = ph.rows["stage"] == ROLL
    afz.plot(ph.t, np.where(roll, ph.rows["f_d"], np.nan), color="black", linestyle="--",
             linewidth=1.0, label="f_d (force reference, while rolling)")  # fmt: skip
    _finish(afz, "f_z (N, pressing < 0)")
    t_stuck = ph.since_start(ph.figures.get("t_stuck_s"))
    if t_stuck is not None:
        for ax in axes:
            ax.axvline(t_stuck, color="tab:red", linewidth=1.2, alpha=0.7)
        afy.annotate("stuck", (t_stuck, STUCK_FY_N), xytext=(4, 4), textcoords="offset points",
                     color="tab:red", fontsize=9)  # fmt: skip


# -- the figures --------------------------------------------------------------------------------
def fig6_motion(run: Run, path: Path) -> Path | None:
    """P2 Fig. 6: x, y, z of the student's pin while the operator demonstrates the stroke."""
    ph = run.phase("demo-motion", path.name)
    if ph is None:
        return None
    fig, axes = _new(3)
    for i, ax in enumerate(axes[:, 0]):
        _shade(ax, ph, label=i == 0)
        ax.plot(ph.t, ph.rows["x"][:, i], color=COLOURS[i], label=f"{AXES[i]} (pin)")
        if i < 2:  # z is force-controlled: its position reference is not followed
            ax.plot(ph.t, ph.rows["x_d"][:, i], color="black", linestyle="--", linewidth=0.9,
                    label=f"{AXES[i]}_d (teleoperation reference)")  # fmt: skip
        _finish(ax, f"{AXES[i]} (m)")
    axes[-1, 0].set_xlabel("time from the start of demo-motion (s)")
    title = "Fig. 6 (P2): the pin's x, y, z while the operator demonstrates the rolling stroke"
    return _save(fig, title, _outcome(ph), path)


def fig7_force(run: Run, path: Path) -> Path | None:
    """P2 Fig. 7: f_x, f_y, f_z in the force demonstration and the skill reproduced."""
    phases = [run.phase(n, path.name) for n in ("demo-force", "reproduce-medium")]
    if any(ph is None for ph in phases):
        return None
    fig, axes = _new(3, 2)
    heads = ("the operator presses (force demonstration)", "the learned skill alone")
    for col, (ph, head) in enumerate(zip(phases, heads, strict=True)):
        for i in range(3):
            ax = axes[i, col]
            _shade(ax, ph, label=i == 0)
            ax.plot(ph.t, ph.rows["f_kf"][:, i], color=COLOURS[i], label=f"f_{AXES[i]} (filtered)")
            _finish(ax, f"f_{AXES[i]} (N)")
        axes[0, col].set_title(f"{ph.name}: {head}", fontsize=10)
        axes[-1, col].set_xlabel(f"time from the start of {ph.name} (s)")
    for i in range(3):
        axes[i, 1].sharey(axes[i, 0])
    title = "Fig. 7 (P2): contact forces on the medium dough, demonstrated and reproduced"
    subtitle = f"{_outcome(phases[0])}\n{_outcome(phases[1])}"
    return _save(fig, title, subtitle, path, top=0.3)


def _contact_figure(
    run: Run,
    path: Path,
    name: str,
    levels: tuple,
    title: str,
    flag: tuple[str, str, str],
    y_ref: str | None = None,
) -> Path | None:
    """One phase's y, f_y and f_z with ``levels`` (P2 Fig. 8 and 10), titled ``title`` with the
    verdict ``flag`` = (figure key, word if true, word if false); None without the phase."""
    ph = run.phase(name, path.name)
    if ph is None:
        return None
    ref = run.phase(y_ref, path.name) if y_ref in run.names else None
    fig, axes = _new(3)
    _contact(axes[:, 0], ph, levels, y_ref=ref)
    axes[-1, 0].set_xlabel(f"time from the start of {ph.name} (s)")
    key, yes, no = flag
    return _save(fig, f"{title}: {yes if ph.figures.get(key) else no}", _outcome(ph), path)


def fig8_soft(run: Run, path: Path) -> Path | None:
    """P2 Fig. 8: the demonstrated skill on a soft dough: y, f_y and f_z, the pin stuck."""
    levels = ((STUCK_FY_N, "±6 N: stuck", "tab:red"), (NORMAL_FY_N, "±3 N: normal", "tab:orange"))
    title = "Fig. 8 (P2): the demonstrated skill on a soft dough"
    return _contact_figure(run, path, "fail-soft", levels, title, ("stuck", "stuck", "not stuck"))


def fig9_correction(run: Run, path: Path) -> Path | None:
    """P2 Fig. 9: the operator corrects the force on a soft dough: y, f_y, f_z, δy, Δ̂, γ."""
    ph = run.phase("correct-soft", path.name)
    if ph is None:
        return None
    fig, axes = _new(4)
    levels = ((STUCK_FY_N, "±6 N: stuck", "tab:red"), (CORRECTED_FY_N, "±1 N", "tab:purple"))
    _contact(axes[:3, 0], ph, levels)
    ax = axes[3, 0]
    _shade(ax, ph)
    ax.plot(
        ph.t, ph.rows["delta_n"], color="tab:orange", label="δy (operator's correction, P2 (21))"
    )
    ax.plot(ph.t, ph.rows["h_n"], color="tab:purple", label="Δ̂ (the correction H learns, by LWPR)")
    ax.set_ylabel("f_z term (N, > 0 lightens)")
    ax.grid(True, alpha=0.3)
    gamma = ax.twinx()
    gamma.fill_between(ph.t, 0.0, ph.rows["gamma"], step="post", color="tab:cyan", alpha=0.2,
                       label="γ (1: operator in the loop)")  # fmt: skip
    gamma.set_ylim(-0.05, 3.0)
    gamma.set_yticks([0, 1])
    gamma.set_ylabel("γ")
    handles = [h for a in (ax, gamma) for h in a.get_legend_handles_labels()[0]]
    gamma.legend(handles=handles, loc="center right", fontsize=8, framealpha=0.85)
    ax.set_xlabel(f"time from the start of {ph.name} (s)")
    per_stroke = ", ".join(f"{v:.2f}" for v in ph.figures.get("fy_max_per_stroke_n", []))
    title = "Fig. 9 (P2): the operator lowers the pressing force on a soft dough; H learns it"
    subtitle = f"{_outcome(ph)}\nmax |f_y| per stroke: {per_stroke} N"
    return _save(fig, title, subtitle, path, right=0.6)


def fig10_replay(run: Run, path: Path) -> Path | None:
    """P2 Fig. 10: the corrected skill alone on a new soft dough: y, f_y, f_z."""
    levels = ((SUCCESS_FY_N, "±2 N: success", "tab:green"),)
    title = "Fig. 10 (P2): the corrected skill alone on a new soft dough"
    flag = ("success", "success", "no success")
    return _contact_figure(run, path, "replay-soft", levels, title, flag, y_ref="demo-force")


def thickness_summary(run: Run, path: Path) -> Path | None:
    """Each phase's rolled-zone thickness start → end and its max |f_y| per stroke."""
    phases = run.results["rolling"]["phases"]
    if not phases:
        warnings.warn(f"the run has no phases; {path.name} not written", MissingPhaseWarning,
                      stacklevel=2)  # fmt: skip
        return None
    fig = Figure(figsize=(14, 3.8))
    FigureCanvasAgg(fig)
    a_th, a_fy = fig.subplots(1, 2)
    at = np.arange(len(phases))
    start = [1e3 * p["thickness_start_m"] for p in phases]
    end = [1e3 * p["thickness_end_m"] for p in phases]
    a_th.bar(at - 0.2, start, 0.4, color="0.7", label="at the phase's start")
    a_th.bar(at + 0.2, end, 0.4, color="tab:brown", label="at the phase's end")
    for x, p in zip(at, phases, strict=True):
        a_th.annotate(f"−{100 * p['thinning']:.0f} %", (x + 0.2, 1e3 * p["thickness_end_m"]),
                      ha="center", va="bottom", fontsize=8)  # fmt: skip
    a_th.set_xticks(at, [p["name"] for p in phases], rotation=30, ha="right")
    a_th.set_title("Rolled zone's mean thickness", fontsize=10)
    _finish(a_th, "thickness (mm)")
    for x, p in enumerate(phases):
        fy = p.get("fy_max_per_stroke_n", [])
        a_fy.plot(np.arange(1, len(fy) + 1), fy, marker="o", color=f"C{x}", label=p["name"])
    _levels(a_fy, ((STUCK_FY_N, "6 N: stuck", "tab:red"), (SUCCESS_FY_N, "2 N: success", "0.4")))
    a_fy.set_ylim(bottom=0.0)
    a_fy.set_xlabel("stroke")
    a_fy.xaxis.get_major_locator().set_params(integer=True)
    a_fy.set_title("Max |f_y| (rolling resistance) per stroke", fontsize=10)
    _finish(a_fy, "max |f_y| (N)")
    title = "The dough's thickness and the rolling resistance, phase by phase"
    r = run.results
    subtitle = f"run: {r.get('scenario', '?')}, seed {r.get('seed', '?')}; a fresh dough each phase"
    return _save(fig, title, subtitle, path, top=0.3, bottom=1.1)


FIGURES: dict[str, Callable[[Run, Path], Path | None]] = {
    "p2_fig6_motion.png": fig6_motion,
    "p2_fig7_force.png": fig7_force,
    "p2_fig8_soft.png": fig8_soft,
    "p2_fig9_correction.png": fig9_correction,
    "p2_fig10_replay.png": fig10_replay,
    "p2_thickness.png": thickness_summary,
}


def plot_rolling(run_dir: Path, out_dir: Path) -> list[Path]:
    """P2's Figs. 6-10 and the thickness summary of the run in ``run_dir``, as PNGs in
    ``out_dir``; returns the files written. A figure whose phase is missing is skipped with a
    :class:`MissingPhaseWarning` naming the phase."""
    run = load_run(Path(run_dir))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [draw(run, out_dir / name) for name, draw in FIGURES.items()]
    return [p for p in written if p is not None]
