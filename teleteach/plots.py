"""PNG plots of a ``teleteach experiment`` sweep (one row of ``summary.csv`` per run).

Headless: figures are built with the object-oriented :class:`matplotlib.figure.Figure` and
rendered by :class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`, so no pyplot, no global
backend and no display are involved.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

DPI = 150
_TDPA_STYLE = {  # tdpa value → (legend label, colour)
    True: ("TDPA on", "tab:blue"),
    False: ("TDPA off", "tab:orange"),
    None: ("TDPA unknown", "tab:gray"),
}


def normalise(value: object) -> object:
    """A CSV string or an in-memory value as None, bool, float or (other) str.

    ``""`` / ``"None"`` / NaN → None, ``"True"`` / ``"False"`` → bool, numeric strings → float;
    ints and floats → float; bools and other strings are kept.
    """
    if value is None or isinstance(value, bool):
        return value
    if isinstance(value, int | float):
        f = float(value)
        return None if math.isnan(f) else f
    if isinstance(value, str):
        s = value.strip()
        if s in ("", "None"):
            return None
        if s in ("True", "true"):
            return True
        if s in ("False", "false"):
            return False
        try:
            f = float(s)
        except ValueError:
            return s
        return None if math.isnan(f) else f
    return value


def _num(value: object) -> float | None:
    v = normalise(value)
    if isinstance(v, bool):
        return float(v)
    return v if isinstance(v, float) and math.isfinite(v) else None


def _flag(value: object) -> bool | None:
    v = normalise(value)
    if isinstance(v, bool) or v is None:
        return v
    if isinstance(v, float):
        return v != 0.0
    return None


@dataclass(frozen=True)
class _Run:
    delay_ms: float
    loss: float
    tdpa: bool | None
    diverged: bool
    metrics: dict[str, float | None]


def _run(row: dict) -> _Run:
    learned, skills = _num(row.get("skills_learned")), _num(row.get("skills"))
    motion = _num(row.get("mean_motion_rmse_m"))
    return _Run(
        delay_ms=_num(row.get("delay_ms")) or 0.0,
        loss=_num(row.get("loss")) or 0.0,
        tdpa=_flag(row.get("tdpa")),
        diverged=bool(_flag(row.get("diverged"))),
        metrics={
            "learned": learned / skills if learned is not None and skills else None,
            "cycles": _num(row.get("mean_cycles")),
            "motion_mm": None if motion is None else 1e3 * motion,
            "force_n": _num(row.get("mean_force_rmse_n")),
            "energy_j": _num(row.get("min_channel_energy_j")),
            "diverged": 1.0 if _flag(row.get("diverged")) else 0.0,
        },
    )


@dataclass(frozen=True)
class _Panel:
    key: str
    title: str
    ylabel: str


_PANELS = (
    _Panel("learned", "Skills learned", "fraction of skills"),
    _Panel("cycles", "Mean cycles to learn", "cycles"),
    _Panel("diverged", "Diverged runs", "fraction of runs"),
    _Panel("motion_mm", "Motion RMSE", "RMSE (mm)"),
    _Panel("force_n", "Force RMSE", "RMSE (N)"),
    _Panel("energy_j", "Min channel energy (< 0: generated)", "energy (J)"),
)


def _distinct(values: Iterable[float]) -> list[float]:
    out: list[float] = []
    for v in sorted(values):
        if not out or not math.isclose(v, out[-1], rel_tol=1e-9, abs_tol=1e-12):
            out.append(v)
    return out


def _close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def _wants_symlog(values: list[float]) -> bool:
    mags = [abs(v) for v in values if v != 0.0]
    return len(mags) >= 2 and max(mags) / min(mags) > 100.0


def _plot_panel(
    ax: Axes,
    panel: _Panel,
    runs: list[_Run],
    x_of: Callable[[_Run], float],
    xs: list[float],
    xlabel: str,
) -> None:
    span = (xs[-1] - xs[0]) or 1.0
    groups = [t for t in (True, False, None) if any(r.tdpa is t for r in runs)]
    dodge = {t: (i - (len(groups) - 1) / 2) * 0.012 * span for i, t in enumerate(groups)}
    values: list[float] = []
    for tdpa in groups:
        label, colour = _TDPA_STYLE[tdpa]
        mine = [r for r in runs if r.tdpa is tdpa]
        means = []
        for x in xs:
            at = [r.metrics[panel.key] for r in mine if _close(x_of(r), x)]
            at = [v for v in at if v is not None]
            means.append(float(np.mean(at)) if at else np.nan)
        pts = [(x_of(r) + dodge[tdpa], r.metrics[panel.key]) for r in mine]
        pts = [(x, v) for x, v in pts if v is not None]
        values += [v for _, v in pts]
        if pts:
            px, py = zip(*pts, strict=True)
            ax.scatter(px, py, s=24, color=colour, alpha=0.35, linewidths=0, zorder=2)
        ax.plot(
            np.asarray(xs) + dodge[tdpa],
            means,
            marker="o",
            color=colour,
            label=label,
            zorder=3,
        )
        if panel.key != "diverged":  # diverged runs flagged along the top of the panel
            bad = [x_of(r) + dodge[tdpa] for r in mine if r.diverged]
            if bad:
                ax.scatter(
                    bad,
                    [0.96] * len(bad),
                    marker="x",
                    s=40,
                    color=colour,
                    transform=ax.get_xaxis_transform(),
                    clip_on=False,
                    zorder=4,
                )
    _style_panel(ax, panel, values, xs, xlabel)


def _style_panel(ax: Axes, panel: _Panel, values: list[float], xs: list[float], xlabel: str):
    """The panel's axes: limits for fractions, a symlog scale for energies of many decades."""
    if panel.key in ("learned", "diverged"):
        ax.set_ylim(-0.05, 1.1)
    if panel.key == "energy_j":
        ax.axhline(0.0, color="black", linewidth=0.8, linestyle="--", zorder=1)
        if _wants_symlog(values):
            nonzero = [abs(v) for v in values if v != 0.0]
            floor = max(min(nonzero), max(nonzero) * 1e-4)
            ax.set_yscale("symlog", linthresh=10.0 ** math.floor(math.log10(floor)))
    ax.set_title(panel.title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(panel.ylabel)
    if len(xs) <= 12:
        ax.set_xticks(xs)
    ax.grid(True, alpha=0.3)


def _figure(
    runs: list[_Run], x_of: Callable[[_Run], float], xlabel: str, title: str, path: Path
) -> Path:
    xs = _distinct(x_of(r) for r in runs)
    fig = Figure(figsize=(15, 8.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 3)
    for ax, panel in zip(axes.flat, _PANELS, strict=True):
        _plot_panel(ax, panel, runs, x_of, xs, xlabel)
    handles = [
        Line2D([], [], color=_TDPA_STYLE[t][1], marker="o", label=_TDPA_STYLE[t][0])
        for t in (True, False, None)
        if any(r.tdpa is t for r in runs)
    ]
    handles.append(
        Line2D([], [], color="black", marker="o", linestyle="", alpha=0.35, label="single seed")
    )
    if any(r.diverged for r in runs):
        handles.append(
            Line2D([], [], color="black", marker="x", linestyle="", label="diverged run")
        )
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), frameon=False)
    fig.suptitle(title, fontsize=14)
    fig.savefig(path, dpi=DPI)
    return path


