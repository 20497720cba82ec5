"""Beyond the paper: the force law. A robustness map of the master's two laws
(``controller.master.law``: the paper's ``joint``, and ``task``, `controllers.master_task`).

`setups` draws (seeded) set-ups on the paper's arm (`PRESET`): a stiffness ``k``
(log-uniform over `STIFFNESS`), an operator force ``f_h`` (magnitude uniform over `FORCE`,
any direction) and a target ``rest + f_h/k`` uniform over the reachable disc; the anchor
``rest`` follows. Each set-up runs from the paper's start and from a bent one (`STARTS`), with
each law, and again with ``robot.q0`` moved by 1e-9 rad (`PERTURBATION`, a sign per joint
drawn with the set-up): a set-up *flips* when the two runs' outcomes differ.

Settling rule (`SETTLE_RULE`): a run settles when it did not diverge and over its last
`WINDOW` s ‖f_e − f_h‖ ≤ 2% ‖f_h‖ and ‖Z_s − (rest + f_h/k)‖ ≤ 2 mm (true forces and
positions); its settling time is the first time from which both hold to the end.
"""

from __future__ import annotations

import csv
import html
import math
import re
import time
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._files import to_csv
from ..batch.cluster import Cluster
from ..batch.jobs import available_cores, fork_map
from ..scenarios import load_scenario
from ..simulation import Trajectory, simulate
from . import style
from .html import Section, figure, markdown_table

PRESET = "paper/nominal"
LAWS = ("joint", "task")
#: the observers the map runs: the preset's EAOB; *bounded*, the same EAOB with θ̂ kept in
#: `BOX` times θ, the preset's true θ and θ̂(0) (``eaob.theta_min``, ``theta_max``: the
#: paper's assumption that M(q̂, θ̂) is positive definite, enforced, and a loose upper bound)
#: and the slave's θ noise `SLAVE_Q_THETA` instead of the paper's 3; and the same EAOB told
#: θ (its θ states' Q and P0 zero: an EKF of the true model), which separates the law from
#: θ's adaptation
TUNINGS = ("paper", "bounded", "known-theta")
BOX = (0.25, 4.0)
SLAVE_Q_THETA = 0.3
#: start name -> (robot.q0, controller.master.q_ref)
STARTS: dict[str, tuple[tuple[float, float], Any]] = {
    "paper": ((0.0, 0.0), ()), "bent": ((0.3, 1.2), "start")}
STIFFNESS = (2.0, 20.0)
FORCE = (0.5, 3.0)
PERTURBATION = 1e-9
DURATION = 20.0
WINDOW = 1.0
FORCE_TOL, POSITION_TOL = 0.02, 0.002
#: the margin (m) inside the workspace of the set-ups the 99% requirement is about
MARGIN = 0.05
SETUPS, QUICK_SETUPS = 200, 4
#: the preset's link lengths and reach (m): the map's plane
LINKS = (1.0, 1.0)
REACH = LINKS[0] + LINKS[1]
SETTLE_RULE = (
    "A run <b>settles</b> when it did not diverge and, over its last 1 s, "
    "‖f_e − f_h‖ ≤ 2% ‖f_h‖ and ‖Z_s − (rest + f_h/k)‖ ≤ 2 mm (true forces and positions); its "
    "settling time is the first time from which both hold to the end. A set-up <b>flips</b> "
    "when its run with <code>robot.q0</code> moved by 1e-9 rad settles and the other does not, "
    "or the other way round.")
RUN_COLUMNS = ("setup", "tuning", "start", "law", "perturbed", "stiffness", "rest_x", "rest_y",
               "f_h_x", "f_h_y", "target_x", "target_y", "margin", "status", "settled",
               "settle_time", "force_error", "position_error", "reason", "seconds")
SUMMARY_COLUMNS = ("tuning", "start", "law", "setups", "inside", "settled_inside", "share_inside",
                   "settled_all", "share_all", "flips", "flips_inside", "settle_time_median",
                   "settle_time_max", "diverged", "causes")


