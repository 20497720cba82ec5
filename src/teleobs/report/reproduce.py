"""``teleobs reproduce``: the paper's whole simulation study, its figures, claims and a report.

Runs (each a `RunSpec`, re-runnable alone with ``teleobs run``):

- the 4 presets × 2 observers for ``duration`` s: seed 0 for the noise-free presets, seeds
  ``0 … seeds−1`` for the noisy ones (figures use seed 0);
- ``paper/params`` with the EAOB for ``2 × duration`` s, for C2's parameter convergence;
- the discretisation study: the EAOB presets with every EAOB discretisation at the paper's
  1 ms, and all presets with both observers at 0.1 ms (seed 0; at 0.1 ms one RK4 step per
  sample in the plant and the observers, a finer step than the default two per 1 ms);
- the URDF-robot cases `figures.ROBOTS` (``panda/payload``, ``ur5/contact``) with both
  observers for ``duration`` s: their own figure and table rows, not paper claims.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from .. import __version__
from .._files import prepare_output, to_csv
from ..batch.jobs import ProgressBar, RunResult, RunSpec, run_all
from ..metrics import finite_or_none
from ..observers import DISCRETISATIONS
from ..scenarios import load_scenario
from ..simulation.engines import choose
from . import figures
from .claims import claims_markdown, evaluate
from .html import markdown_table, page
from .tables import metrics_markdown, metrics_rows, robots_markdown, study_markdown

OBSERVERS = ("eaob", "nicosia")
NOISY = ("paper/noise", "paper/both")
FINE_DT = 1e-4


def _disc_changes(base: tuple, disc: str, default: str) -> tuple:
    """Overrides of a discretisation-study run."""
    return base if disc == default else base + (("eaob.discretisation", disc),)


def plan(seeds: int, duration: float, engine: str = "auto") -> list[RunSpec]:
    """Every run of the study."""
    specs = [dataclasses.replace(s, engine=engine) for s in _plan(seeds, duration)]
    if engine != "auto":
        # refuse before anything runs (e.g. --engine fast and the URDF robots)
        for pid in sorted({s.preset for s in specs}):
            choose(load_scenario(pid), engine)
    return specs


def _plan(seeds: int, duration: float) -> list[RunSpec]:
    base = (("duration", duration),)
    specs = []
    for pid in figures.PRESETS:
        n = seeds if pid in NOISY else 1
        for obs in OBSERVERS:
            specs += [RunSpec(pid, obs, s, base, keep_trajectory=(s == 0)) for s in range(n)]
    specs.append(RunSpec("paper/params", "eaob", 0, (("duration", 2 * duration),)))
    for pid in figures.PRESETS:
        default = load_scenario(pid).eaob.discretisation
        for disc in DISCRETISATIONS:
            if disc != default:
                specs.append(RunSpec(pid, "eaob", 0, _disc_changes(base, disc, default)))
        for obs in OBSERVERS:
            specs.append(RunSpec(pid, obs, 0, base + (
                ("dt", FINE_DT), ("plant.substeps", 1), ("eaob.substeps", 1),
                ("nicosia.substeps", 1))))
    for pid in figures.ROBOTS:
        for obs in OBSERVERS:
            specs.append(RunSpec(pid, obs, 0, base, keep_trajectory=True))
    return specs


def reproduce(out: str | Path, seeds: int = 10, jobs: int | None = None,
              duration: float = 10.0, force: bool = False, quiet: bool = False,
              engine: str = "auto", command: str = "") -> dict[str, Any]:
    """Run the study and write ``out`` in one move; returns the claims as dicts.

    The output location is checked, and its temporary directory made, before any run."""
    start = time.perf_counter()
    specs = plan(seeds, duration, engine)
    with prepare_output(out, force, "reproduce", command) as output:
        progress = None if quiet else ProgressBar("reproduce")
        results = run_all(specs, jobs, progress)
        with output.writing() as tmp:
            claims = _write(tmp, specs, results, seeds, duration, time.perf_counter() - start,
                            jobs, quiet)
    return claims


def _render(task: tuple[Path, str, tuple]) -> str:
    """Draw and save one figure (runs in a worker process); returns its name."""
    stem, _, args = task
    kind, args = args[0], args[1:]
    draw: dict[str, Callable[..., Any]] = {
        "paper": figures.paper_figure, "compare": figures.comparison_figure,
        "robot": figures.robot_figure}
    fig = draw[kind](*args)
    figures.save(fig, stem)
    return stem.name


def _write(d: Path, specs: list[RunSpec], results: dict[str, RunResult], seeds: int,
           duration: float, seconds: float, jobs: int | None, quiet: bool) -> dict[str, Any]:
    base = (("duration", duration),)

    def main_runs(pid: str, obs: str) -> list[RunResult]:
        return [results[s.key] for s in specs
                if s.preset == pid and s.observer == obs and s.changes == base]

    def group(pid: str, obs: str) -> list[dict[str, Any]]:
        return [r.metrics for r in main_runs(pid, obs)]

    long_c2 = results[RunSpec("paper/params", "eaob", 0, (("duration", 2 * duration),)).key]
    claims = evaluate(group, long_c2.metrics, 2 * duration, duration)
    (d / "claims.json").write_text(json.dumps(finite_or_none([c.to_dict() for c in claims]),
                                              indent=2) + "\n")
    claims_md = claims_markdown(claims)
    (d / "claims.md").write_text(claims_md)

    groups = {(pid, obs): group(pid, obs) for pid in figures.PRESETS for obs in OBSERVERS}
    rows = metrics_rows(groups)
    (d / "metrics.csv").write_text(to_csv(rows))
    metrics_md = metrics_markdown(rows)
    (d / "metrics.md").write_text(metrics_md)

    study = []
    for pid in figures.PRESETS:
        default = load_scenario(pid).eaob.discretisation
        for disc in DISCRETISATIONS:
            changes = _disc_changes(base, disc, default)
            study.append((pid, "eaob", disc, 1e-3,
                          results[RunSpec(pid, "eaob", 0, changes).key].metrics))
        study.append((pid, "nicosia", "–", 1e-3, group(pid, "nicosia")[0]))
        for obs in OBSERVERS:
            spec = next(s for s in specs if s.preset == pid and s.observer == obs
                        and ("dt", FINE_DT) in s.changes)
            study.append((pid, obs, default if obs == "eaob" else "–", FINE_DT,
                          results[spec.key].metrics))
    study_md = study_markdown(study)
    (d / "discretisation.md").write_text(study_md)

    tasks: list[tuple[Path, str, tuple[Any, ...]]] = []
    for pid in figures.PRESETS:
        trajs = {obs: main_runs(pid, obs)[0].trajectory for obs in OBSERVERS}
        for obs in OBSERVERS:
            for side in ("master", "slave"):
                n = figures.figure_number(pid, obs, side)
                tasks.append((d / f"fig{n:02d}", figures.caption(pid, obs, side),
                              ("paper", trajs[obs], pid, obs, side)))
        tasks.append((d / f"compare_{pid.split('/')[1]}",
                      f"{pid}: EAOB and Nicosia overlaid (seed 0).",
                      ("compare", trajs["eaob"], trajs["nicosia"], pid)))
    robot_rows = []
    for pid in figures.ROBOTS:
        runs = {obs: main_runs(pid, obs)[0] for obs in OBSERVERS}
        mass = load_scenario(pid).robot.slave_theta[0]
        robot_rows += [(pid, obs, runs[obs].metrics, mass) for obs in OBSERVERS]
        tasks.append((d / f"robot_{pid.replace('/', '_')}",
                      f"{pid}: {figures.ROBOTS[pid]}; EAOB and Nicosia (seed 0).",
                      ("robot", runs["eaob"].trajectory, runs["nicosia"].trajectory, pid,
                       mass)))
    robots_md = robots_markdown(robot_rows)
    (d / "robots.md").write_text(robots_md)
    bar = None if quiet else ProgressBar("figures  ")
    if jobs == 1:
        done = map(_render, tasks)
        for i, name in enumerate(done):
            if bar:
                bar(i + 1, len(tasks), name)
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            for i, name in enumerate(pool.map(_render, tasks)):
                if bar:
                    bar(i + 1, len(tasks), name)
    figs = sorted(((stem.with_suffix(".png"), cap) for stem, cap, _ in tasks),
                  key=lambda f: f[0].name)

    (d / "runs.json").write_text(json.dumps(finite_or_none(
        [{"key": k, "command": r.spec.command(), "status": r.metrics["status"],
          "seconds": round(r.seconds, 3)} for k, r in results.items()]), indent=2) + "\n")
    passed = sum(c.passed for c in claims)
    intro = (f"<p>teleobs {__version__}: the paper's simulation study re-run — {len(results)} "
             f"runs of {duration:g} s (seed 0 for the noise-free cases, {seeds} seeds for the "
             f"noisy ones) in {seconds:.0f} s of wall time. <b>{passed} of {len(claims)} claims "
             f"pass.</b> Every run is listed with the command that repeats it in "
             f"<code>runs.json</code>.</p>"
             "<p>Status: <i>ok</i> — completed and settled (the mean of f_h − f̂_e within "
             "<code>limits.settle_tolerance</code> of max |f_h| over the last "
             "<code>limits.settle_window</code>); <i>unsettled</i> — completed, not settled; "
             "<i>diverged</i> — stopped at the first non-finite value, excessive speed or "
             "force estimate, θ̂ ≤ 0, a covariance no longer positive definite or a sustained "
             "innovation-test failure, and drawn up to that time. Claims are judged on the "
             "second half of each run against the thresholds shown; where the paper gives no "
             "number the note says how its words were read.</p>")
    sections = [
        ("Claims", markdown_table(claims_md, "claims")),
        ("Metrics (second half of each run, mean ± 95% interval over seeds)",
         markdown_table(metrics_md, "metrics")),
        ("Discretisation study (seed 0; worse axis)", markdown_table(study_md,
                                                                    "discretisation")),
        ("URDF robots (not in the paper; second half of each run)",
         markdown_table(robots_md, "robots")),
    ]
    (d / "report.html").write_text(page("teleobs: reproducing the EAOB paper", intro, sections,
                                        figs), encoding="utf-8")
    return {"claims": [c.to_dict() for c in claims], "passed": passed, "seconds": seconds}


__all__ = ["plan", "reproduce"]
