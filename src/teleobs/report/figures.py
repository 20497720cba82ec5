"""The paper's figures 2-17 (Section 4.3.2) and one EAOB-vs-Nicosia comparison per preset.

Plotting takes only `Trajectory` objects, so a saved run can be re-plotted. matplotlib is
imported lazily, with the non-interactive Agg backend.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..simulation import Trajectory

PRESETS = ["paper/nominal", "paper/params", "paper/noise", "paper/both"]
CONDITION = {
    "paper/nominal": "without measurement noise and parameter variation",
    "paper/params": "with only parameter variation: 20% of actual parameters",
    "paper/noise": "with only measurement noise: N ~ (0, 1.0e-5)",
    "paper/both": "with measurement noise: N ~ (0, 1.0e-5) and parameter variation: 20% of "
                  "actual parameters",
}
APPROACH = {"eaob": "EAOB based approach", "nicosia": "Nicosia observer based approach"}
TRUE_THETA = (1.0, 2.0)


def figure_number(preset: str, observer: str, side: str) -> int:
    """Figs 2-9 are the EAOB's, 10-17 Nicosia's; master even, slave odd, in preset order."""
    base = 2 if observer == "eaob" else 10
    return base + 2 * PRESETS.index(preset) + (0 if side == "master" else 1)


def caption(preset: str, observer: str, side: str) -> str:
    """The paper's caption of that figure (its typos "EOAB", "EAAB" corrected)."""
    n = figure_number(preset, observer, side)
    return f"Fig. {n}. The {side} side performance of {APPROACH[observer]} {CONDITION[preset]}."


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _calm_limits(ax: Any, traj: Trajectory, y: np.ndarray) -> None:
    """For a diverged run, scale the axis to the samples before the final blow-up (the first
    90% of the time to divergence), so the explosion leaves the axis instead of flattening it."""
    if traj.status != "diverged" or traj.t_diverged is None or y.size < 2:
        return
    calm = y[traj.t <= 0.9 * traj.t_diverged]
    if calm.size == 0:
        return
    lo, hi = float(calm.min()), float(calm.max())
    pad = max(0.1 * (hi - lo), 0.05 * max(abs(lo), abs(hi)), 1e-3)
    ax.set_ylim(lo - pad, hi + pad)


def _mark_divergence(ax: Any, traj: Trajectory) -> None:
    ax.set_xlim(0.0, traj.duration)
    if traj.status == "diverged" and traj.t_diverged is not None:
        ax.axvline(traj.t_diverged, color="crimson", ls="--", lw=1.0)
        ax.text(0.98, 0.95, f"diverged at {traj.t_diverged:.3g} s", color="crimson",
                transform=ax.transAxes, ha="right", va="top", fontsize=8)


def _panel(ax: Any, traj: Trajectory, y: np.ndarray, label: str, ylabel: str,
           true: float | None = None, **style: Any) -> None:
    ax.plot(traj.t, y, lw=0.8, **style)
    _calm_limits(ax, traj, y)
    if true is not None:
        ax.axhline(true, color="0.4", ls=":", lw=1.0, label=f"true {true:g}")
        ax.legend(loc="lower right", fontsize=7, frameon=False)
    ax.set_title(label, fontsize=9, loc="left")
    ax.set_ylabel(ylabel, fontsize=8)
    ax.set_xlabel("t (s)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3)
    _mark_divergence(ax, traj)


def paper_figure(traj: Trajectory, preset: str, observer: str, side: str) -> Any:
    """One of Figs 2-17: panels a/b, c/d, e/f as Section 4.3.2 describes them."""
    plt = _plt()
    fig, axes = plt.subplots(3, 2, figsize=(9.0, 8.0), constrained_layout=True)
    if side == "master":
        rows = [("f_h − f̂_e", traj.f_h - traj.f_e_hat, "N", None),
                ("f_h − f̂_h", traj.f_h - traj.f_h_hat, "N", None),
                ("θ̂", traj.theta_m_hat, "kg·m²", TRUE_THETA)]
        axis = "Z_m"
    else:
        rows = [("Z_m − Z_s", (traj.z_m - traj.z_s) * 1e3, "mm", None),
                ("f_e − f̂_e", traj.f_e - traj.f_e_hat, "N", None),
                ("θ̂", traj.theta_s_hat, "kg·m²", TRUE_THETA)]
        axis = "Z_s"
    letters = iter("abcdef")
    for r, (name, y, unit, truth) in enumerate(rows):
        for c in range(2):
            what = (f"{name}{c + 1}" if truth else f"{name} in {axis}{c + 1}")
            _panel(axes[r, c], traj, y[:, c], f"{next(letters)}) {what}", f"{name} ({unit})",
                   truth[c] if truth else None)
    fig.suptitle(caption(preset, observer, side), fontsize=10, wrap=True)
    return fig


def comparison_figure(eaob: Trajectory, nicosia: Trajectory, preset: str) -> Any:
    """EAOB and Nicosia in one case, overlaid."""
    plt = _plt()
    fig, axes = plt.subplots(4, 2, figsize=(9.0, 10.0), constrained_layout=True)
    rows = [("f_h − f̂_e", lambda t: t.f_h - t.f_e_hat, "N"),
            ("f_e − f̂_e", lambda t: t.f_e - t.f_e_hat, "N"),
            ("Z_m − Z_s", lambda t: (t.z_m - t.z_s) * 1e3, "mm"),
            ("slave θ̂", lambda t: t.theta_s_hat, "kg·m²")]
    for r, (name, get, unit) in enumerate(rows):
        for c in range(2):
            ax = axes[r, c]
            # Nicosia behind (it is often the noisier), the EAOB on top
            for traj, colour, label, alpha in ((nicosia, "tab:orange", "Nicosia", 0.7),
                                               (eaob, "tab:blue", "EAOB", 1.0)):
                status = "" if traj.status == "ok" else f" ({traj.status})"
                ax.plot(traj.t, get(traj)[:, c], lw=0.8, color=colour, alpha=alpha,
                        label=label + status)
                if traj.status == "diverged" and traj.t_diverged is not None:
                    ax.axvline(traj.t_diverged, color=colour, ls="--", lw=1.0)
            if name == "slave θ̂":
                ax.axhline(TRUE_THETA[c], color="0.4", ls=":", lw=1.0)
            ax.set_title(f"{name}, axis {c + 1}", fontsize=9, loc="left")
            ax.set_ylabel(f"{name} ({unit})", fontsize=8)
            ax.set_xlabel("t (s)", fontsize=8)
            ax.set_xlim(0.0, eaob.duration)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, frameon=False)
    fig.suptitle(f"{preset}: EAOB and Nicosia, {CONDITION[preset]}", fontsize=10, wrap=True)
    return fig


