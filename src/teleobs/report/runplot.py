"""``teleobs plot``: the figures of one run, from its `Trajectory` (``trajectory.npz``).

`FIGURES` names each figure (its file stem) and what it shows; `plot_run` draws them all.
Task axes are named as in the run's scenario (`style.axis_names`). A diverged run is drawn to
its last sample: the time axis ends there, the y-axes are fitted to its calm part (before the
blow-up, `style.calm`) and the divergence is marked.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..observers import OBSERVERS
from ..simulation import Trajectory
from ..simulation.build import true_theta
from . import style
from .rundir import scenario_of

#: figure stem -> what it shows (the report and ``teleobs plot --help`` read this)
FIGURES = {
    "forces": "operator and environment forces, true and estimated, per task axis",
    "errors": "force estimation errors of both sides and the coupling error",
    "positions": "end-effector positions per task axis and the master–slave error",
    "paths": "end-effector paths in the task plane, with the spring's anchor or the wall",
    "theta": "estimated inertial parameters against the true ones, both sides",
    "torques": "joint torques of both arms",
    "filter": "each side's measurement residual per joint and how its samples were used",
}


_plt = style.plt
class _Run:
    """What the drawing functions need of a run: its signals, axis names, scenario, status."""

    def __init__(self, traj: Trajectory):
        self.traj = traj = style.drawable(traj)
        self.sc = scenario_of(traj)
        self.axes = style.axis_names(traj.scenario_toml)
        self.t = traj.t
        self.t_div = traj.t_diverged if traj.status == "diverged" else None
        self.colour = style.colour(traj.observer)
        self.name = style.name(traj.observer)
        self.estimates_theta = bool(getattr(OBSERVERS.get(traj.observer), "estimates_theta",
                                            False))

    def title(self) -> str:
        status = (f"diverged at {self.t_div:.3g} s" if self.t_div is not None
                  else self.traj.status)
        return (f"{self.sc.name}: {self.name} observer, seed {self.traj.seed}, "
                f"{self.traj.engine} engine ({status})")

    def end(self) -> float:
        """The time axis' end: the last sample, or the divergence time if later."""
        end = float(self.t[-1]) if self.t.size else 0.0
        return max(end, self.t_div or 0.0, self.traj.dt)

    def finish_time_axis(self, ax: Any, curves: list[np.ndarray]) -> None:
        """x from 0 to the last sample; y fitted to the calm data; divergence marked."""
        ax.set_xlim(0.0, self.end())
        style.fit_ylim(ax, [style.calm(self.t, c, self.t_div) for c in curves])
        style.mark_divergence(ax, self.t_div, label=(
            f"diverged at {self.t_div:.3g} s" if self.t_div is not None else ""))


def _grid(rows: int, cols: int, width: float = 4.2, height: float = 2.6) -> tuple[Any, Any]:
    fig, axes = _plt().subplots(rows, cols, figsize=(width * cols, height * rows),
                                layout=style.LAYOUT, squeeze=False)
    return fig, axes


def _forces(run: _Run) -> Any:
    tr = run.traj
    fig, axes = _grid(1, len(run.axes), height=3.2)
    for c, ax_name in enumerate(run.axes):
        ax = axes[0, c]
        curves = []
        for sym, sig, hat, colour in (("h", "f_h", "f_h_hat", style.SIDE["master"]),
                                      ("e", "f_e", "f_e_hat", style.SIDE["slave"])):
            true, est = getattr(tr, sig)[:, c], getattr(tr, hat)[:, c]
            ax.plot(run.t, true, color=colour, lw=1.6, alpha=0.55,
                    label=style.math("f", False, f"{sym},{ax_name}"))
            ax.plot(run.t, est, color=colour, lw=0.9, ls="--",
                    label=style.math("f", True, f"{sym},{ax_name}"))
            curves += [true, est]
        style.finish(ax, f"forces along {ax_name}", "N")
        run.finish_time_axis(ax, curves)
    return fig


def _errors(run: _Run) -> Any:
    tr = run.traj
    rows = ((r"$f_h - \hat{f}_h$", tr.f_h - tr.f_h_hat),
            (r"$f_e - \hat{f}_e$", tr.f_e - tr.f_e_hat),
            (r"$f_h - \hat{f}_e$", tr.f_h - tr.f_e_hat))
    fig, axes = _grid(len(rows), len(run.axes))
    for r, (label, y) in enumerate(rows):
        for c, ax_name in enumerate(run.axes):
            ax = axes[r, c]
            ax.plot(run.t, y[:, c], color=run.colour, lw=0.8)
            style.finish(ax, f"{label} along {ax_name}", "N")
            run.finish_time_axis(ax, [y[:, c]])
    return fig