def setups(count: int, seed: int = 0, links: tuple[float, float] = LINKS
           ) -> list[dict[str, Any]]:
    """``count`` set-ups drawn from ``numpy.random.default_rng(seed)``: stiffness, force,
    target (uniform over the disc of radius l1 + l2), anchor, the target's margin to the
    workspace's boundary (m) and the 1e-9 rad perturbation of ``q0``."""
    rng = np.random.default_rng(seed)
    reach, inner = links[0] + links[1], abs(links[0] - links[1])
    out = []
    for i in range(count):
        k = float(math.exp(rng.uniform(math.log(STIFFNESS[0]), math.log(STIFFNESS[1]))))
        mag, ang = rng.uniform(*FORCE), rng.uniform(-math.pi, math.pi)
        f_h = np.array([mag * math.cos(ang), mag * math.sin(ang)])
        r = reach * math.sqrt(rng.uniform(0.0, 1.0))
        phi = rng.uniform(-math.pi, math.pi)
        target = np.array([r * math.cos(phi), r * math.sin(phi)])
        signs = rng.choice([-1.0, 1.0], size=2)
        out.append({"setup": i, "stiffness": k, "f_h": f_h.tolist(),
                    "target": target.tolist(), "rest": (target - f_h / k).tolist(),
                    "margin": float(min(reach - r, r - inner)),
                    "delta": (PERTURBATION * signs).tolist()})
    return out


def tuning_overrides(tuning: str) -> dict[str, Any]:
    """The EAOB keys of a tuning (`TUNINGS`) on `PRESET`: none for ``paper``; for ``bounded``
    ``eaob.theta_min``, ``theta_max`` = `BOX` × θ and the slave's Q with θ entries
    `SLAVE_Q_THETA`; for ``known-theta`` the preset's Q and P0 diagonals with their θ entries
    zero."""
    if tuning == "paper":
        return {}
    sc = load_scenario(PRESET)
    p = len(sc.robot.theta)
    if tuning == "bounded":
        q = _diagonal(sc.eaob.slave.Q)
        return {"eaob.theta_min": [BOX[0] * t for t in sc.robot.theta],
                "eaob.theta_max": [BOX[1] * t for t in sc.robot.theta],
                "eaob.slave.Q": q[:-p] + [SLAVE_Q_THETA] * p}
    out: dict[str, Any] = {}
    for side in ("master", "slave"):
        cfg = getattr(sc.eaob, side)
        for key in ("Q", "P0"):
            out[f"eaob.{side}.{key}"] = _diagonal(getattr(cfg, key))[:-p] + [0.0] * p
    return out


def _diagonal(value: Any) -> list[float]:
    """A covariance key's diagonal (given as one, or as a matrix)."""
    arr = np.asarray(value, dtype=float)
    return [float(v) for v in (np.diag(arr) if arr.ndim == 2 else arr)]


def overrides(setup: dict[str, Any], start: str, law: str, perturbed: bool,
              tuning: str = "paper", duration: float = DURATION) -> dict[str, Any]:
    """The scenario overrides of one run (on `PRESET`)."""
    q0, q_ref = STARTS[start]
    if perturbed:
        q0 = tuple(a + d for a, d in zip(q0, setup["delta"], strict=True))
    return {"environment.stiffness": setup["stiffness"], "environment.rest": setup["rest"],
            "operator.amplitude": setup["f_h"], "robot.q0": list(q0),
            "controller.master.q_ref": q_ref if isinstance(q_ref, str) else list(q_ref),
            "controller.master.law": law, "duration": duration, **tuning_overrides(tuning)}


def measure(traj: Trajectory, target: Sequence[float]) -> dict[str, Any]:
    """A run's outcome by `SETTLE_RULE`: status, settled, settling time (s, NaN if it did not
    settle), and over the last `WINDOW` s the largest relative force error and position
    error (m)."""
    t = np.asarray(traj.t, float)
    if t.size == 0:
        return {"status": traj.status, "settled": False, "settle_time": math.nan,
                "force_error": math.nan, "position_error": math.nan,
                "reason": cause(traj.reason) if traj.status == "diverged" else ""}
    f_h, f_e = np.asarray(traj.f_h, float), np.asarray(traj.f_e, float)
    ferr = np.linalg.norm(f_e - f_h, axis=1) / np.maximum(np.linalg.norm(f_h, axis=1), 1e-12)
    perr = np.linalg.norm(np.asarray(traj.z_s, float) - np.asarray(target, float), axis=1)
    good = (ferr <= FORCE_TOL) & (perr <= POSITION_TOL)
    w = t >= t[-1] - WINDOW + 1e-12
    completed = traj.status != "diverged"
    settled = bool(completed and good[w].all())
    bad = np.flatnonzero(~good)
    settle = (float(t[bad[-1] + 1]) if bad.size else float(t[0])) if settled else math.nan
    return {"status": traj.status, "settled": settled, "settle_time": settle,
            "force_error": float(ferr[w].max()), "position_error": float(perr[w].max()),
            "reason": cause(traj.reason) if traj.status == "diverged" else ""}


