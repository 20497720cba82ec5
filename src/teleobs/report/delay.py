"""Beyond the paper: the wall contact of ``delay/intercontinental-none`` over a network channel.

A sweep of one-way delay (`DELAYS_MS`) × Bernoulli packet loss (`LOSSES_PCT`) × coupling
method (`METHODS`), ``seeds`` seeds per cell, each run on the compiled engine in a forked
worker; only per-run numbers are kept (`measure`). `study` writes ``runs.csv`` and
``summary.csv``, `figures` the stability map and the cost curves, `section` the report part
whose text is made from the numbers.

Stability rule (`STABILITY_RULE`): a run is stable when it did not diverge and the slave's
speed RMS over the last 1 s is at most 1% of its peak (`simulation.runner.check_oscillation`).
"""

from __future__ import annotations

import html
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._files import to_csv
from ..batch.cluster import Cluster
from ..batch.jobs import available_cores, fork_map
from ..scenarios import load_scenario
from ..simulation import Trajectory, simulate
from ..simulation.runner import check_oscillation
from . import style
from .html import Section, figure, markdown_table

PRESET = "delay/intercontinental-none"
DELAYS_MS: tuple[float, ...] = (0, 1, 5, 25, 50, 100, 250)
LOSSES_PCT: tuple[float, ...] = (0, 1, 5, 10)
METHODS: tuple[str, ...] = ("none", "wave", "tdpa")
#: the reduced grid of a quick `teleobs reproduce` (a ``--duration`` below the default)
QUICK_DELAYS_MS: tuple[float, ...] = (0, 50)
QUICK_LOSSES_PCT: tuple[float, ...] = (0, 5)
#: windows (s) at the end of a run: force error, drift, oscillation test
FORCE_WINDOW = 2.0
DRIFT_WINDOW = 1.0
OSC_WINDOW = 1.0
OSC_LIMIT = 0.01
STABILITY_RULE = (
    "A run is <b>stable</b> when it did not diverge (status ≠ <i>diverged</i>) and the slave "
    "settles: the RMS of its joint speed ‖v_s‖ over the last 1 s is at most 1% of the run's "
    "peak speed (<code>simulation.runner.check_oscillation(t, v_s, 1.0, 0.01)</code>). "
    "A stable run may still be a poor one: the force error and the drift say what it costs.")

RUN_COLUMNS = ("delay_ms", "loss_pct", "method", "seed", "status", "stable", "force_error",
               "drift", "e_channel_min", "sim_time", "seconds")
SUMMARY_COLUMNS = ("delay_ms", "loss_pct", "method", "runs", "stable_runs", "diverged_runs",
                   "share_stable", "force_error_mean", "drift_mean", "e_channel_min")

Cell = tuple[float, float, str]


def cells(delays: Sequence[float] = DELAYS_MS, losses: Sequence[float] = LOSSES_PCT,
          methods: Sequence[str] = METHODS) -> list[Cell]:
    """Every ``(delay_ms, loss_pct, method)`` of the sweep, method-major."""
    return [(float(d), float(p), m) for m in methods for p in losses for d in delays]


def overrides(delay_ms: float, loss_pct: float, method: str,
              duration: float | None = None) -> dict[str, Any]:
    """The scenario overrides of one cell (on `PRESET`)."""
    ov: dict[str, Any] = {"channel.profile": "ideal", "channel.delay": delay_ms / 1000.0,
                          "channel.jitter": 0.0, "channel.loss": loss_pct / 100.0,
                          "channel.loss_model": "bernoulli", "channel.method": method}
    if method == "wave":  # as the delay/*-wave presets
        ov["channel.wave_impedance"] = [0.05, 0.05]
        ov["channel.missing"] = "zero"
    if duration is not None:
        ov["duration"] = duration
    return ov


def _window(t: np.ndarray, seconds: float) -> np.ndarray:
    return t >= t[-1] - seconds + 1e-12