def _positions(run: _Run) -> Any:
    tr = run.traj
    fig, axes = _grid(2, len(run.axes))
    for c, ax_name in enumerate(run.axes):
        ax = axes[0, c]
        for sig, side, sym in (("z_m", "master", "m"), ("z_s", "slave", "s")):
            ax.plot(run.t, getattr(tr, sig)[:, c], color=style.SIDE[side], lw=0.9,
                    label=style.math("Z", False, f"{sym},{ax_name}"))
        style.finish(ax, f"end effectors along {ax_name}", "m")
        run.finish_time_axis(ax, [tr.z_m[:, c], tr.z_s[:, c]])
        err = (tr.z_m[:, c] - tr.z_s[:, c]) * 1e3
        ax = axes[1, c]
        ax.plot(run.t, err, color="0.3", lw=0.8)
        style.finish(ax, f"$Z_{{m,{ax_name}}} - Z_{{s,{ax_name}}}$", "mm")
        run.finish_time_axis(ax, [err])
    return fig


def _environment(ax: Any, run: _Run, i: int, j: int) -> None:
    """The spring's anchor, or the wall's trace in the plane of task axes ``i``, ``j``."""
    env = run.sc.environment
    rest = np.asarray(env.rest, float)
    if env.kind == "wall":
        normal = np.asarray(env.normal, float)
        along = np.array([-normal[j], normal[i]])
        if np.linalg.norm(along) < 1e-12:  # the wall is parallel to this plane
            return
        along /= np.linalg.norm(along)
        span = 10.0 * max(1.0, float(np.ptp(run.traj.z_s)))
        p, q = rest[[i, j]] - span * along, rest[[i, j]] + span * along
        ax.plot([p[0], q[0]], [p[1], q[1]], color="0.35", lw=2.5, alpha=0.6, label="wall")
    else:
        ax.plot(rest[i], rest[j], marker="x", ms=9, mew=2, color="0.35", ls="none",
                label="spring anchor")


def _paths(run: _Run) -> Any:
    tr = run.traj
    if len(run.axes) == 1:  # one task axis: the path is Z against time
        fig, axes = _grid(1, 1, width=5.0, height=3.0)
        ax = axes[0, 0]
        for sig, side, sym in (("z_m", "master", "m"), ("z_s", "slave", "s")):
            ax.plot(run.t, getattr(tr, sig)[:, 0], color=style.SIDE[side], lw=0.9,
                    label=style.math("Z", False, sym))
        ax.axhline(run.sc.environment.rest[0], color="0.35", lw=2.0, alpha=0.6,
                   label="wall" if run.sc.environment.kind == "wall" else "spring anchor")
        style.finish(ax, f"end effectors along {run.axes[0]}", "m")
        run.finish_time_axis(ax, [tr.z_m[:, 0], tr.z_s[:, 0]])
        return fig
    fig, axes = _grid(1, 1, width=5.0, height=4.6)
    ax = axes[0, 0]
    # the first two task axes (a third, if any, is in the positions figure)
    i, j = 0, 1
    for sig, side, sym in (("z_m", "master", "m"), ("z_s", "slave", "s")):
        z = getattr(tr, sig)
        ax.plot(z[:, i], z[:, j], color=style.SIDE[side], lw=0.9, label=style.math("Z", False,
                                                                                    sym))
        ax.plot(z[0, i], z[0, j], marker="o", color=style.SIDE[side], ms=4)
        ax.plot(z[-1, i], z[-1, j], marker="s", color=style.SIDE[side], ms=4)
    # the spring's anchor is in view; a wall is drawn across whatever the paths span
    anchor = run.sc.environment.kind != "wall"
    x = np.concatenate([style.calm(run.t, tr.z_m[:, i], run.t_div),
                        style.calm(run.t, tr.z_s[:, i], run.t_div),
                        [run.sc.environment.rest[i]] if anchor else []])
    y = np.concatenate([style.calm(run.t, tr.z_m[:, j], run.t_div),
                        style.calm(run.t, tr.z_s[:, j], run.t_div),
                        [run.sc.environment.rest[j]] if anchor else []])
    _environment(ax, run, i, j)
    x, y = (v[np.isfinite(v)] if np.isfinite(v).any() else np.zeros(1) for v in (x, y))
    pad = 0.1 * max(float(np.ptp(x)), float(np.ptp(y)), 1e-3)
    ax.set_xlim(x.min() - pad, x.max() + pad)
    ax.set_ylim(y.min() - pad, y.max() + pad)
    ax.set_aspect("equal", adjustable="box")
    style.finish(ax, "end-effector paths (o start, □ end)", f"${run.axes[j]}$ (m)",
                 xlabel=f"${run.axes[i]}$ (m)")
    return fig


