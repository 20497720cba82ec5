"""Many independent runs in worker processes, collected by key (results never depend on ``jobs``).

Each `RunSpec` is complete: preset, observer, seed and overrides; a run is re-run alone with
``teleobs run PRESET --observer OBS --seed SEED --set KEY=VALUE ...``.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from .. import _signals
from ..metrics import compute_metrics
from ..scenarios import load_scenario
from ..simulation import Trajectory, simulate


@dataclass(frozen=True)
class RunSpec:
    """One run: ``teleobs run preset --observer observer --seed seed --set k=v ...``."""

    preset: str
    observer: str
    seed: int = 0
    changes: tuple[tuple[str, Any], ...] = ()
    keep_trajectory: bool = False
    engine: str = "auto"

    @property
    def key(self) -> str:
        """A unique, readable id."""
        extra = " ".join(f"{k}={v}" for k, v in self.changes)
        return f"{self.preset} {self.observer} seed={self.seed} {extra}".strip()

    def command(self) -> str:
        """The command line that re-runs this one alone."""
        sets = " ".join(f"--set {k}={_cli_value(v)}" for k, v in self.changes)
        engine = "" if self.engine == "auto" else f"--engine {self.engine}"
        return (f"teleobs run {self.preset} --observer {self.observer} --seed {self.seed} "
                f"{sets} {engine} --out DIR").replace("  ", " ").replace("  ", " ")


@dataclass(frozen=True)
class RunResult:
    """A run's metrics (as in ``metrics.json``), its trajectory if kept, and its wall time."""

    spec: RunSpec
    metrics: dict[str, Any]
    trajectory: Trajectory | None = field(default=None, repr=False)
    seconds: float = 0.0


def _cli_value(v: Any) -> str:
    if isinstance(v, list | tuple):
        return "[" + ",".join(str(x) for x in v) + "]"
    return str(v)


def execute(spec: RunSpec) -> RunResult:
    """Run one spec (in whatever process calls it)."""
    sc = load_scenario(spec.preset, {**dict(spec.changes), "observer": spec.observer,
                                     "seed": spec.seed})
    start = time.perf_counter()
    traj = simulate(sc, engine=spec.engine)
    seconds = time.perf_counter() - start
    return RunResult(spec, compute_metrics(traj), traj if spec.keep_trajectory else None,
                     seconds)


def available_cores() -> int:
    """The cores this process may run on (the most worker processes a run may ask for)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def run_all(specs: Iterable[RunSpec], jobs: int | None = None,
            progress: Callable[[int, int, str], None] | None = None,
            on_result: Callable[[RunResult], None] | None = None) -> dict[str, RunResult]:
    """Run every spec, ``jobs`` worker processes at a time (all cores by default, never more).

    ``on_result`` sees each result as it arrives (in completion order). An exception or an
    interruption in the parent terminates the workers at once. Workers are started and
    stopped with SIGINT and SIGTERM held back (`_signals.blocked`), so an interruption never
    lands half-way through either and leaves no worker behind; workers end with the parent.
    """
    specs = list(specs)
    keys = [s.key for s in specs]
    if len(set(keys)) != len(keys):
        raise ValueError("duplicate run specs")
    cores = available_cores()
    if jobs is not None and not 1 <= jobs <= cores:
        raise ValueError(f"jobs = {jobs}: must be between 1 and the {cores} cores available")
    jobs = min(jobs or cores, max(len(specs), 1))
    results: dict[str, RunResult] = {}

    def take(i: int, res: RunResult) -> None:
        results[res.spec.key] = res
        if on_result:
            on_result(res)
        if progress:
            progress(i + 1, len(specs), res.spec.key)

    if specs and any(s.engine != "reference" for s in specs):
        # compile (or load from the cache) once here: forked workers inherit it
        execute(RunSpec(specs[0].preset, specs[0].observer, 0, (("duration", 0.002),)))
    if jobs == 1:
        for i, spec in enumerate(specs):
            take(i, execute(spec))
        return {k: results[k] for k in keys}
    pool = None
    try:
        with _signals.blocked():
            pool = multiprocessing.get_context("fork").Pool(
                jobs, initializer=_signals.worker_defaults)
        for i, res in enumerate(pool.imap_unordered(execute, specs)):
            take(i, res)
    finally:
        if pool is not None:
            with _signals.blocked():
                pool.terminate()
                pool.join()
    return {k: results[k] for k in keys}


class ProgressBar:
    """A one-line progress bar on a terminal; silent when stderr is not one."""

    def __init__(self, label: str, stream: Any = None):
        self.stream = stream or sys.stderr
        self.label = label
        self.enabled = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.start = time.perf_counter()

    def __call__(self, done: int, total: int, what: str) -> None:
        """Redraw after ``done`` of ``total``."""
        if not self.enabled:
            return
        width = 30
        fill = int(width * done / total)
        elapsed = time.perf_counter() - self.start
        line = (f"\r{self.label} [{'#' * fill}{'.' * (width - fill)}] {done}/{total} "
                f"{elapsed:5.0f} s  {what[:40]:<40}")
        self.stream.write(line)
        if done == total:
            self.stream.write("\n")
        self.stream.flush()


__all__ = ["ProgressBar", "RunResult", "RunSpec", "available_cores", "execute", "run_all"]