def cause(reason: str | None) -> str:
    """A divergence's reason without its numbers: ``theta_s_hat left the physical range
    (> 0)``, so that runs can be counted by it."""
    text = re.sub(r"=\s*(\[[^\]]*\]|[-+]?[\d.]+(e[-+]?\d+)?|nan|inf)", " ", reason or "unknown")
    return " ".join(text.split())


def run_one(setup: dict[str, Any], start: str, law: str, perturbed: bool,
            tuning: str = "paper", duration: float = DURATION) -> dict[str, Any]:
    """Run one set-up (in whatever process calls it); its row of ``runs.csv``."""
    sc = load_scenario(PRESET, overrides(setup, start, law, perturbed, tuning, duration))
    t0 = time.perf_counter()
    traj = simulate(sc, seed=0)
    seconds = time.perf_counter() - t0
    rest, f_h, target = setup["rest"], setup["f_h"], setup["target"]
    return {"setup": setup["setup"], "tuning": tuning, "start": start, "law": law,
            "perturbed": perturbed,
            "stiffness": setup["stiffness"], "rest_x": rest[0], "rest_y": rest[1],
            "f_h_x": f_h[0], "f_h_y": f_h[1], "target_x": target[0], "target_y": target[1],
            "margin": setup["margin"], **measure(traj, target), "seconds": round(seconds, 3)}


def _run_task(task: tuple[dict[str, Any], str, str, bool, str, float]) -> dict[str, Any]:
    return run_one(*task)


