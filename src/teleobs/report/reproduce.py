"""``teleobs reproduce``: the paper's whole simulation study, its figures, claims and a report.

Runs (each a `RunSpec`, re-runnable alone with ``teleobs run``):

- the 4 presets × 2 observers for ``duration`` s: seed 0 for the noise-free presets, seeds
  ``0 … seeds−1`` for the noisy ones (figures use seed 0);
- ``paper/params`` with the EAOB for ``2 × duration`` s, for C2's parameter convergence;
- the discretisation study: the EAOB presets with every EAOB discretisation at the paper's
  1 ms, and all presets with both observers at 0.1 ms (seed 0; at 0.1 ms one RK4 step per
  sample in the plant and the observers, a finer step than the default two per 1 ms);
- the URDF-robot cases `figures.ROBOTS` (``panda/payload``, ``ur5/contact``) with both
  observers for ``duration`` s: their own figure and table rows, not paper claims;
- beyond the paper, the delay study (`delay`, into ``delay/``): delay × loss × coupling method
  on ``delay/intercontinental-none``, ``seeds`` seeds (at most 10) of the preset's 12 s; a
  ``duration`` below the default 10 s makes it quick (a reduced grid, 2 seeds, runs of
  ``duration``);
- beyond the paper, the force law (`forcelaw`, into ``forcelaw/``): a robustness map of the
  master's two laws, `forcelaw.SETUPS` drawn set-ups (`forcelaw.QUICK_SETUPS` in a quick
  reproduce) × two starts × both laws × three EAOB tunings (the preset's, θ̂ bounded, θ
  known) × q0 as given and moved by 1e-9 rad, 20 s each.
"""

from __future__ import annotations

import base64
import dataclasses
import html
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .. import __version__
from .._files import prepare_output, to_csv
from ..batch.cluster import Cluster, check_address, connect
from ..batch.jobs import ProgressBar, RunResult, RunSpec, check_memory, fork_map, run_all
from ..batch.sweep import MAX_RUNS, SweepError
from ..metrics import finite_or_none
from ..observers import DISCRETISATIONS
from ..scenarios import ScenarioError, estimate_run, load_scenario
from ..simulation.engines import choose
from . import delay, figures, forcelaw, runplot
from .animate import animate
from .claims import claims_markdown, evaluate
from .html import Section, figure, markdown_table, page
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
            # every seed's trajectory: the figures draw the spread over seeds
            specs += [RunSpec(pid, obs, s, base, keep_trajectory=True) for s in range(n)]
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
              engine: str = "auto", command: str = "", cluster: str | None = None
              ) -> dict[str, Any]:
    """Run the study and write ``out`` in one move; returns the claims as dicts. The runs go
    to ``jobs`` worker processes, or to a Dask cluster (``cluster``, `batch.cluster`); the
    figures are drawn here.

    The output location (and the cluster's address) is checked, and its temporary directory
    made, before any run."""
    start = time.perf_counter()
    if cluster is not None:
        check_address(cluster, jobs)
    if seeds > MAX_RUNS:  # before a plan of that many runs is made
        raise SweepError(f"--seeds = {seeds}: more than the {MAX_RUNS} runs a study may hold")
    specs = plan(seeds, duration, engine)
    _check(specs, seeds, duration, jobs, cluster)
    with prepare_output(out, force, "reproduce", command) as output, \
            connect(cluster, jobs, quiet, warm=engine != "reference") as workers:
        progress = None if quiet else ProgressBar("reproduce")
        results = run_all(specs, jobs, progress, cluster=workers)
        seconds = time.perf_counter() - start
        with output.writing() as tmp:
            extra = [_delay_study(tmp, seeds, duration, jobs, quiet, workers),
                     _forcelaw_study(tmp, duration, jobs, quiet, workers)]
            claims = _write(tmp, specs, results, seeds, duration, seconds, jobs, quiet, extra)
    return claims


