"""What every teleobs figure shares: a colour per observer, mathtext labels, task-axis names,
the PNG resolution, and y-limits that a diverged run does not set.

Labels are mathtext (``$\\hat f_{e,x}$``), so hats and subscripts survive at any resolution.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..observers import OBSERVERS
from ..scenarios.io import scenario_from_dict
from ..simulation import Trajectory

#: PNG resolution (dots per inch): at 150 dpi the 7-pt tick labels and hats stay legible
DPI = 150
#: what `save` writes of every figure: a PNG to look at, a PDF to print or typeset (the
#: tests write PNGs only, at a low `DPI`, and check these settings in one test)
FORMATS = ("png", "pdf")
#: matplotlib's layout engine of every figure (`layout=` of `subplots`): constrained keeps
#: labels clear of each other (the tests draw without one, and check it in one test)
LAYOUT: str | None = "constrained"
#: the true signal, in every figure
TRUE = "0.15"
#: the estimate of a side, when one figure shows one run (master, slave)
SIDE = {"master": "tab:green", "slave": "tab:purple"}
DIVERGED = "crimson"
_PALETTE = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
            "tab:pink", "tab:olive", "tab:cyan")
#: observer id -> colour, in the registry's order (the same observer has one colour everywhere)
COLOURS = {name: _PALETTE[i % len(_PALETTE)] for i, name in enumerate(OBSERVERS)}
#: observer id -> name in legends
NAMES = {"eaob": "EAOB", "nicosia": "Nicosia"}


def colour(observer: str) -> str:
    """The observer's colour (`COLOURS`)."""
    return COLOURS.get(observer, "0.5")


def name(observer: str) -> str:
    """The observer's name in legends."""
    return NAMES.get(observer, observer)


def axis_names(scenario_toml: str) -> tuple[str, ...]:
    """World names of the task axes of a run's scenario (``x``, ``y``, ``z``): the planar arm's
    plane is x–y; a URDF robot's axes are ``robot.task_axes``."""
    if not scenario_toml:
        return ("x", "y")
    robot = scenario_from_dict(tomllib.loads(scenario_toml)).robot
    return tuple("xyz"[a] for a in robot.task_axes) if robot.kind == "urdf" else ("x", "y")


def math(symbol: str, hat: bool = False, index: str | None = None) -> str:
    """A mathtext label: ``math("f", True, "e,x")`` is ``$\\hat{f}_{e,x}$``."""
    body = f"\\hat{{{symbol}}}" if hat else symbol
    return f"${body}_{{{index}}}$" if index else f"${body}$"


def fit_ylim(ax: Any, series: Iterable[np.ndarray], pad: float = 0.08,
             floor: float = 1e-9) -> None:
    """Set ``ax``'s y-limits to the range of ``series`` (the curves of runs that did not
    diverge, or a diverged run's calm part), padded; NaNs ignored, nothing set if empty."""
    finite = [np.asarray(s, float)[np.isfinite(s)] for s in series]
    finite = [s for s in finite if s.size]
    if not finite:
        return
    lo = min(float(s.min()) for s in finite)
    hi = max(float(s.max()) for s in finite)
    span = max(hi - lo, floor, 0.02 * max(abs(lo), abs(hi)))
    ax.set_ylim(lo - pad * span, hi + pad * span)


#: the largest magnitude a figure draws: a value beyond it (up to ±inf) is drawn at it, so
#: that no axis, tick or arrow computation overflows (a run at environment.stiffness = 1e300)
DRAW_MAX = 1e100


def drawable(traj: Trajectory) -> Trajectory:
    """``traj`` with each float value beyond ±`DRAW_MAX` at ±`DRAW_MAX`; a NaN stays a gap."""
    return dataclasses.replace(traj, signals={
        k: np.clip(v, -DRAW_MAX, DRAW_MAX) if v.dtype.kind == "f" else v
        for k, v in traj.signals.items()})


def calm(t: np.ndarray, y: np.ndarray, t_diverged: float | None) -> np.ndarray:
    """The part of a diverged run's ``y`` before its blow-up; all of ``y`` for a run that did
    not diverge. The blow-up starts at the first sample after the first half of the run's life
    that leaves the first half's envelope by more than 3 × the first half's spread (and within
    the first 90% of its life in any case)."""
    if t_diverged is None:
        return y
    y = np.asarray(y, float)
    life = t <= 0.9 * t_diverged
    first = y[t <= 0.5 * t_diverged]
    first = first[np.isfinite(first)]
    if first.size == 0:
        return y[life]
    spread = max(float(np.ptp(first)), 0.1 * float(np.abs(first).max()), 1e-9)
    lo, hi = float(first.min()) - 3 * spread, float(first.max()) + 3 * spread
    out = life & ((y < lo) | (y > hi))
    end = int(np.argmax(out)) if out.any() else int(life.sum())
    return y[:end]


def mark_divergence(ax: Any, t_diverged: float | None, colour_: str = DIVERGED,
                    label: str = "") -> None:
    """A dashed line at the divergence time, and the words (top right) when ``label``."""
    if t_diverged is None:
        return
    ax.axvline(t_diverged, color=colour_, ls="--", lw=1.0)
    if label:
        ax.text(0.98, 0.95, label, color=colour_, transform=ax.transAxes, ha="right",
                va="top", fontsize=7)


def finish(ax: Any, title: str, ylabel: str, xlabel: str = "$t$ (s)",
           legend: bool = True) -> None:
    """Title (left), labels, small ticks, a light grid and a frameless legend."""
    ax.set_title(title, fontsize=9, loc="left")
    ax.set_ylabel(ylabel, fontsize=8)
    ax.set_xlabel(xlabel, fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3)
    if legend and ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, frameon=False)


def plt() -> Any:
    """matplotlib's pyplot on the non-interactive Agg backend (imported on first use)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot

    return matplotlib.pyplot


def save(fig: Any, stem: Path) -> list[Path]:
    """Write ``stem.png`` (at `DPI`) and ``stem.pdf`` (`FORMATS`); close the figure."""
    paths = [stem.with_suffix(f".{ext}") for ext in FORMATS]
    for path in paths:
        if path.suffix == ".png":
            fig.savefig(path, dpi=DPI)
        else:
            fig.savefig(path)
    plt().close(fig)
    return paths


def band(samples: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and 95% band (2.5th and 97.5th percentiles) over seeds of equally long curves
    ``(steps,)``; the shortest length if they differ (a diverged seed)."""
    k = min(len(s) for s in samples)
    stack = np.stack([np.asarray(s, float)[:k] for s in samples])
    return (stack.mean(axis=0), np.percentile(stack, 2.5, axis=0),
            np.percentile(stack, 97.5, axis=0))


__all__ = ["COLOURS", "DIVERGED", "DPI", "FORMATS", "LAYOUT", "NAMES", "SIDE", "TRUE", "axis_names",
           "band", "calm", "colour", "finish", "fit_ylim", "mark_divergence", "math", "name",
           "plt", "save"]
