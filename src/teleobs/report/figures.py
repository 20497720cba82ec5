"""The paper's figures 2-17 (Section 4.3.2) and one EAOB-vs-Nicosia comparison per preset.

Plotting takes only `Trajectory` objects, so a saved run can be re-plotted. matplotlib is
imported lazily, with the non-interactive Agg backend.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..simulation import Trajectory
from ..simulation.build import true_theta
from . import style
from .rundir import scenario_of

PRESETS = ["paper/nominal", "paper/params", "paper/noise", "paper/both"]
CONDITION = {
    "paper/nominal": "without measurement noise and parameter variation",
    "paper/params": "with only parameter variation: 20% of actual parameters",
    "paper/noise": "with only measurement noise: N ~ (0, 1.0e-5)",
    "paper/both": "with measurement noise: N ~ (0, 1.0e-5) and parameter variation: 20% of "
                  "actual parameters",
}
APPROACH = {"eaob": "EAOB based approach", "nicosia": "Nicosia observer based approach"}


def figure_number(preset: str, observer: str, side: str) -> int:
    """Figs 2-9 are the EAOB's, 10-17 Nicosia's; master even, slave odd, in preset order."""
    base = 2 if observer == "eaob" else 10
    return base + 2 * PRESETS.index(preset) + (0 if side == "master" else 1)


def caption(preset: str, observer: str, side: str) -> str:
    """The paper's caption of that figure (its typos "EOAB", "EAAB" corrected)."""
    n = figure_number(preset, observer, side)
    return f"Fig. {n}. The {side} side performance of {APPROACH[observer]} {CONDITION[preset]}."


_plt = style.plt
def _t_div(traj: Trajectory) -> float | None:
    return traj.t_diverged if traj.status == "diverged" else None


def _end(traj: Trajectory) -> float:
    """Where a run's data end: its duration, or (diverged) its last sample or divergence."""
    t_div = _t_div(traj)
    if t_div is None:
        return traj.duration
    last = float(traj.t[-1]) if traj.t.size else 0.0
    return max(last, t_div, traj.dt)


def _draw(ax: Any, runs: list[Trajectory], get: Callable[[Trajectory], np.ndarray],
          colour: str, label: str) -> list[np.ndarray]:
    """Seed 0 (``runs[0]``) as a line and, for several seeds, the mean and the 2.5–97.5
    percentile band of those that did not diverge; returns the curves that may set the
    y-limits (when seed 0 diverged: its calm part only)."""
    first = runs[0]
    t_div = _t_div(first)
    y0 = get(first)
    status = "" if first.status == "ok" else f" ({first.status})"
    ax.plot(first.t, y0, lw=0.8, color=colour, label=f"{label}, seed {first.seed}{status}")
    calm = [style.calm(first.t, y0, t_div)]
    whole = [r for r in runs if r.status != "diverged"]
    gone = len(runs) - len(whole)
    if len(runs) > 1 and len(whole) > 1:
        mean, lo, hi = style.band([get(r) for r in whole])
        note = f"; {gone} of {len(runs)} diverged, left out" if gone else ""
        ax.fill_between(whole[0].t[:mean.size], lo, hi, color=colour, alpha=0.22, lw=0,
                        label=f"{label}, 2.5–97.5 percentile of {len(whole)} seeds{note}")
        ax.plot(whole[0].t[:mean.size], mean, lw=0.8, ls="--", color=colour,
                label=f"{label}, mean")
        calm += [lo, hi]
    elif gone and len(runs) > 1:
        ax.plot([], [], color=colour, label=f"{label}: {gone} of {len(runs)} seeds diverged")
    style.mark_divergence(ax, t_div, colour if colour != style.TRUE else style.DIVERGED)
    return calm


def _inset(ax: Any, traj: Trajectory, y: np.ndarray, colour: str) -> None:
    """A diverged run's short life at its own scale, in an inset of ``ax``."""
    inset = ax.inset_axes((0.62, 0.58, 0.35, 0.36))
    inset.plot(traj.t, y, lw=0.7, color=colour)
    inset.set_xlim(0.0, _end(traj))
    inset.tick_params(labelsize=6)
    inset.set_title(f"{style.name(traj.observer)}, to its divergence", fontsize=6,
                    color=colour)