def _check(specs: list[RunSpec], seeds: int, duration: float, jobs: int | None,
           cluster: str | None) -> None:
    """Before anything is written: the number of runs (a sweep's cap), every run's scenario
    (a run of another length than ``--duration`` named with it) and their memory together."""
    if len(specs) > MAX_RUNS:
        raise SweepError(f"--seeds = {seeds}: {len(specs)} runs, more than the {MAX_RUNS} a "
                         "study may hold")
    need: dict[tuple, float] = {}
    kept: dict[tuple, float] = {}  # the trajectory a run hands back (`keep_trajectory`)
    for spec in specs:
        setting = (spec.preset, spec.observer, spec.changes)
        if setting in need:
            continue
        try:
            sc = load_scenario(spec.preset, {**dict(spec.changes), "observer": spec.observer})
        except ScenarioError as exc:
            length = dict(spec.changes).get("duration", duration)
            if length == duration:
                raise
            raise ScenarioError(f"--duration = {duration:g}: the {spec.preset} run lasts "
                                f"{length / duration:g} × that: {exc}") from None
        estimate = estimate_run(sc)
        need[setting], kept[setting] = estimate.memory_bytes, estimate.output_bytes
    held = sum(kept[(s.preset, s.observer, s.changes)] for s in specs if s.keep_trajectory)
    local = cluster in (None, "local")  # the runs share this machine's memory
    check_memory([need[(s.preset, s.observer, s.changes)] for s in specs] if local else [],
                 jobs, held)


def _delay_study(d: Path, seeds: int, duration: float, jobs: int | None,
                 quiet: bool, cluster: Cluster | None) -> Section:
    """Beyond the paper: the delay × loss × coupling sweep (`delay`) into ``d/delay``. A
    ``duration`` below the default 10 s is a quick reproduce: the reduced grid
    (`delay.plan`), at most 2 seeds, runs of ``duration``; else the full grid, ``seeds``
    seeds (at most 10) and the preset's 12 s runs."""
    quick = duration < 10.0
    n = min(seeds, 2 if quick else 10)
    start = time.perf_counter()
    summary = delay.study(d / "delay", jobs, n, None if quiet else ProgressBar("delay    "),
                          **delay.plan(quick), duration=duration if quick else None,
                          cluster=cluster)
    seconds = time.perf_counter() - start
    delay.figures(d / "delay", summary, delay.read_runs(d / "delay"))
    return delay.section(d, d / "delay", summary, n, duration if quick else None, seconds)


def _forcelaw_study(d: Path, duration: float, jobs: int | None, quiet: bool,
                    cluster: Cluster | None) -> Section:
    """Beyond the paper: the force-law map (`forcelaw`) into ``d/forcelaw``; a ``duration``
    below the default 10 s is a quick reproduce (`forcelaw.QUICK_SETUPS` set-ups)."""
    count = forcelaw.QUICK_SETUPS if duration < 10.0 else forcelaw.SETUPS
    start = time.perf_counter()
    summary = forcelaw.study(d / "forcelaw", jobs, count,
                             progress=None if quiet else ProgressBar("forcelaw "),
                             cluster=cluster)
    seconds = time.perf_counter() - start
    forcelaw.figure_map(d / "forcelaw", forcelaw.read_runs(d / "forcelaw"))
    return forcelaw.section(d, d / "forcelaw", summary, count, forcelaw.DURATION, seconds)


def _case_sections(d: Path) -> list[Section]:
    """A subsection per case, in the paper's order, then the URDF robots: its figures."""
    out = []
    for pid in (*figures.PRESETS, *figures.ROBOTS):
        if pid in figures.PRESETS:
            title = f"{pid}: {figures.CONDITION[pid]}"
            pngs = [d / f"fig{figures.figure_number(pid, obs, side):02d}.png"
                    for obs in OBSERVERS for side in ("master", "slave")]
            pngs.append(d / f"compare_{pid.split('/')[1]}.png")
        else:
            title = f"{pid}: {figures.ROBOTS[pid]}"
            pngs = [d / f"robot_{_slug(pid)}.png"]
        content = "".join(figure(png, d, png.stem) for png in pngs)
        runs = "".join(figure(d / "plots" / _slug(pid) / f"{which}.png", d, which)
                       for which in runplot.FIGURES)
        content += (f"<details><summary>{html.escape(pid)}, EAOB, seed 0: the figures of "
                    f"<code>teleobs plot</code></summary>{runs}</details>")
        if pid == "paper/nominal":
            content += _animation(d)
        out.append(Section(_slug(pid).replace("_", "-"), title, content))
    return out