ROBOTS = {"panda/payload": "two Pandas, unknown 1.5 kg payload, wall along x",
          "ur5/contact": "two UR5s, unknown 0.8 kg tool, wall along y"}


def robot_figure(eaob: Trajectory, nicosia: Trajectory, preset: str, mass: float) -> Any:
    """A URDF-robot case (not a figure of the paper): per task axis the true and estimated
    contact force with both observers, the slave's end-effector position, and the payload
    mass the EAOB estimates."""
    plt = _plt()
    m = eaob.f_e.shape[1]
    fig, axes = plt.subplots(3, m, figsize=(4.5 * m, 9.0), constrained_layout=True,
                             squeeze=False)
    # (row, signal, title, unit, label suffix) of the two rows that compare the observers
    rows = ((0, "f_e_hat", "contact force", "N", " f̂_e"),
            (1, "z_s", "slave end effector Z_s", "m", ""))
    for c in range(m):
        axes[0, c].plot(eaob.t, eaob.f_e[:, c], color="0.2", lw=1.4, label="true f_e (EAOB run)")
        for row, signal, title, unit, suffix in rows:
            ax = axes[row, c]
            for traj, colour, name in ((nicosia, "tab:orange", "Nicosia"),
                                       (eaob, "tab:blue", "EAOB")):
                ax.plot(traj.t, getattr(traj, signal)[:, c], color=colour, lw=0.8,
                        label=name + suffix)
            ax.set_title(f"{title}, axis {c + 1}", fontsize=9, loc="left")
            ax.set_ylabel(unit, fontsize=8)
        ax = axes[2, c]
        if c == 0:
            ax.plot(eaob.t, eaob.theta_s_hat[:, 0], color="tab:blue", lw=0.8,
                    label="EAOB slave payload")
            ax.plot(eaob.t, eaob.theta_m_hat[:, 0], color="tab:green", lw=0.8,
                    label="EAOB master payload")
            ax.axhline(mass, color="0.4", ls=":", lw=1.0, label=f"true {mass:g} kg")
            ax.set_title("estimated payload mass", fontsize=9, loc="left")
            ax.set_ylabel("kg", fontsize=8)
        else:
            ax.axis("off")
    for ax in axes.flat:
        if ax.axison:
            ax.set_xlabel("t (s)", fontsize=8)
            ax.set_xlim(0.0, eaob.duration)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, frameon=False)
    fig.suptitle(f"{preset}: {ROBOTS[preset]} (seed 0)", fontsize=10)
    return fig


def save(fig: Any, stem: Path) -> list[Path]:
    """Write ``stem.png`` and ``stem.pdf``; close the figure."""
    paths = [stem.with_suffix(".png"), stem.with_suffix(".pdf")]
    fig.savefig(paths[0], dpi=110)
    fig.savefig(paths[1])
    _plt().close(fig)
    return paths


__all__ = ["PRESETS", "ROBOTS", "caption", "comparison_figure", "figure_number", "paper_figure",
           "robot_figure", "save"]