def _theta(run: _Run) -> Any:
    tr, sc = run.traj, run.sc
    p = tr.theta_m_hat.shape[1]
    fig, axes = _grid(1, 2, height=3.0)
    true = {side: true_theta(sc, side) for side in ("master", "slave")}
    unit = "kg" if sc.robot.kind == "urdf" else "kg·m²"
    for c, (side, sig) in enumerate((("master", "theta_m_hat"), ("slave", "theta_s_hat"))):
        ax = axes[0, c]
        if not run.estimates_theta:
            ax.text(0.5, 0.5, f"{run.name} does not estimate θ\n(it uses the nominal θ "
                    f"{np.round(getattr(tr, sig)[0], 4).tolist()})", ha="center",
                    va="center", transform=ax.transAxes, fontsize=9)
            ax.set_axis_off()
            continue
        curves = []
        for k in range(p):
            y = getattr(tr, sig)[:, k]
            line = ax.plot(run.t, y, lw=0.9, label=style.math("\\theta", True,
                                                               f"{k + 1}"))[0]
            ax.axhline(true[side][k], color=line.get_color(), ls=":", lw=1.0,
                       label=f"true $\\theta_{{{k + 1}}}$ = {true[side][k]:g}")
            curves += [y, np.array([true[side][k]])]
        style.finish(ax, f"{side} " + style.math("\\theta", True), unit)
        run.finish_time_axis(ax, curves)
        _excitation(ax, run, c)
    return fig


def _excitation(ax: Any, run: _Run, c: int) -> None:
    """Theorem 1's excitation of θ on a log axis beside θ̂, with the threshold below which θ
    counts as not identifiable."""
    e = run.traj.theta_excitation[:, c]
    if not np.any(e > 0):
        return
    tw = ax.twinx()
    tw.semilogy(run.t, np.where(e > 0, e, np.nan), color="0.45", lw=0.8, ls="--",
                label="excitation λ_min")
    tw.axhline(run.sc.limits.excitation_threshold, color="0.45", lw=0.8, ls=":")
    tw.set_ylabel("excitation λ_min (--)", fontsize=8, color="0.35")
    tw.tick_params(axis="y", labelsize=7, colors="0.35")


def _torques(run: _Run) -> Any:
    tr = run.traj
    fig, axes = _grid(1, 2, height=3.0)
    for c, (side, sig, sym) in enumerate((("master", "tau_m", "m"), ("slave", "tau_s", "s"))):
        ax = axes[0, c]
        tau = getattr(tr, sig)
        for k in range(tau.shape[1]):
            ax.plot(run.t, tau[:, k], lw=0.8, label=style.math("\\tau", False, f"{sym}{k + 1}"))
        style.finish(ax, f"{side} joint torques", "N·m")
        ax.legend(fontsize=6, frameon=False, ncol=2 if tau.shape[1] > 3 else 1)
        run.finish_time_axis(ax, [tau[:, k] for k in range(tau.shape[1])])
    return fig


def _filter(run: _Run) -> Any:
    tr = run.traj
    limit = run.sc.limits.max_innovation
    fig, axes = _grid(2, 2, height=2.6)
    for c, (side, y, qh, sym) in enumerate((("master", tr.y_m, tr.q_m_hat, "m"),
                                            ("slave", tr.y_s, tr.q_s_hat, "s"))):
        ax = axes[0, c]
        r = y - qh
        for k in range(r.shape[1]):
            ax.plot(run.t, r[:, k], lw=0.7, label=f"joint {k + 1}")
        style.finish(ax, f"{side}: $y_{sym} - \\hat{{q}}_{sym}$ (dashed: the divergence "
                     f"test's ±{limit:g} rad)", "rad")
        ax.legend(fontsize=6, frameon=False, ncol=2 if r.shape[1] > 3 else 1)
        run.finish_time_axis(ax, [r[:, k] for k in range(r.shape[1])])
        lo, hi = ax.get_ylim()
        for bound in (-limit, limit):  # drawn where it is on scale only
            if lo <= bound <= hi:
                ax.axhline(bound, color=style.DIVERGED, ls="--", lw=0.8)
        ax = axes[1, c]
        status = tr.sample_status[:, c]
        counts = [int(np.sum(status == s)) for s in (0, 1, 2)]
        ax.step(run.t, status, where="post", color=run.colour, lw=0.8)
        ax.set_yticks([0, 1, 2], ["used", "missing", "rejected"])
        ax.set_ylim(-0.3, 2.3)
        style.finish(ax, f"{side} samples: {counts[0]} used, {counts[1]} missing, "
                     f"{counts[2]} rejected", "")
        ax.set_xlim(0.0, run.end())
        style.mark_divergence(ax, run.t_div)
    return fig


_DRAW: dict[str, Callable[[_Run], Any]] = {
    "forces": _forces, "errors": _errors, "positions": _positions, "paths": _paths,
    "theta": _theta, "torques": _torques, "filter": _filter}


def run_figure(traj: Trajectory, which: str) -> Any:
    """One figure of `FIGURES` for ``traj``, titled with the run (scenario, observer, seed,
    engine, status)."""
    run = _Run(traj)
    fig = _DRAW[which](run)
    fig.suptitle(f"{run.title()}\n{FIGURES[which]}", fontsize=9)
    return fig


save = style.save


def plot_run(traj: Trajectory, out: Path, progress: Callable[[int, int, str], None] | None
             = None) -> list[Path]:
    """Draw every figure of `FIGURES` into the directory ``out`` (PNG and PDF each)."""
    written = []
    for i, which in enumerate(FIGURES):
        written += save(run_figure(traj, which), out / which)
        if progress:
            progress(i + 1, len(FIGURES), which)
    return written


__all__ = ["FIGURES", "plot_run", "run_figure", "save"]