def summarise(runs: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (tuning, start, law): set-ups, those at least `MARGIN` inside, how many of each
    settle (unperturbed run), how many flip, the settling times (median, max; settled
    set-ups) and the runs that diverged."""
    out = []
    for tuning, start, law in _panels():
        rs = [r for r in runs if (r["tuning"], r["start"], r["law"]) == (tuning, start, law)]
        base = {int(r["setup"]): r for r in rs if not _true(r["perturbed"])}
        moved = {int(r["setup"]): r for r in rs if _true(r["perturbed"])}
        if not base:
            continue
        inside = {i for i, r in base.items() if float(r["margin"]) >= MARGIN}
        ok = {i for i, r in base.items() if _true(r["settled"])}
        flips = {i for i in base if i in moved
                 and _true(base[i]["settled"]) != _true(moved[i]["settled"])}
        times = [float(base[i]["settle_time"]) for i in ok]
        out.append({
            "tuning": tuning, "start": start, "law": law, "setups": len(base),
            "inside": len(inside), "settled_inside": len(ok & inside),
            "share_inside": len(ok & inside) / max(len(inside), 1),
            "settled_all": len(ok), "share_all": len(ok) / len(base), "flips": len(flips),
            "flips_inside": len(flips & inside),
            "settle_time_median": float(np.median(times)) if times else math.nan,
            "settle_time_max": float(np.max(times)) if times else math.nan,
            "diverged": sum(r["status"] == "diverged" for r in rs),
            "causes": "; ".join(f"{c}: {k}" for c, k in Counter(
                r["reason"] for r in rs if r["status"] == "diverged").most_common())})
    return out


def _panels() -> list[tuple[str, str, str]]:
    return [(tuning, start, law) for tuning in TUNINGS for start in STARTS for law in LAWS]


def _true(v: Any) -> bool:
    return v is True or v == "True" or v == "true"


def study(out_dir: str | Path, jobs: int | None, count: int = SETUPS, seed: int = 0,
          progress: Callable[[int, int, str], None] | None = None,
          duration: float = DURATION, cluster: Cluster | None = None) -> list[dict[str, Any]]:
    """Run the map (``count`` set-ups × `STARTS` × `LAWS` × unperturbed and perturbed) in
    ``jobs`` forked workers (or on ``cluster``), write ``out_dir/runs.csv``, ``summary.csv``;
    returns the summary."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    drawn = setups(count, seed)
    tasks = [(s, start, law, p, tuning, duration) for s in drawn
             for tuning, start, law in _panels() for p in (False, True)]
    jobs = min(jobs or available_cores(), max(len(tasks), 1))
    ran_on = cluster.describe() if cluster else f"jobs = {jobs}"
    if cluster is None:
        for law in LAWS:  # compile (or load) once here: forked workers inherit it
            run_one(drawn[0], "paper", law, False, "paper", 0.01)
    t0 = time.perf_counter()
    runs: list[dict[str, Any]] = []

    def take(row: dict[str, Any]) -> None:
        runs.append(row)
        if progress:
            progress(len(runs), len(tasks), f"set-up {row['setup']} {row['start']} "
                     f"{row['law']}")

    fork_map(_run_task, tasks, jobs, take, chunksize=4, cluster=cluster)
    wall = time.perf_counter() - t0
    summary = summarise(runs)
    (out / "runs.csv").write_text(to_csv([{k: r[k] for k in RUN_COLUMNS} for r in runs]))
    (out / "summary.csv").write_text(to_csv([{k: r[k] for k in SUMMARY_COLUMNS}
                                             for r in summary]))
    (out / "wall_time.txt").write_text(f"{wall:.1f} s for {len(runs)} runs, {ran_on}\n")
    return summary


def read_runs(out_dir: str | Path) -> list[dict[str, Any]]:
    """``out_dir/runs.csv`` as dicts (numbers as text, as `summarise` and `figure_map` read
    them)."""
    with open(Path(out_dir) / "runs.csv", newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


OUTCOME_COLOURS = {"settles": "tab:green", "flips": "tab:orange", "does not settle": "tab:red"}


def outcome(base: dict[str, Any], moved: dict[str, Any] | None) -> str:
    """``settles``, ``flips`` or ``does not settle`` (`OUTCOME_COLOURS`)."""
    if moved is not None and _true(base["settled"]) != _true(moved["settled"]):
        return "flips"
    return "settles" if _true(base["settled"]) else "does not settle"


def figure_map(out_dir: str | Path, runs: Sequence[dict[str, Any]]) -> Path:
    """``map.png/pdf``: the targets in the arm's plane coloured by outcome, a panel per
    tuning and start (rows) and law (columns), the reach and 5 cm inside it drawn."""
    plt = style.plt()
    out = Path(out_dir)
    rows = [(tuning, start) for tuning in TUNINGS for start in STARTS]
    fig, axs = plt.subplots(len(rows), len(LAWS), figsize=(3.3 * len(LAWS), 3.1 * len(rows)),
                            squeeze=False, layout=style.LAYOUT)
    ring = np.linspace(0.0, 2.0 * math.pi, 200)
    for i, (tuning, start) in enumerate(rows):
        for j, law in enumerate(LAWS):
            ax = axs[i, j]
            rs = [r for r in runs if (r["tuning"], r["start"], r["law"]) == (tuning, start, law)]
            moved = {int(r["setup"]): r for r in rs if _true(r["perturbed"])}
            base = [r for r in rs if not _true(r["perturbed"])]
            for name, colour in OUTCOME_COLOURS.items():
                pts = [(float(r["target_x"]), float(r["target_y"])) for r in base
                       if outcome(r, moved.get(int(r["setup"]))) == name]
                if pts:
                    xs, ys = zip(*pts, strict=True)
                    ax.scatter(xs, ys, s=8, color=colour, label=f"{name} ({len(pts)})")
            for radius, ls in ((REACH, "-"), (REACH - MARGIN, ":")):
                ax.plot(radius * np.cos(ring), radius * np.sin(ring), ls, color="0.4", lw=0.8)
            q0 = STARTS[start][0]
            tip = (LINKS[0] * math.cos(q0[0]) + LINKS[1] * math.cos(q0[0] + q0[1]),
                   LINKS[0] * math.sin(q0[0]) + LINKS[1] * math.sin(q0[0] + q0[1]))
            ax.plot(*tip, "k^", ms=6, label="start")
            ax.set_aspect("equal")
            style.finish(ax, f"{law} law, {start} start, {tuning}", "target y (m)",
                         "target x (m)")
            ax.legend(fontsize=6, loc="lower left")
    style.save(fig, out / "map")
    return out / "map.png"


def _s(seconds: float) -> str:
    """A time for the page: ``4.56 s``, or ``–`` when nothing settled."""
    return f"{seconds:.2f} s" if math.isfinite(seconds) else "–"


def _paragraph(summary: Sequence[dict[str, Any]]) -> str:
    parts = []
    for r in summary:
        parts.append(
            f"{html.escape(r['law'])} law, {html.escape(r['start'])} start, "
            f"{html.escape(r['tuning'])} EAOB: {r['settled_inside']} of {r['inside']} set-ups "
            f"at least 5 cm inside settle ({100 * r['share_inside']:.2f}%), "
            f"{r['settled_all']} of {r['setups']} overall; {r['flips']} flip under the 1e-9 "
            f"rad change ({r['flips_inside']} of those inside); median settling time "
            f"{r['settle_time_median']:.2f} s (max {r['settle_time_max']:.2f} s); "
            f"{r['diverged']} runs diverged"
            + (f" ({html.escape(r['causes'])})." if r["causes"] else "."))
    return "<ul>" + "".join(f"<li>{p}</li>" for p in parts) + "</ul>"


def table_markdown(summary: Sequence[dict[str, Any]]) -> str:
    """The summary as a markdown table."""
    head = ("| EAOB | start | law | set-ups | ≥ 5 cm inside | settle (inside) | settle (all) "
            "| flips | median settle | max settle | diverged runs |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|\n")
    rows = "".join(
        f"| {r['tuning']} | {r['start']} | {r['law']} | {r['setups']} | {r['inside']} "
        f"| {r['settled_inside']} ({100 * r['share_inside']:.2f}%) | {r['settled_all']} "
        f"({100 * r['share_all']:.2f}%) | {r['flips']} | {_s(r['settle_time_median'])} "
        f"| {_s(r['settle_time_max'])} | {r['diverged']} |\n" for r in summary)
    return head + rows


def section(root: str | Path, out_dir: str | Path, summary: Sequence[dict[str, Any]],
            count: int, duration: float, seconds: float) -> Section:
    """The report's part, its text made from the numbers."""
    rel = Path(out_dir).relative_to(root)
    content = (
        f"<p>{count} set-ups of <code>{PRESET}</code> drawn with seed 0: stiffness "
        f"{STIFFNESS[0]:g}–{STIFFNESS[1]:g} N/m (log-uniform), operator force "
        f"{FORCE[0]:g}–{FORCE[1]:g} N in any direction, the target rest + f_h/k uniform over "
        f"the reachable disc; from the paper's start q = 0 (the master held about zero) and a "
        f"bent start q = (0.3, 1.2) (<code>controller.master.q_ref = \"start\"</code>), "
        f"{duration:g} s each, with both laws and again with q0 moved by 1e-9 rad; with the "
        f"preset's EAOB (<i>paper</i>), with the same EAOB with θ̂ kept within "
        f"{BOX[0]:g}–{BOX[1]:g} × θ (<code>eaob.theta_min</code>, <code>theta_max</code>) and "
        f"the slave's θ noise {SLAVE_Q_THETA:g} instead of 3 (<i>bounded</i>), and with the "
        f"same EAOB told θ (<i>known-theta</i>: its θ states' Q and P0 zero), which separates "
        f"the law from θ's adaptation; "
        f"{seconds:.0f} s. {SETTLE_RULE}</p>" + _paragraph(summary)
        + markdown_table(table_markdown(summary), "forcelaw-table")
        + figure(Path(out_dir) / "map.png", Path(root), "Targets in the plane, coloured by "
                 "outcome; the dotted circle is 5 cm inside the reach.")
        + f"<p>Runs: <code>{rel}/runs.csv</code>; summary: <code>{rel}/summary.csv</code>.</p>")
    return Section("forcelaw", "Beyond the paper: the force law", content)


__all__ = ["LAWS", "SETTLE_RULE", "STARTS", "TUNINGS", "figure_map", "measure", "outcome",
           "overrides", "read_runs", "run_one", "section", "setups", "study", "summarise",
           "table_markdown", "tuning_overrides"]
