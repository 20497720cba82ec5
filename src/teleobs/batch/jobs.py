"""Many independent runs in worker processes, collected by key (results never depend on ``jobs``).

Each `RunSpec` is complete: preset, observer, seed and overrides; a run is re-run alone with
``teleobs run PRESET --observer OBS --seed SEED --set KEY=VALUE ...``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import multiprocessing
import os
import re
import shlex
import time
import tomllib
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any, TypeVar

from .. import _signals
from .._files import human_bytes
from .._progress import ProgressBar, RunProgress
from ..metrics import compute_metrics
from ..scenarios import (
    Scenario,
    ScenarioError,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
)
from ..scenarios import io as scenario_io
from ..simulation import Trajectory, simulate
from ..simulation.engines import choose
from .cluster import Cluster

T = TypeVar("T")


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
        """The command line that re-runs this one alone, quoted for a POSIX shell (a value
        with a space or a ``;`` stays one argument)."""
        parts = ["teleobs", "run", self.preset, "--observer", self.observer,
                 "--seed", str(self.seed)]
        for k, v in self.changes:
            parts += ["--set", f"{k}={_cli_value(v)}"]
        if self.engine != "auto":
            parts += ["--engine", self.engine]
        return shlex.join([*parts, "--out", "DIR"])


@dataclass(frozen=True)
class RunResult:
    """A run's metrics (as in ``metrics.json``), its trajectory if kept, and its wall time."""

    spec: RunSpec
    metrics: dict[str, Any]
    trajectory: Trajectory | None = field(default=None, repr=False)
    seconds: float = 0.0


def _cli_value(v: Any) -> str:
    """``v`` as ``--set`` reads it back (`parse_override`): TOML, a plain word bare."""
    if isinstance(v, str):
        try:
            tomllib.loads(f"v = {v}")
        except tomllib.TOMLDecodeError:
            if re.fullmatch(r"[A-Za-z0-9_./-]+", v):
                return v  # e.g. rk4, paper/nominal: read back as this text
        return json.dumps(v, ensure_ascii=False)  # a TOML basic string
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_cli_value(x) if not isinstance(x, str) else json.dumps(x)
                               for x in v) + "]"
    return repr(v) if isinstance(v, float) else str(v)


def _setting(spec: RunSpec) -> str:
    """What a spec's scenario depends on apart from the seed, hashable (a value may be a
    list)."""
    return json.dumps([spec.preset, spec.observer, spec.engine, spec.changes])


def _scenario(spec: RunSpec) -> Scenario:
    return load_scenario(spec.preset, {**dict(spec.changes), "observer": spec.observer,
                                       "seed": spec.seed})


def execute(spec: RunSpec, progress: Callable[[float], None] | None = None) -> RunResult:
    """Run one spec (in whatever process calls it); ``progress`` sees the simulated time
    reached now and then (`simulate`)."""
    return _run(spec, _scenario(spec), spec.engine, progress)


def _run(spec: RunSpec, sc: Scenario, engine: str,
         progress: Callable[[float], None] | None = None) -> RunResult:
    start = time.perf_counter()
    traj = simulate(sc, engine=engine, progress=progress)
    seconds = time.perf_counter() - start
    return RunResult(spec, compute_metrics(traj), traj if spec.keep_trajectory else None,
                     seconds)


#: a run as a cluster's worker gets it: the spec, its resolved scenario (`scenario_to_dict`),
#: and the engine chosen for it here (nothing is read from the worker's files or chosen there)
Resolved = tuple[RunSpec, dict[str, Any], str]


def resolve(specs: list[RunSpec]) -> list[Resolved]:
    """Each spec with its resolved scenario and engine (loaded once per setting: only the
    seed differs between the seeds of a setting)."""
    settings = _per_setting(specs, lambda spec, sc: (scenario_to_dict(sc),
                                                     choose(sc, spec.engine).name))
    return [(spec, {**data, "seed": spec.seed}, engine)
            for spec, (data, engine) in zip(specs, settings, strict=True)]


def _per_setting(specs: list[RunSpec], of: Callable[[RunSpec, Scenario], T]) -> list[T]:
    """``of(spec, scenario)`` for each spec, computed once per setting (`_setting`)."""
    seen: dict[str, T] = {}
    out = []
    for spec in specs:
        key = _setting(spec)
        if key not in seen:
            seen[key] = of(spec, _scenario(spec))
        out.append(seen[key])
    return out


def run_resolved(task: Resolved) -> RunResult:
    """`execute` of a resolved run (`resolve`), on a cluster's worker."""
    spec, data, engine = task
    return _run(spec, scenario_from_dict(data), engine)


def durations(specs: list[RunSpec]) -> list[float]:
    """The simulated duration of each spec (its scenario's ``duration``)."""
    return [d for d, _ in _lengths(specs)]


def _lengths(specs: list[RunSpec]) -> list[tuple[float, float]]:
    """Each spec's simulated duration (s) and samples per simulated second (``1 / dt``: a run
    at 0.1 ms is ten times the work of one at 1 ms)."""
    return _per_setting(specs, lambda _, sc: (float(sc.duration), 1.0 / float(sc.dt)))