def _fmt(v: float) -> str:
    return f"{v:g}"


def plot_sweep(rows: list[dict], out_dir: Path) -> list[Path]:
    """PNG plots of a sweep; returns the files written (nothing if there is nothing to plot).

    ``sweep_delay.png``: every metric against one-way delay, over the loss-free runs (all runs
    if fewer than two delays are loss-free), if there are ≥ 2 distinct delays.
    ``sweep_loss.png``: against loss over the runs at the delay with the most distinct losses
    (the smallest such delay), if that is ≥ 2. Missing ``delay_ms`` / ``loss`` count as 0.
    """
    runs = [_run(r) for r in rows]
    if not runs:
        return []
    out_dir = Path(out_dir)
    written: list[Path] = []
    seeds = len({normalise(r.get("seed")) for r in rows})

    lossless = [r for r in runs if _close(r.loss, 0.0)]
    if len(_distinct(r.delay_ms for r in lossless)) < 2:
        lossless = []  # not enough loss-free delays to draw: pool the losses
    by_delay = lossless or runs
    if len(_distinct(r.delay_ms for r in by_delay)) >= 2:
        which = "loss 0 %" if lossless else "all losses pooled"
        out_dir.mkdir(parents=True, exist_ok=True)
        written.append(
            _figure(
                by_delay,
                lambda r: r.delay_ms,
                "one-way delay teacher → student (ms)",
                f"Sweep against one-way delay ({which}; {len(by_delay)} runs, {seeds} seeds)",
                out_dir / "sweep_delay.png",
            )
        )

    # the delay at which the most losses were swept (the smallest of those if tied)
    delays = sorted(_distinct(r.delay_ms for r in runs))
    d0 = max(
        delays,
        key=lambda d: (len(_distinct(r.loss for r in runs if _close(r.delay_ms, d))), -d),
    )
    by_loss = [r for r in runs if _close(r.delay_ms, d0)]
    if len(_distinct(r.loss for r in by_loss)) >= 2:
        out_dir.mkdir(parents=True, exist_ok=True)
        written.append(
            _figure(
                by_loss,
                lambda r: 100.0 * r.loss,
                "packet loss (%)",
                f"Sweep against packet loss (delay {_fmt(d0)} ms; "
                f"{len(by_loss)} runs, {seeds} seeds)",
                out_dir / "sweep_loss.png",
            )
        )
    return written