def _panel(ax: Any, runs: list[Trajectory], get: Callable[[Trajectory], np.ndarray],
           title: str, ylabel: str, true: float | None = None) -> None:
    """One panel of a paper figure: one observer, seed 0 and the spread over seeds."""
    first = runs[0]
    curves = _draw(ax, runs, get, style.colour(first.observer), style.name(first.observer))
    if true is not None:
        ax.axhline(true, color=style.TRUE, ls=":", lw=1.0, label=f"true {true:g}")
        curves.append(np.array([true]))
    ax.set_xlim(0.0, _end(first))
    style.fit_ylim(ax, curves)
    t_div = _t_div(first)
    if t_div is not None:
        ax.text(0.98, 0.95, f"diverged at {t_div:.3g} s", color=style.DIVERGED,
                transform=ax.transAxes, ha="right", va="top", fontsize=8)
    style.finish(ax, title, ylabel)


def _rows(side: str) -> list[tuple[str, Callable[[Trajectory], np.ndarray], str, bool]]:
    """(label, signal, unit, is θ) of a paper figure's three rows (Section 4.3.2)."""
    if side == "master":
        return [(r"$f_h - \hat{f}_e$", lambda t: t.f_h - t.f_e_hat, "N", False),
                (r"$f_h - \hat{f}_h$", lambda t: t.f_h - t.f_h_hat, "N", False),
                (r"$\hat{\theta}_m$", lambda t: t.theta_m_hat, "kg·m²", True)]
    return [(r"$Z_m - Z_s$", lambda t: (t.z_m - t.z_s) * 1e3, "mm", False),
            (r"$f_e - \hat{f}_e$", lambda t: t.f_e - t.f_e_hat, "N", False),
            (r"$\hat{\theta}_s$", lambda t: t.theta_s_hat, "kg·m²", True)]


def _column(get: Callable[[Trajectory], np.ndarray], c: int) -> Callable[[Trajectory],
                                                                         np.ndarray]:
    return lambda t: get(t)[:, c]


def paper_figure(runs: list[Trajectory], preset: str, observer: str, side: str) -> Any:
    """One of Figs 2-17: panels a/b, c/d, e/f as Section 4.3.2 describes them, for seed 0
    (``runs[0]``) and, with several seeds, their mean and 2.5–97.5 percentile band.

    An observer that does not estimate θ (Nicosia) gets its fixed nominal θ drawn in e/f,
    labelled so."""
    plt = _plt()
    fig, axes = plt.subplots(3, 2, figsize=(9.0, 8.0), layout=style.LAYOUT)
    letters = iter("abcdef")
    axis_names = style.axis_names(runs[0].scenario_toml)
    estimates = _estimates_theta(observer)
    truth = true_theta(scenario_of(runs[0]), side)
    for r, (label, get, unit, is_theta) in enumerate(_rows(side)):
        for c in range(2):
            if is_theta:
                title = f"{next(letters)}) $\\hat{{\\theta}}_{{{side[0]},{c + 1}}}$"
                if not estimates:
                    title += " (not estimated: the fixed nominal θ)"
            else:
                title = f"{next(letters)}) {label} along {axis_names[c]}"
            _panel(axes[r, c], runs, _column(get, c), title, unit,
                   float(truth[c]) if is_theta else None)
    fig.suptitle(caption(preset, observer, side), fontsize=10, wrap=True)
    return fig


def _estimates_theta(observer: str) -> bool:
    from ..observers import OBSERVERS

    return bool(getattr(OBSERVERS.get(observer), "estimates_theta", False))