def measure(traj: Trajectory) -> dict[str, Any]:
    """A run's numbers: status, stable (the stated rule), force error (RMS over the last 2 s
    of ‖f_h − f_e‖, true forces, N), drift (mean over the last 1 s of ‖z_m − z_s‖, m), the
    lowest channel energy (J) and the simulated time reached (s)."""
    t = np.asarray(traj.t, float)
    if t.size == 0:
        return {"status": traj.status, "stable": False, "force_error": math.nan,
                "drift": math.nan, "e_channel_min": math.nan, "sim_time": 0.0}
    err = np.linalg.norm(np.asarray(traj.f_h) - np.asarray(traj.f_e), axis=1)
    w = _window(t, FORCE_WINDOW)
    gap = np.linalg.norm(np.asarray(traj.z_m) - np.asarray(traj.z_s), axis=1)
    stable = traj.status != "diverged" and check_oscillation(
        t, np.asarray(traj.v_s), OSC_WINDOW, OSC_LIMIT) is None
    return {"status": traj.status, "stable": bool(stable),
            "force_error": float(np.sqrt(np.mean(err[w] ** 2))),
            "drift": float(np.mean(gap[_window(t, DRIFT_WINDOW)])),
            "e_channel_min": float(np.min(traj.e_channel)), "sim_time": float(t[-1])}


def run_cell_seed(delay_ms: float, loss_pct: float, method: str, seed: int,
                  duration: float | None = None) -> dict[str, Any]:
    """Run one cell with one seed (in whatever process calls it); its row of ``runs.csv``."""
    sc = load_scenario(PRESET, overrides(delay_ms, loss_pct, method, duration))
    start = time.perf_counter()
    traj = simulate(sc, seed=seed)
    seconds = time.perf_counter() - start
    return {"delay_ms": delay_ms, "loss_pct": loss_pct, "method": method, "seed": seed,
            **measure(traj), "seconds": round(seconds, 3)}


def _run_task(task: tuple[float, float, str, int, float | None]) -> dict[str, Any]:
    return run_cell_seed(*task)