def _animation(d: Path) -> str:
    """The animated GIF of `teleobs animate`, embedded, and a link to its player page."""
    gif = d / "animation" / "animation.gif"
    data = base64.b64encode(gif.read_bytes()).decode("ascii")
    return ('<figure id="animation"><img alt="paper/nominal animated: the master and the slave '
            f'arm with the true and estimated forces" src="data:image/gif;base64,{data}">'
            '<figcaption>paper/nominal, EAOB, seed 0, in real time (<code>teleobs animate'
            '</code>); <a href="animation/animation.html">animation/animation.html</a> plays it '
            "with a scrub control.</figcaption></figure>")


def _slug(preset: str) -> str:
    return preset.replace("/", "_")


#: the study's trajectories by run key, set before the figure workers are forked (they inherit
#: it): a task names its runs (`_Run`) instead of carrying megabytes of arrays through a pipe
_TRAJECTORIES: dict[str, Any] = {}


class _Run(str):
    """A task's reference to the trajectory of a run (its key)."""


def _resolve(arg: Any) -> Any:
    if isinstance(arg, _Run):
        return _TRAJECTORIES[arg]
    if isinstance(arg, list):
        return [_resolve(a) for a in arg]
    return arg


def _render(task: tuple[Path, str, tuple]) -> str:
    """Draw and save one figure (runs in a worker process); returns its name."""
    stem, _, args = task
    kind, args = args[0], tuple(_resolve(a) for a in args[1:])
    if kind == "animate":
        animate(args[0], stem.parent, ("gif", "html"))
        return stem.parent.name
    draw: dict[str, Callable[..., Any]] = {
        "paper": figures.paper_figure, "compare": figures.comparison_figure,
        "robot": figures.robot_figure, "run": runplot.run_figure}
    fig = draw[kind](*args)
    figures.save(fig, stem)
    return stem.name


def _draw_all(tasks: list[tuple[Path, str, tuple[Any, ...]]], trajectories: dict[str, Any],
              jobs: int | None, quiet: bool) -> None:
    """Render every task, in ``jobs`` forked workers (they inherit ``trajectories``; an
    interruption terminates them rather than wait for the figures they draw)."""
    _TRAJECTORIES.update(trajectories)
    bar = None if quiet else ProgressBar("figures  ")
    done = 0

    def take(name: str) -> None:
        nonlocal done
        done += 1
        if bar:
            bar(done, len(tasks), name)

    try:
        fork_map(_render, tasks, jobs, take)
    finally:
        _TRAJECTORIES.clear()