def comparison_figure(eaob: list[Trajectory], nicosia: list[Trajectory], preset: str) -> Any:
    """EAOB and Nicosia in one case, overlaid: seed 0 and the spread over seeds of each.

    The y-limits are set by the observers whose seed 0 did not diverge (`_draw`); a diverged
    run is drawn clipped, its divergence marked, and its short life shown in an inset."""
    plt = _plt()
    fig, axes = plt.subplots(4, 2, figsize=(9.0, 10.0), layout=style.LAYOUT)
    names = style.axis_names(eaob[0].scenario_toml)
    rows = [(r"$f_h - \hat{f}_e$", lambda t: t.f_h - t.f_e_hat, "N"),
            (r"$f_e - \hat{f}_e$", lambda t: t.f_e - t.f_e_hat, "N"),
            (r"$Z_m - Z_s$", lambda t: (t.z_m - t.z_s) * 1e3, "mm"),
            (r"$\hat{\theta}_s$", lambda t: t.theta_s_hat, "kg·m²")]
    for r, (label, get, unit) in enumerate(rows):
        for c in range(2):
            ax = axes[r, c]
            calm_only: list[np.ndarray] = []
            fit: list[np.ndarray] = []
            # Nicosia behind (it is often the noisier), the EAOB on top
            for runs in (nicosia, eaob):
                curves = _draw(ax, runs, _column(get, c), style.colour(runs[0].observer),
                               style.name(runs[0].observer))
                (calm_only if _t_div(runs[0]) is not None else fit).extend(curves)
            if r == 3:
                true = float(true_theta(scenario_of(eaob[0]), "slave")[c])
                ax.axhline(true, color=style.TRUE, ls=":", lw=1.0, label=f"true {true:g}")
                fit.append(np.array([true]))
                title = f"$\\hat{{\\theta}}_{{s,{c + 1}}}$ (Nicosia: its fixed nominal θ)"
            else:
                title = f"{label} along {names[c]}"
            style.fit_ylim(ax, fit or calm_only)
            ax.set_xlim(0.0, eaob[0].duration)
            for runs in (nicosia, eaob):
                if fit and _t_div(runs[0]) is not None:
                    _inset(ax, runs[0], _column(get, c)(runs[0]),
                           style.colour(runs[0].observer))
            style.finish(ax, title, unit)
            ax.legend(fontsize=6, frameon=False, loc="lower left")
    fig.suptitle(f"{preset}: EAOB and Nicosia, {CONDITION[preset]}", fontsize=10, wrap=True)
    return fig


ROBOTS = {"panda/payload": "two Pandas, unknown 1.5 kg payload, wall along x",
          "ur5/contact": "two UR5s, unknown 0.8 kg tool, wall along y"}


def robot_figure(eaob: Trajectory, nicosia: Trajectory, preset: str, mass: float) -> Any:
    """A URDF-robot case (not a figure of the paper): per task axis the true contact force of
    each observer's run and its estimate, the slave's end-effector position with the wall, and
    the payload mass the EAOB estimates (Nicosia does not estimate it)."""
    plt = _plt()
    m = eaob.f_e.shape[1]
    names = style.axis_names(eaob.scenario_toml)
    env = scenario_of(eaob).environment
    fig, axes = plt.subplots(3, m, figsize=(4.5 * m, 9.0), layout=style.LAYOUT,
                             squeeze=False)
    for c in range(m):
        for traj in (nicosia, eaob):
            colour, who = style.colour(traj.observer), style.name(traj.observer)
            axes[0, c].plot(traj.t, traj.f_e[:, c], color=colour, lw=1.6, alpha=0.4,
                            label=f"$f_{{e,{names[c]}}}$ ({who} run)")
            axes[0, c].plot(traj.t, traj.f_e_hat[:, c], color=colour, lw=0.8,
                            label=f"$\\hat{{f}}_{{e,{names[c]}}}$ ({who})")
            axes[1, c].plot(traj.t, traj.z_s[:, c], color=colour, lw=0.8,
                            label=f"$Z_{{s,{names[c]}}}$ ({who} run)")
        style.finish(axes[0, c], f"contact force along {names[c]}", "N")
        # a wall along this axis (its normal is this axis) is a level in this panel
        if env.kind == "wall" and np.count_nonzero(env.normal) == 1 and env.normal[c] != 0.0:
            axes[1, c].axhline(env.rest[c], color="0.35", lw=2.0, alpha=0.6,
                               label=f"wall at {names[c]} = {env.rest[c]:g} m")
        style.finish(axes[1, c], f"slave end effector along {names[c]}", "m")
    master_mass = float(scenario_of(eaob).robot.theta[0])
    for c, (side, sig, true) in enumerate((("slave", "theta_s_hat", mass),
                                           ("master", "theta_m_hat", master_mass))[:m]):
        ax = axes[2, c]
        ax.plot(eaob.t, getattr(eaob, sig)[:, 0], color=style.colour("eaob"), lw=0.8,
                label=f"EAOB {side} payload")
        ax.axhline(true, color=style.TRUE, ls=":", lw=1.0, label=f"true {true:g} kg")
        style.finish(ax, f"estimated {side} payload mass (Nicosia: –, not estimated)", "kg")
    for ax in axes[2, 2:]:  # a payload per side: two panels
        ax.set_axis_off()
    for ax in axes.flat:
        ax.set_xlim(0.0, eaob.duration)
    fig.suptitle(f"{preset}: {ROBOTS[preset]} (seed 0)", fontsize=10)
    return fig


save = style.save


__all__ = ["PRESETS", "ROBOTS", "caption", "comparison_figure", "figure_number", "paper_figure",
           "robot_figure", "save"]