def check_memory(needs: Sequence[float], jobs: int | None, held: float = 0.0) -> None:
    """Refuse, before anything runs, runs (``needs``: each one's memory, `estimate_run`) that
    need more memory, as many at a time as run here in parallel (``jobs``, default all
    cores), than this machine has (`ScenarioError`); ``held``: the bytes of the trajectories
    the command keeps in this process until its runs end (`reproduce`'s, for its figures).
    A run alone is checked when its scenario loads (`check_resources`)."""
    total = scenario_io._physical_memory()
    n = min(jobs or available_cores(), len(needs))
    if total is None or (n < 2 and not held):
        return
    largest = sorted(needs, reverse=True)[:n]
    if held and sum(largest) + held > total:
        raise ScenarioError(f"--seeds: the {len(needs)} runs' trajectories, kept for the "
                            f"figures, take about {human_bytes(held)} of memory, with "
                            f"{human_bytes(sum(largest))} for the runs at a time more than "
                            f"this machine's {human_bytes(total)}; fewer --seeds or a shorter "
                            "--duration keep less")
    if sum(largest) > total:
        flag = f"--jobs {jobs}" if jobs else f"--jobs (default: all {n} cores)"
        raise ScenarioError(f"{flag}: {n} runs at a time need about "
                            f"{human_bytes(sum(largest))} of memory (the largest "
                            f"{human_bytes(largest[0])}), more than this machine's "
                            f"{human_bytes(total)}; fewer --jobs run fewer at a time")


#: in a worker process of `run_all`: the simulated time each run has reached, by the spec's
#: position (shared memory made by the parent before it starts the pool; None without a bar)
_reached: Any = None


def _start_worker(reached: Any) -> None:
    global _reached
    _reached = reached
    _signals.worker_defaults()


def _execute_at(task: tuple[int, RunSpec]) -> tuple[int, RunResult | str]:
    """`execute` in a worker, writing the simulated time reached into ``_reached[i]``; the
    error, on one line, in place of the result of a run that raised."""
    i, spec = task
    reached = _reached

    def report(t: float) -> None:
        reached[i] = t

    return i, guarded(spec, None if reached is None else report)