def _write(d: Path, specs: list[RunSpec], results: dict[str, RunResult], seeds: int,
           duration: float, seconds: float, jobs: int | None, quiet: bool,
           extra: list[Section] | None = None) -> dict[str, Any]:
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
        trajs = {obs: [_Run(r.spec.key) for r in main_runs(pid, obs)] for obs in OBSERVERS}
        for obs in OBSERVERS:
            for side in ("master", "slave"):
                n = figures.figure_number(pid, obs, side)
                tasks.append((d / f"fig{n:02d}", figures.caption(pid, obs, side),
                              ("paper", trajs[obs], pid, obs, side)))
        tasks.append((d / f"compare_{pid.split('/')[1]}",
                      f"{pid}: EAOB and Nicosia overlaid (seed 0, and the spread over seeds "
                      f"where there are several).",
                      ("compare", trajs["eaob"], trajs["nicosia"], pid)))
    robot_rows = []
    for pid in figures.ROBOTS:
        runs = {obs: main_runs(pid, obs)[0] for obs in OBSERVERS}
        mass = load_scenario(pid).robot.slave_theta[0]
        robot_rows += [(pid, obs, runs[obs].metrics, mass) for obs in OBSERVERS]
        tasks.append((d / f"robot_{pid.replace('/', '_')}",
                      f"{pid}: {figures.ROBOTS[pid]}; EAOB and Nicosia (seed 0).",
                      ("robot", _Run(runs["eaob"].spec.key), _Run(runs["nicosia"].spec.key),
                       pid,
                       mass)))
    for pid in (*figures.PRESETS, *figures.ROBOTS):
        # the figures of `teleobs plot` for one representative run per case: EAOB, seed 0
        traj = _Run(main_runs(pid, "eaob")[0].spec.key)
        (d / "plots" / _slug(pid)).mkdir(parents=True, exist_ok=True)
        for which in runplot.FIGURES:
            tasks.append((d / "plots" / _slug(pid) / which,
                          f"{pid}, EAOB, seed 0: {runplot.FIGURES[which]}.",
                          ("run", traj, which)))
    # the arms of paper/nominal moving, EAOB, seed 0 (first: it is the longest task)
    tasks.insert(0, (d / "animation" / "animation", "paper/nominal animated",
                     ("animate", _Run(main_runs("paper/nominal", "eaob")[0].spec.key))))
    robots_md = robots_markdown(robot_rows)
    (d / "robots.md").write_text(robots_md)
    _draw_all(tasks, {k: r.trajectory for k, r in results.items()
                      if r.trajectory is not None}, jobs, quiet)
    (d / "runs.json").write_text(json.dumps(finite_or_none(
        [{"key": k, "command": r.spec.command(), "status": r.metrics["status"],
          "seconds": round(r.seconds, 3)} for k, r in results.items()]), indent=2) + "\n")
    passed = sum(c.passed for c in claims)
    intro = (f"<p>teleobs {__version__}: the paper's simulation study re-run — {len(results)} "
             f"runs of {duration:g} s (seed 0 for the noise-free cases, {seeds} seeds for the "
             f"noisy ones); the runs took {seconds:.0f} s of wall time (then the figures). "
             f"<b>{passed} of {len(claims)} claims pass.</b> Every run is listed with the "
             f"command that repeats it in <code>runs.json</code>.</p>"
             "<p>Status: <i>ok</i> — completed and settled (the mean of f_h − f̂_e within "
             "<code>limits.settle_tolerance</code> of max |f_h| over the last "
             "<code>limits.settle_window</code>); <i>unsettled</i> — completed, not settled; "
             "<i>diverged</i> — stopped at the first non-finite value, excessive speed or "
             "force estimate, θ̂ ≤ 0, a covariance no longer positive definite or a sustained "
             "innovation-test failure, and drawn up to that time. Claims are judged on the "
             "second half of each run against the thresholds shown; where the paper gives no "
             "number the note says how its words were read.</p>")
    sections = [
        Section("claims", "Claims", markdown_table(claims_md, "claims")),
        Section("metrics", "Metrics (second half of each run, mean ± 95% interval over seeds)",
                markdown_table(metrics_md, "metrics")),
        Section("discretisation", "Discretisation study (seed 0; worse axis)",
                markdown_table(study_md, "discretisation")),
        Section("robots", "URDF robots (not in the paper; second half of each run)",
                markdown_table(robots_md, "robots")),
        Section("cases", "Figures, case by case", "<p>In the paper's order. Seed 0 is drawn as "
                "a line; for the noisy cases the mean and the 2.5–97.5 percentile band over "
                "the seeds are drawn beside it. Each case ends with the figures of "
                "<code>teleobs plot</code> for its EAOB run of seed 0.</p>", _case_sections(d)),
        *(extra or []),
    ]
    (d / "report.html").write_text(page("teleobs: reproducing the EAOB paper", intro, sections),
                                   encoding="utf-8")
    return {"claims": [c.to_dict() for c in claims], "passed": passed, "seconds": seconds}


__all__ = ["plan", "reproduce"]