def summarise(runs: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per cell (in the order the cells first appear in ``runs``): runs, stable and diverged
    counts, share stable, mean force error and drift over the seeds (NaNs ignored) and the
    lowest channel energy over the seeds."""
    groups: dict[Cell, list[dict[str, Any]]] = {}
    for r in runs:
        groups.setdefault((float(r["delay_ms"]), float(r["loss_pct"]), str(r["method"])),
                          []).append(r)
    out = []
    for (d, p, m), rs in groups.items():
        stable = sum(bool(r["stable"]) and r["status"] != "diverged" for r in rs)

        def mean(key: str, rs: list[dict[str, Any]] = rs) -> float:
            vals = [float(r[key]) for r in rs if math.isfinite(float(r[key]))]
            return float(np.mean(vals)) if vals else math.nan

        e_min = [float(r["e_channel_min"]) for r in rs if math.isfinite(float(r["e_channel_min"]))]
        out.append({"delay_ms": d, "loss_pct": p, "method": m, "runs": len(rs),
                    "stable_runs": stable,
                    "diverged_runs": sum(r["status"] == "diverged" for r in rs),
                    "share_stable": stable / len(rs), "force_error_mean": mean("force_error"),
                    "drift_mean": mean("drift"),
                    "e_channel_min": min(e_min) if e_min else math.nan})
    return out


def plan(quick: bool) -> dict[str, Any]:
    """The grid of a full (`DELAYS_MS` × `LOSSES_PCT`) or a quick study."""
    if quick:
        return {"delays": QUICK_DELAYS_MS, "losses": QUICK_LOSSES_PCT, "methods": METHODS}
    return {"delays": DELAYS_MS, "losses": LOSSES_PCT, "methods": METHODS}


def study(out_dir: str | Path, jobs: int | None, seeds: int = 10,
          progress: Callable[[int, int, str], None] | None = None, *,
          delays: Sequence[float] = DELAYS_MS, losses: Sequence[float] = LOSSES_PCT,
          methods: Sequence[str] = METHODS, duration: float | None = None,
          cluster: Cluster | None = None) -> list[dict[str, Any]]:
    """Run the sweep (seeds ``0 … seeds−1`` per cell) in ``jobs`` forked workers (all cores
    by default; or on ``cluster``), write ``out_dir/runs.csv`` and ``out_dir/summary.csv``;
    returns the summary. The runs themselves are in ``out_dir/runs.csv`` (`read_runs`)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tasks = [(d, p, m, s, duration) for d, p, m in cells(delays, losses, methods)
             for s in range(seeds)]
    jobs = min(jobs or available_cores(), max(len(tasks), 1))
    ran_on = cluster.describe() if cluster else f"jobs = {jobs}"
    if cluster is None:
        # compile the engine (or load it from the cache) once here: forked workers inherit it
        for m in methods:
            run_cell_seed(0.0, 0.0, m, 0, 0.01)
    start = time.perf_counter()
    runs: list[dict[str, Any]] = []

    def take(row: dict[str, Any]) -> None:
        runs.append(row)
        if progress:
            progress(len(runs), len(tasks), f"{row['method']} {row['delay_ms']:g} ms "
                     f"{row['loss_pct']:g}% seed={row['seed']}")

    fork_map(_run_task, tasks, jobs, take, chunksize=4, cluster=cluster)
    wall = time.perf_counter() - start
    summary = summarise(runs)
    (out / "runs.csv").write_text(to_csv([{k: r[k] for k in RUN_COLUMNS} for r in runs]))
    (out / "summary.csv").write_text(to_csv(summary))
    (out / "wall_time.txt").write_text(f"{wall:.1f} s for {len(runs)} runs, {ran_on}\n")
    return summary


def read_runs(out_dir: str | Path) -> list[dict[str, Any]]:
    """The rows of ``out_dir/runs.csv``, typed."""
    lines = (Path(out_dir) / "runs.csv").read_text().strip().splitlines()
    head = lines[0].split(",")
    rows = []
    for line in lines[1:]:
        r: dict[str, Any] = dict(zip(head, line.split(","), strict=True))
        for k in ("delay_ms", "loss_pct", "force_error", "drift", "e_channel_min", "sim_time",
                  "seconds"):
            r[k] = float(r[k]) if r[k] not in ("", "None") else math.nan
        r["seed"] = int(r["seed"])
        r["stable"] = r["stable"] in ("True", "true", "1")
        rows.append(r)
    return rows


def _axes(summary: Sequence[dict[str, Any]]) -> tuple[list[float], list[float], list[str]]:
    delays = sorted({float(r["delay_ms"]) for r in summary})
    losses = sorted({float(r["loss_pct"]) for r in summary})
    methods = [m for m in METHODS if any(r["method"] == m for r in summary)]
    methods += sorted({str(r["method"]) for r in summary} - set(methods))
    return delays, losses, methods


def figures(out_dir: str | Path, summary: Sequence[dict[str, Any]],
            runs: Sequence[dict[str, Any]]) -> list[Path]:
    """``stability.png/pdf`` (share stable per method, delay × loss) and ``cost.png/pdf``
    (median force error and drift over seeds against delay at 0% loss); returns the PNGs."""
    plt = style.plt()
    out = Path(out_dir)
    delays, losses, methods = _axes(summary)
    by = {(float(r["delay_ms"]), float(r["loss_pct"]), r["method"]): r for r in summary}

    fig, axs = plt.subplots(1, len(methods), figsize=(3.6 * len(methods), 2.9),
                            squeeze=False, layout=style.LAYOUT)
    image = None
    for ax, m in zip(axs[0], methods, strict=True):
        grid = np.full((len(losses), len(delays)), np.nan)
        for i, p in enumerate(losses):
            for j, d in enumerate(delays):
                if (d, p, m) in by:
                    grid[i, j] = by[(d, p, m)]["share_stable"]
        image = ax.imshow(grid, origin="lower", cmap="RdYlGn", vmin=0.0, vmax=1.0,
                          aspect="auto")
        for i in range(len(losses)):
            for j in range(len(delays)):
                if np.isfinite(grid[i, j]):
                    ax.text(j, i, f"{grid[i, j]:.1f}", ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(delays)), [f"{d:g}" for d in delays])
        ax.set_yticks(range(len(losses)), [f"{p:g}" for p in losses])
        style.finish(ax, f"{m}: share stable", "loss (%)", "one-way delay (ms)", legend=False)
        ax.grid(False)
    if image is not None:
        fig.colorbar(image, ax=list(axs[0]), shrink=0.9, label="share stable")
    style.save(fig, out / "stability")

    fig, axs = plt.subplots(1, 2, figsize=(8.0, 3.0), layout=style.LAYOUT)
    x = {d: i for i, d in enumerate(delays)}  # delay as a category: 0 ms is shown
    colours = dict(zip(METHODS, ("tab:red", "tab:blue", "tab:green"), strict=True))
    for ax, key, label in ((axs[0], "force_error", "force error RMS ‖f_h − f_e‖ (N)"),
                           (axs[1], "drift", "drift mean ‖z_m − z_s‖ (m)")):
        for m in methods:
            xs, ys = [], []
            for d in delays:
                vals = [float(r[key]) for r in runs if r["method"] == m
                        and float(r["loss_pct"]) == 0.0 and float(r["delay_ms"]) == d
                        and math.isfinite(float(r[key]))]
                if vals:
                    xs.append(x[d])
                    ys.append(float(np.median(vals)))
            ax.plot(xs, ys, "o-", color=colours.get(m, "0.4"), label=m, ms=4)
        ax.set_yscale("symlog", linthresh=1e-3)
        ax.set_xticks(range(len(delays)), [f"{d:g}" for d in delays])
        style.finish(ax, f"{key.replace('_', ' ')} at 0% loss (median over seeds)", label,
                     "one-way delay (ms, categorical)")
    style.save(fig, out / "cost")
    return [out / "stability.png", out / "cost.png"]