def guarded(spec: RunSpec, progress: Callable[[float], None] | None = None
            ) -> RunResult | str:
    """`execute`, or what the exception it raised says (``Type: message``, one line); an
    interruption is raised, not returned."""
    try:
        return execute(spec, progress)
    except Exception as exc:
        _signals.check()  # raised because of an interruption: that is not the run's failure
        text = " ".join(str(exc).split())
        return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def available_cores() -> int:
    """The cores this process may run on (the most worker processes a run may ask for)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def fork_map(fn: Callable[[Any], Any], tasks: Sequence[Any], jobs: int | None,
             take: Callable[[Any], None], chunksize: int = 1,
             cluster: Cluster | None = None) -> None:
    """``take(fn(task))`` for every task, in order, ``jobs`` forked workers at a time (all
    cores by default; one: in this process), or on ``cluster`` (`batch.cluster`: each task
    keyed by ``fn`` and the task itself). The forked workers inherit the parent's compiled
    kernels, start with the signals held back, and are terminated on the way out."""
    if cluster is not None:
        name = fn.__name__.strip("_").replace("_", "-")
        labels = [f"{name} task {i}: {task!r}" for i, task in enumerate(tasks)]
        ready: dict[int, Any] = {}
        upto = 0
        with cluster.map(fn, tasks, labels, name) as arriving:
            for i, result, error in arriving:
                if error is not None:
                    raise RunsFailed({f"{fn.__name__} task {i}": error}, len(tasks))
                ready[i] = result
                while upto in ready:  # in order, as the process pool gives them
                    take(ready.pop(upto))
                    upto += 1
        return
    jobs = min(jobs or available_cores(), max(len(tasks), 1))
    if jobs == 1:
        for task in tasks:
            take(fn(task))
        return
    fork = multiprocessing.get_context("fork")
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=fork,
                               initializer=_signals.worker_defaults)
    try:
        with _signals.blocked():  # map submits every task now: the workers fork here
            rows = pool.map(fn, tasks, chunksize=chunksize)
        for row in rows:
            take(row)
    finally:
        with _signals.blocked():
            _terminate(pool)
            pool.shutdown(wait=True, cancel_futures=True)


def _terminate(pool: ProcessPoolExecutor) -> None:
    """End the pool's workers at once (SIGTERM), so that leaving early (an error, an
    interruption) does not wait for the tasks they run: a figure, a chunk of runs, seconds."""
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        proc.terminate()


class RunsFailed(RuntimeError):
    """Runs that raised (on every try): their keys and errors; every other run finished."""

    def __init__(self, failures: dict[str, str], total: int,
                 results: dict[str, RunResult] | None = None, note: str = ""):
        self.failures, self.total, self.results = failures, total, results or {}
        key, error = next(iter(failures.items()))
        n = len(failures)
        super().__init__(f"{n} of {total} run{'' if total == 1 else 's'} failed "
                         f"(first: {key!r}: {error}){note}")


def run_all(specs: Iterable[RunSpec], jobs: int | None = None,
            progress: Callable[[int, int, str], None] | None = None,
            on_result: Callable[[RunResult], None] | None = None,
            tick: float = 0.5, cluster: Cluster | None = None) -> dict[str, RunResult]:
    """Run every spec, ``jobs`` worker processes at a time (all cores by default, never more),
    or on ``cluster`` (`batch.cluster`; each run a task keyed by its spec).

    ``on_result`` sees each result as it arrives (in completion order), then ``progress``
    sees ``(runs done, runs in all, key)``. A ``progress`` with a ``tick`` method (a
    `ProgressBar`) is instead ticked with ``(done, total, fraction, workers, what)``, where
    ``fraction`` is the share of the total simulated time done (in the process pool the runs
    running included: workers write the simulated time each run has reached into shared
    memory): after each result, and every ``tick`` s while the parent waits (with one job,
    whenever the run reports its time, `engines.PROGRESS_EVERY`).

    A run that raises does not stop the others: once every run has ended, `RunsFailed` names
    the failed ones (and holds the results of the rest).

    An exception or an interruption in the parent terminates the workers at once. Workers are
    started and stopped with SIGINT and SIGTERM held back (`_signals.blocked`), so an
    interruption never lands half-way through either and leaves no worker behind; workers end
    with the parent.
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
    failures: dict[str, str] = {}
    ticker = getattr(progress, "tick", None)
    context = multiprocessing.get_context("fork")
    # the simulated time each run has reached; no lock (a worker terminated while holding it
    # would hang the parent): one double written by one worker at a time, read for display
    reached: Any = None
    if ticker:
        reached = [0.0] * len(specs) if cluster else context.RawArray("d", len(specs))
    lengths = _lengths(specs) if ticker else []
    finished = [False] * len(specs)
    count = 0

    def redraw(what: str) -> None:
        assert ticker is not None and reached is not None
        # the share of the samples done (a sample costs about the same in every run)
        total = sum(d * w for d, w in lengths)
        if count == len(specs) or total <= 0.0:
            fraction = count / max(len(specs), 1)
        else:
            fraction = sum(w * (d if f else min(max(r, 0.0), d))
                           for (d, w), f, r in zip(lengths, finished, reached,
                                                   strict=True)) / total
        ticker(count, len(specs), fraction, cluster.workers() if cluster else jobs, what)

    def take(i: int, res: RunResult | str) -> None:
        nonlocal count
        finished[i] = True
        count += 1
        if isinstance(res, str):
            failures[keys[i]] = res
        else:
            results[res.spec.key] = res
            if on_result:
                on_result(res)
        if ticker:
            redraw(keys[i])
        elif progress:
            progress(count, len(specs), keys[i])

    def ended() -> dict[str, RunResult]:
        done = {k: results[k] for k in keys if k in results}
        if failures:
            raise RunsFailed({k: failures[k] for k in keys if k in failures}, len(specs), done)
        return done

    if cluster is not None:
        with cluster.map(run_resolved, resolve(specs), keys, "run", tick,
                         (lambda: redraw("")) if ticker else None) as arriving:
            for i, res, error in arriving:
                take(i, res if error is None else error)
        return ended()
    compiled = [s for s in specs if s.engine != "reference"]
    if compiled:
        # compile (or load from the cache) once here, forked workers inherit it: two samples
        # of a run's own scenario (the scenario file alone may need the run's overrides)
        sc = _scenario(compiled[0])
        _run(compiled[0], dataclasses.replace(sc, duration=2 * sc.dt), compiled[0].engine,
             (lambda t: redraw("")) if ticker else None)
    if jobs == 1:
        for i, spec in enumerate(specs):
            report = None
            if ticker:
                def report(t: float, i: int = i, what: str = spec.key) -> None:
                    reached[i] = t
                    redraw(what)
            _signals.check()  # an interruption lost on the way (`_signals`)
            take(i, guarded(spec, report))
        return ended()
    pool = None
    try:
        with _signals.blocked():
            pool = context.Pool(jobs, initializer=_start_worker, initargs=(reached,))
        running = pool.imap_unordered(_execute_at, list(enumerate(specs)))
        last = ""
        for _ in specs:
            if not ticker:
                i, res = running.next()
            else:
                while True:
                    try:
                        i, res = running.next(timeout=tick)
                        break
                    except multiprocessing.TimeoutError:
                        _signals.check()
                        redraw(last)
                last = keys[i]
            take(i, res)
    finally:
        if pool is not None:
            with _signals.blocked():
                pool.terminate()
                pool.join()
    return ended()


__all__ = ["ProgressBar", "RunProgress", "RunResult", "RunSpec", "RunsFailed", "available_cores",
           "check_memory", "durations", "execute", "fork_map", "guarded", "run_all"]