def _fmt(v: float, unit: str) -> str:
    return "–" if not math.isfinite(v) else f"{v:.3g} {unit}"


def method_facts(summary: Sequence[dict[str, Any]], method: str) -> dict[str, Any]:
    """A method's headline numbers from the summary: cells, stable cells (every seed stable),
    share of stable runs, the largest delay stable at 0% loss, mean force error and drift over
    the stable cells."""
    rows = [r for r in summary if r["method"] == method]
    full = [r for r in rows if r["stable_runs"] == r["runs"]]
    runs = sum(int(r["runs"]) for r in rows)
    stable_runs = sum(int(r["stable_runs"]) for r in rows)
    at0 = sorted(float(r["delay_ms"]) for r in full if float(r["loss_pct"]) == 0.0)
    # cells where no seed diverged but not every seed settled (oscillating by the rule)
    osc = [r for r in rows if r["diverged_runs"] == 0 and r["stable_runs"] < r["runs"]]

    def mean(key: str, rs: list[dict[str, Any]]) -> float:
        vals = [float(r[key]) for r in rs if math.isfinite(float(r[key]))]
        return float(np.mean(vals)) if vals else math.nan

    return {"cells": len(rows), "stable_cells": len(full), "runs": runs,
            "stable_runs": stable_runs, "share": stable_runs / runs if runs else math.nan,
            "delays_0loss": at0,
            "force_error": mean("force_error_mean", full), "drift": mean("drift_mean", full),
            "oscillating_cells": len(osc), "osc_force_error": mean("force_error_mean", osc),
            "osc_drift": mean("drift_mean", osc),
            "diverged_runs": sum(int(r["diverged_runs"]) for r in rows)}


def _paragraph(summary: Sequence[dict[str, Any]]) -> str:
    _, _, methods = _axes(summary)
    facts = {m: method_facts(summary, m) for m in methods}
    ref = facts.get("none")
    parts = []
    for m in methods:
        f = facts[m]
        reach = ("none of the delays" if not f["delays_0loss"] else
                 ", ".join(f"{d:g}" for d in f["delays_0loss"]) + " ms")
        text = (f"<b>{html.escape(m)}</b>: stable in {f['stable_cells']} of {f['cells']} cells "
                f"(every seed stable; {f['stable_runs']} of {f['runs']} runs, "
                f"{100 * f['share']:.0f}%; {f['diverged_runs']} diverged); at 0% loss stable at "
                f"{reach}")
        if f["stable_cells"]:
            text += (f"; in its stable cells the force error is {_fmt(f['force_error'], 'N')} "
                     f"and the drift {_fmt(f['drift'], 'm')}")
            if ref is not None and m != "none" and ref["stable_cells"] and math.isfinite(
                    ref["drift"]) and math.isfinite(f["drift"]):
                ratio = f["drift"] / ref["drift"] if ref["drift"] > 0 else math.inf
                text += (f" ({ratio:.3g} × the drift of none in its stable cells, "
                         f"{_fmt(ref['drift'], 'm')})")
        if f["oscillating_cells"]:
            text += (f"; in its {f['oscillating_cells']} cells with no diverged seed that do "
                     f"not all settle the force error is {_fmt(f['osc_force_error'], 'N')} "
                     f"and the drift {_fmt(f['osc_drift'], 'm')}")
        parts.append(text + ".")
    # honest about contact: the wall is 10 cm inside the master's reach; a drift of that order
    # means the slave does not press where the master does
    lost = [m for m in methods if math.isfinite(facts[m]["drift"]) and facts[m]["drift"] > 0.05]
    if lost:
        parts.append("Position drift of more than 5 cm (half the 10 cm the master goes past the "
                     "wall) in the stable cells of " + ", ".join(lost) + ": there the slave "
                     "does not follow the master into the wall, so contact is lost or weak and "
                     "a low force error is no sign of transparency.")
    total_runs = sum(int(r["runs"]) for r in summary)
    total_stable = sum(int(r["stable_runs"]) for r in summary)
    parts.append(f"Overall {total_stable} of {total_runs} runs are stable "
                 f"({100 * total_stable / max(total_runs, 1):.0f}%).")
    return "<p>" + "</p><p>".join(parts) + "</p>"


def table_markdown(summary: Sequence[dict[str, Any]]) -> str:
    """A short table: per method and loss, the share stable at each delay."""
    delays, losses, methods = _axes(summary)
    by = {(float(r["delay_ms"]), float(r["loss_pct"]), r["method"]): r for r in summary}
    head = "| method | loss (%) | " + " | ".join(f"{d:g} ms" for d in delays) + " |"
    lines = [head, "|" + "---|" * (2 + len(delays))]
    for m in methods:
        for p in losses:
            cells_ = [f"{by[(d, p, m)]['stable_runs']}/{by[(d, p, m)]['runs']}"
                      if (d, p, m) in by else "–" for d in delays]
            lines.append(f"| {m} | {p:g} | " + " | ".join(cells_) + " |")
    return "\n".join(lines) + "\n"


def section(root: str | Path, out_dir: str | Path, summary: Sequence[dict[str, Any]],
            seeds: int, duration: float | None = None, seconds: float | None = None
            ) -> Section:
    """The report's "Beyond the paper: delay" section; figures relative to ``root`` (the
    report's directory), written by `figures` into ``out_dir``."""
    root, out = Path(root), Path(out_dir)
    delays, losses, methods = _axes(summary)
    runs = sum(int(r["runs"]) for r in summary)
    length = "the preset's 12 s" if duration is None else f"{duration:g} s"
    took = "" if seconds is None else f" They took {seconds:.0f} s of wall time."
    intro = (f"<p>Not in the paper: <code>{PRESET}</code> (a wall contact with an impedance "
             f"operator) over an ideal-profile channel with a fixed one-way delay of "
             f"{', '.join(f'{d:g}' for d in delays)} ms, Bernoulli packet loss of "
             f"{', '.join(f'{p:g}' for p in losses)}% and no jitter, for each coupling method "
             f"({', '.join(methods)}; wave with b = 0.05 and missing packets read as zero): "
             f"{len(summary)} cells × {seeds} seeds (0 … {seeds - 1}), {runs} runs of "
             f"{length} on the compiled engine.{took} Every run is in "
             f"<code>delay/runs.csv</code>, the cells in <code>delay/summary.csv</code>.</p>"
             f"<p>{STABILITY_RULE} Force error: RMS over the last 2 s of ‖f_h − f_e‖ (true "
             f"forces); drift: mean over the last 1 s of ‖z_m − z_s‖ (a diverged run: over the "
             f"last seconds before it stopped). The figures show the median over seeds.</p>")
    pngs = [out / "stability.png", out / "cost.png"]
    content = (intro + _paragraph(summary)
               + "".join(figure(p, root, p.stem) for p in pngs if p.exists())
               + "<p>Stable runs of seeds per cell:</p>"
               + markdown_table(table_markdown(summary), "delay-table"))
    return Section("delay", "Beyond the paper: delay", content)


__all__ = ["DELAYS_MS", "LOSSES_PCT", "METHODS", "STABILITY_RULE", "cells", "figures",
           "measure", "method_facts", "overrides", "plan", "read_runs", "run_cell_seed",
           "section", "study", "summarise", "table_markdown"]
