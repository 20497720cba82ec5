"""``teleobs sweep``: one scenario over seeds and a grid of overrides, in worker processes.

Finished runs are kept in ``DIR.partial/`` as they arrive, so an interrupted sweep re-run with
``--resume`` runs only what is missing; ``DIR`` itself appears, complete, at the end. Writes
``runs.csv`` (a row per run: its grid values, seed and every metric), ``summary.csv``
and ``summary.md`` (per grid point: mean and 95% interval over seeds of every metric) and
``sweep.json`` (what was swept). Results do not depend on the number of jobs.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import shutil
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

from .. import __version__
from .._files import (
    MARKER,
    Interrupted,
    Output,
    OutputError,
    check_lock,
    prepare_output,
    read_marker,
    release_lock,
    take_lock,
    to_csv,
    why,
    write_atomically,
    write_marker,
)
from ..metrics import ERRORS, finite_or_none
from ..scenarios import Scenario, dump_scenario, estimate_run, load_scenario, scenario_to_dict
from ..simulation.engines import EngineError, choose
from .cluster import Cluster, ClusterError, ClusterLost, check_address, connect
from .jobs import (
    ProgressBar,
    RunResult,
    RunsFailed,
    RunSpec,
    available_cores,
    check_memory,
    run_all,
)
from .stats import get, summarise

WINDOWS = ("whole", "second_half")
#: the most runs (grid points × seeds) one sweep may hold: each keeps its metrics (about
#: 10 kB) in memory and a file in DIR.partial until the tables are written
MAX_RUNS = 100_000
_MAX_RUN_FILE = 1 << 20


class SweepError(ValueError):
    """A sweep that cannot be run as asked (too large, a grid value twice); one line."""


def grid_points(fixed: dict[str, Any], grid: dict[str, list[Any]]) -> list[dict[str, Any]]:
    """The Cartesian product of the grid values, each with the fixed overrides."""
    keys = list(grid)
    return [{**fixed, **dict(zip(keys, combo, strict=True))}
            for combo in itertools.product(*(grid[k] for k in keys))] or [dict(fixed)]


def _columns() -> list[str]:
    cols = []
    for name in ERRORS:
        for w in WINDOWS:
            cols += [f"{name}.{w}.1", f"{name}.{w}.2"]
    for side in ("m", "s"):
        cols += [f"final_theta_{side}_hat.1", f"final_theta_{side}_hat.2"]
    return cols


def _value(metrics: dict[str, Any], col: str) -> Any:
    path, axis = col.rsplit(".", 1)
    v = get(metrics, path)
    i = int(axis) - 1
    return None if v is None or i >= len(v) else v[i]


def partial_dir(out: Path) -> Path:
    """Where a sweep into ``out`` keeps its finished runs until it completes."""
    return out.with_name(out.name + ".partial")


def _run_file(staging: Path, key: str) -> Path:
    return staging / "runs" / (hashlib.sha1(key.encode()).hexdigest()[:16] + ".json")


def check_size(seeds: int, grid: dict[str, list[Any]]) -> int:
    """The number of grid points; `SweepError` beyond `MAX_RUNS` runs or for a grid value
    given twice, from the sizes alone (nothing is enumerated)."""
    for key, values in grid.items():
        shown = [json.dumps(v, sort_keys=True) for v in values]
        for i, text in enumerate(shown):
            if text in shown[:i]:
                raise SweepError(f"--set {key} = {text}: given twice; give each value of a "
                                 "grid axis once")
    points = math.prod(len(v) for v in grid.values())
    runs = points * seeds
    if runs > MAX_RUNS:
        shape = f"{points} grid point{'' if points == 1 else 's'}"
        raise SweepError(f"--seeds = {seeds}: {runs} runs ({shape} × {seeds} seeds) is "
                         f"more than the {MAX_RUNS} a sweep may hold (every run's metrics stay "
                         "in memory and on disk until the tables are written); "
                         "split it into several sweeps")
    return points


def _specs(scenario: str, points: list[dict[str, Any]], seeds: int,
           engine: str) -> tuple[list[tuple[int, RunSpec]], list[str], str,
                                 list[dict[str, Any]], dict[str, str], list[float]]:
    """Every run, validating every point before any starts; a hash of each point's resolved
    scenario, point 0's whole TOML and the files the points read (what `--resume` compares);
    the points with each value as the scenario holds it (``2`` of a float key is ``2.0``, a
    URDF's path absolute); each run's memory."""
    specs: list[tuple[int, RunSpec]] = []
    hashes, first, resolved, files, needs = [], "", [], {}, []
    for i, point in enumerate(points):
        sc = load_scenario(scenario, point)
        try:
            choose(sc, engine)
        except EngineError as exc:
            raise SweepError(f"{exc} (grid point {i}: {point})" if point else str(exc)) from None
        toml = dump_scenario(sc)
        first = first or toml
        hashes.append(hashlib.sha256(toml.encode()).hexdigest())
        files.update(_files_read(sc))
        flat = _flat(scenario_to_dict(sc))
        point = {k: flat.get(k, v) for k, v in point.items()}
        resolved.append(point)
        needs += [estimate_run(sc).memory_bytes] * seeds
        changes = tuple((k, v) for k, v in point.items() if k not in ("observer", "seed"))
        specs.extend((i, RunSpec(scenario, sc.observer, seed, changes, engine=engine))
                     for seed in range(seeds))
    return specs, hashes, first, resolved, files, needs


def _files_read(sc: Scenario) -> dict[str, str]:
    """The files a scenario reads (its URDF), by path, with the SHA-256 of their content."""
    if sc.robot.kind != "urdf" or not sc.robot.urdf:
        return {}
    try:
        return {sc.robot.urdf: hashlib.sha256(Path(sc.robot.urdf).read_bytes()).hexdigest()}
    except OSError as exc:
        raise SweepError(f"robot.urdf = {sc.robot.urdf!r}: cannot be read: {why(exc)}"
                         ) from None


def _normalised(fixed: dict[str, Any], grid: dict[str, list[Any]], points: list[dict[str, Any]],
                resolved: list[dict[str, Any]]) -> tuple[dict[str, Any], dict[str, list[Any]]]:
    """The fixed and grid values as the scenario holds them (`_specs`); two values of an
    axis that are the same value (``2`` and ``2.0``) are refused."""
    held: dict[str, dict[str, Any]] = {k: {} for k in grid}
    for given, now in zip(points, resolved, strict=True):
        for k in grid:
            held[k][json.dumps(given[k], sort_keys=True)] = now[k]
    new_grid = {k: [held[k][json.dumps(v, sort_keys=True)] for v in values]
                for k, values in grid.items()}
    check_size(1, new_grid)
    return {k: resolved[0][k] for k in fixed}, new_grid


def _record(definition: dict[str, Any], hashes: list[str],
            files: dict[str, str]) -> dict[str, Any]:
    """What DIR.partial/definition.json holds: the sweep, teleobs's version, a hash of every
    point's resolved scenario (point 0's whole TOML is kept beside it) and of every file the
    points read (`_files_read`)."""
    return {"definition": definition, "teleobs": __version__, "resolved": hashes,
            "files": files}


def _open_staging(output: Output, staging: Path, record: dict[str, Any], first: str,
                  resume: bool, force: bool, command: str,
                  keys: set[str]) -> dict[str, dict[str, Any]]:
    """Prepare ``staging``; return the runs it already holds (``--resume``), by key."""
    here = output.where
    done: dict[str, dict[str, Any]] = {}
    if os.path.lexists(staging):
        marker = _partial_marker(staging, here)
        if resume:
            _same_sweep(staging, record, first, here)
            take_lock(staging, here, "a sweep")  # now this process's
            write_marker(staging, "sweep-partial", command)
            return _kept_runs(staging, keys)
        if not force:
            raise OutputError(f"{here}: {str(staging)!r} holds an interrupted sweep: --resume "
                              "finishes it, --force starts again")
        runs = len(list((staging / "runs").glob("*.json")))
        shutil.rmtree(staging)
        print(f"teleobs: --force: discarded {runs} finished runs of the interrupted sweep in "
              f"{str(staging)!r} (started by: {marker.get('command') or '?'})", file=sys.stderr)
    os.mkdir(staging)
    write_marker(staging, "sweep-partial", command)
    take_lock(staging, here, "a sweep")
    (staging / "runs").mkdir()
    write_atomically(staging / "scenario.toml", first)
    write_atomically(staging / "definition.json", json.dumps(record, sort_keys=True))
    return done


def _partial_marker(staging: Path, here: str) -> dict[str, Any]:
    """The marker of a DIR.partial that this process may resume or discard."""
    if os.path.islink(staging) or not staging.is_dir():
        raise OutputError(f"{here}: {str(staging)!r} is in the way and is not a directory "
                          "teleobs wrote; remove it yourself")
    marker = read_marker(staging)
    if marker is None or marker["kind"] != "sweep-partial":
        raise OutputError(f"{here}: {str(staging)!r} was not written by teleobs (no {MARKER}); "
                          "remove it yourself")
    check_lock(staging, here, "a sweep")
    return marker


def _same_sweep(staging: Path, record: dict[str, Any], first: str, here: str) -> None:
    """`OutputError` naming what differs when DIR.partial holds another sweep than this."""
    try:
        kept = json.loads((staging / "definition.json").read_text(encoding="utf-8"))
        kept_def = kept["definition"]
        if not isinstance(kept_def, dict):
            raise TypeError("not a table")
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError, AttributeError):
        raise OutputError(f"{here}: {str(staging)!r} holds a different sweep (its record, "
                          "definition.json, is unreadable); --force starts this one afresh"
                          ) from None
    new_def = record["definition"]
    for field in ("scenario", "seeds", "fixed", "grid", "engine"):
        if json.dumps(kept_def.get(field), sort_keys=True) != json.dumps(new_def[field],
                                                                         sort_keys=True):
            raise OutputError(f"{here}: {str(staging)!r} holds a different sweep ({field}: "
                              f"{_short(kept_def.get(field))} there, {_short(new_def[field])} "
                              "now); --force starts this one afresh")
    if kept.get("teleobs") != record["teleobs"]:
        raise OutputError(f"{here}: {str(staging)!r} holds a different sweep (teleobs "
                          f"{kept.get('teleobs')} there, {record['teleobs']} now); --force "
                          "starts this one afresh")
    kept_files = kept.get("files") if isinstance(kept.get("files"), dict) else {}
    for path, digest in record["files"].items():
        if kept_files.get(path) != digest:
            raise OutputError(f"{here}: {str(staging)!r} holds a different sweep: robot.urdf = "
                              f"{path!r} changed since the interruption (its content differs); "
                              "--force starts this one afresh")
    if kept.get("resolved") != record["resolved"]:
        raise OutputError(f"{here}: {str(staging)!r} holds a different sweep: "
                          f"{_resolved_change(staging, kept, record, first)}; --force "
                          "starts this one afresh")


def _resolved_change(staging: Path, kept: dict[str, Any], record: dict[str, Any],
                     first: str) -> str:
    """Which keys of the resolved scenario changed (e.g. the scenario file was edited)."""
    old, new = kept.get("resolved") or [], record["resolved"]
    point = next((i for i, h in enumerate(new) if i >= len(old) or old[i] != h), 0)
    what = f"the resolved scenario of grid point {point} changed since the interruption"
    if record["definition"]["scenario"].endswith(".toml"):
        what += f" (was {record['definition']['scenario']!r} edited?)"
    if point != 0:
        return what
    try:
        before = _flat(tomllib.loads((staging / "scenario.toml").read_text(encoding="utf-8")))
    except (OSError, UnicodeDecodeError, ValueError):
        return what
    after = _flat(tomllib.loads(first))
    changed = [k for k in sorted(set(before) | set(after)) if before.get(k) != after.get(k)]
    if not changed:
        return what
    shown = ", ".join(f"{k} {_short(before.get(k))} there, {_short(after.get(k))} now"
                      for k in changed[:3])
    more = f" and {len(changed) - 3} more" if len(changed) > 3 else ""
    return f"{what}: {shown}{more}"


def _flat(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in table.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _short(value: Any) -> str:
    text = json.dumps(value, sort_keys=True)
    return text if len(text) <= 40 else text[:37] + "..."


def _kept_runs(staging: Path, keys: set[str]) -> dict[str, dict[str, Any]]:
    """The finished runs DIR.partial holds; an unreadable run file is set aside (renamed
    ``*.unreadable``) and its run done again, and stderr says how many and why."""
    runs = staging / "runs"
    if os.path.islink(runs) or not runs.is_dir():
        if os.path.lexists(runs):
            _set_aside(runs)
        runs.mkdir()
        print(f"teleobs: {str(runs)!r} was missing: every run of the sweep is run again",
              file=sys.stderr)
        return {}
    done: dict[str, dict[str, Any]] = {}
    bad: dict[str, int] = {}
    for path in sorted(runs.iterdir()):
        if not path.name.endswith(".json") or path.name.startswith("."):
            continue  # a run file set aside earlier, or one cut off mid-write
        rec, reason = _read_run(path)
        if reason is not None:
            bad[reason] = bad.get(reason, 0) + 1
            _set_aside(path)
            continue
        assert rec is not None  # _read_run gives a record exactly when it gives no reason
        if rec["key"] not in keys or path != _run_file(staging, rec["key"]):
            continue  # not a run of this sweep
        done[rec["key"]] = rec
    if bad:
        reasons = ", ".join(f"{n} {r}" for r, n in sorted(bad.items()))
        n = sum(bad.values())
        files, were, runs_are = (("1 run file", "was", "its run is") if n == 1 else
                                 (f"{n} run files", "were", "their runs are"))
        print(f"teleobs: {files} in {str(runs)!r} {were} unreadable ({reasons}; set aside as "
              f"*.unreadable); {runs_are} run again", file=sys.stderr)
    return done


def _read_run(path: Path) -> tuple[dict[str, Any], None] | tuple[None, str]:
    """A kept run's record, or None and why it cannot be used."""
    if path.is_symlink() or not path.is_file():
        return None, "not a file"
    try:
        if path.stat().st_size > _MAX_RUN_FILE:
            return None, "too large"
        rec = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        return None, "not UTF-8"
    except ValueError:
        return None, "not JSON"
    except OSError as exc:
        return None, exc.strerror or "unreadable"
    if not (isinstance(rec, dict) and isinstance(rec.get("key"), str)
            and _usable_metrics(rec.get("metrics"))):
        return None, "without a run's key and metrics"
    return rec, None


def _usable_metrics(m: Any) -> bool:
    """Whether ``m`` has every field the tables read, of the right kind."""
    if not isinstance(m, dict) or m.get("status") not in ("ok", "unsettled", "diverged"):
        return False
    if not (m.get("t_diverged") is None or isinstance(m.get("t_diverged"), int | float)):
        return False
    for col in _columns():
        try:
            v = get(m, col.rsplit(".", 1)[0])
        except AttributeError:
            return False
        if v is not None and not (isinstance(v, list) and all(
                x is None or (isinstance(x, int | float) and not isinstance(x, bool))
                for x in v)):
            return False
    return True


def _set_aside(path: Path) -> None:
    for i in range(1, 1000):
        aside = path.with_name(path.name + ".unreadable" + (f"-{i}" if i > 1 else ""))
        if not os.path.lexists(aside):
            os.rename(path, aside)
            return


def sweep(scenario: str, seeds: int, out: str | Path, fixed: dict[str, Any] | None = None,
          grid: dict[str, list[Any]] | None = None, jobs: int | None = None,
          engine: str = "auto", force: bool = False, quiet: bool = False,
          resume: bool = False, command: str = "", cluster: str | None = None
          ) -> dict[str, Any]:
    """Run ``scenario`` for seeds ``0 … seeds−1`` at every grid point; write ``out``.

    The runs go to ``jobs`` worker processes, or to a Dask cluster (``cluster``: ``"local"``
    or ``"tcp://HOST:PORT"``, `batch.cluster`); the tables do not depend on which. Each
    finished run is kept in `partial_dir` as it arrives; ``out`` appears, complete, only at
    the end. After an interruption ``resume=True`` runs only what is missing, after checking
    that the partial directory holds this same sweep. A run that fails (on every try) leaves
    ``out`` unwritten: the others stay kept, its error goes to ``failed.csv`` there, and a
    resume runs it again. Everything that can be checked (the values, the size, the output
    location, the cluster's address) is, before any run starts.
    """
    fixed, grid = dict(fixed or {}), dict(grid or {})
    if cluster is not None:
        check_address(cluster, jobs)
    if "seed" in fixed or "seed" in grid:
        given = [fixed["seed"]] if "seed" in fixed else grid["seed"]
        raise SweepError(f"--set seed = {', '.join(map(str, given))}: a sweep runs seeds 0 … "
                         "N−1, N given by --seeds (`teleobs run --seed` runs one seed)")
    check_size(seeds, grid)
    points = grid_points(fixed, grid)
    specs, hashes, first, resolved, files, needs = _specs(scenario, points, seeds, engine)
    fixed, grid = _normalised(fixed, grid, points, resolved)
    if cluster in (None, "local"):  # the runs share this machine's memory
        check_memory(needs, jobs)
    definition = finite_or_none({"scenario": scenario, "seeds": seeds, "fixed": fixed,
                                 "grid": grid, "engine": engine})
    with prepare_output(out, force, "sweep", command) as output:
        staging = partial_dir(output.real)
        fresh_staging = not os.path.lexists(staging) or force
        try:
            done = _open_staging(output, staging, _record(definition, hashes, files), first,
                                 resume, force, command, {s.key for _, s in specs})
        except OSError as exc:
            raise OutputError(f"{output.where}: cannot write {str(staging)!r}: {why(exc)}"
                              ) from None
        finished = False
        try:
            with connect(cluster, jobs, quiet, warm=engine != "reference") as workers:
                result = _run_and_write(output, staging, specs, resolved, definition, grid,
                                        done, jobs, quiet, workers)
            finished = True
        except ClusterError:
            if fresh_staging and not any((staging / "runs").glob("*.json")):
                shutil.rmtree(staging, ignore_errors=True)  # nothing ran: nothing to resume
            raise
        except ClusterLost as exc:
            kept = len(list((staging / "runs").glob("*.json")))
            raise ClusterLost(f"{exc}; {kept} of {len(specs)} runs are kept in "
                              f"{str(staging)!r}; the same command with --resume finishes "
                              "the sweep") from None
        except KeyboardInterrupt:
            kept = len(list((staging / "runs").glob("*.json")))
            if kept == 0 and fresh_staging:  # nothing ran yet: nothing to resume
                shutil.rmtree(staging, ignore_errors=True)
                raise
            raise Interrupted(f"interrupted: {kept} of {len(specs)} runs kept in "
                              f"{str(staging)!r}; the same command with --resume finishes the "
                              "sweep") from None
        finally:
            if not finished:  # kept for --resume: which then needs no proof this one ended
                release_lock(staging)
        try:
            output.commit()
        finally:
            if output.result is not None:  # in place, or kept under another name
                shutil.rmtree(staging, ignore_errors=True)
    return result


def _run_and_write(output: Output, staging: Path, specs: list[tuple[int, RunSpec]],
                   points: list[dict[str, Any]], definition: dict[str, Any],
                   grid: dict[str, list[Any]], done: dict[str, dict[str, Any]],
                   jobs: int | None, quiet: bool, cluster: Cluster | None
                   ) -> dict[str, Any]:
    """Run what DIR.partial does not hold, then write the tables into the output."""
    todo = [s for _, s in specs if s.key not in done]

    def keep(res: RunResult) -> None:
        try:
            write_atomically(_run_file(staging, res.spec.key), json.dumps(finite_or_none(
                {"key": res.spec.key, "metrics": res.metrics, "seconds": res.seconds})))
        except OSError as exc:
            raise OutputError(f"{output.where}: cannot keep a finished run in "
                              f"{str(staging)!r}: {why(exc)}") from None

    start = time.perf_counter()
    try:
        fresh = run_all(todo, jobs, None if quiet else ProgressBar("sweep"), keep,
                        cluster=cluster)
    except RunsFailed as exc:
        _record_failures(staging, todo, exc)
        kept = len(list((staging / "runs").glob("*.json")))
        raise RunsFailed(exc.failures, len(todo), exc.results,
                         f"; {kept} of {len(specs)} runs are kept in {str(staging)!r} and the "
                         "errors in failed.csv there; the same command with --resume runs the "
                         "failed ones again") from None
    seconds = time.perf_counter() - start
    metrics = {k: r["metrics"] for k, r in done.items()}
    metrics.update({k: r.metrics for k, r in fresh.items()})
    run_rows, summary_rows = _tables(specs, points, list(grid), metrics)
    summary_md = _summary_md(summary_rows, list(grid))
    with output.writing() as tmp:
        (tmp / "runs.csv").write_text(to_csv(run_rows))
        (tmp / "summary.csv").write_text(to_csv(summary_rows))
        (tmp / "summary.md").write_text(summary_md)
        (tmp / "sweep.json").write_text(json.dumps(finite_or_none({
            **definition, "runs": len(specs), "resumed": len(done),
            "seconds": round(seconds, 3),
            "workers": cluster.describe() if cluster else _processes(_pool_size(jobs, todo))}),
            indent=2) + "\n")
    return {"runs": len(specs), "points": len(points), "seconds": seconds,
            "resumed": len(done), "summary": summary_rows, "summary_md": summary_md}


def _pool_size(jobs: int | None, todo: list[RunSpec]) -> int:
    return min(jobs or available_cores(), max(len(todo), 1))


def _processes(n: int) -> str:
    return f"{n} process{'' if n == 1 else 'es'}"


def _record_failures(staging: Path, todo: list[RunSpec], exc: RunsFailed) -> None:
    """``DIR.partial/failed.csv``: each failed run's key, command and error."""
    rows = [{"key": s.key, "command": s.command(), "error": exc.failures[s.key]}
            for s in todo if s.key in exc.failures]
    write_atomically(staging / "failed.csv", to_csv(rows))


def _grid_value(value: Any) -> str:
    """A grid value in a table: text as it is, anything else as JSON (``[1.5, 1.0]``)."""
    return value if isinstance(value, str) else json.dumps(value)


def _tables(specs: list[tuple[int, RunSpec]], points: list[dict[str, Any]], gkeys: list[str],
            metrics: dict[str, dict[str, Any]]) -> tuple[list[dict], list[dict]]:
    """A row per run and a row per grid point (mean and 95% interval over seeds)."""
    cols = _columns()
    run_rows, summary_rows = [], []
    for i, spec in specs:
        m = metrics[spec.key]
        point = points[i]
        row = {"point": i, **{k: _grid_value(point.get(k)) for k in gkeys},
               "observer": spec.observer, "seed": spec.seed, "status": m["status"],
               "t_diverged": m["t_diverged"], **{c: _value(m, c) for c in cols},
               "command": spec.command()}
        run_rows.append(row)
    by_point: dict[int, list[dict[str, Any]]] = {}
    for i, s in specs:
        by_point.setdefault(i, []).append(metrics[s.key])
    for i, point in enumerate(points):
        ms = by_point.get(i, [])
        row = {"point": i, **{k: _grid_value(point.get(k)) for k in gkeys}, "runs": len(ms),
               "ok": sum(m["status"] == "ok" for m in ms),
               "unsettled": sum(m["status"] == "unsettled" for m in ms),
               "diverged": sum(m["status"] == "diverged" for m in ms)}
        for c in cols:
            path, axis = c.rsplit(".", 1)
            summary = summarise(ms, path)
            mean, half = summary.mean, summary.half_width
            a = int(axis) - 1
            if mean is not None and a < len(mean):
                row[f"{c}.mean"] = mean[a]
                row[f"{c}.ci95"] = half[a] if half else None
            else:
                row[f"{c}.mean"] = None
                row[f"{c}.ci95"] = None
        summary_rows.append(row)
    return run_rows, summary_rows


def _summary_md(rows: list[dict[str, Any]], gkeys: list[str]) -> str:
    head = ["point", *gkeys, "runs", "ok / unsettled / diverged",
            "force tracking (N)", "f_h − f̂_h (N)", "f_e − f̂_e (N)", "Z_m − Z_s (mm)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def pair(row: dict[str, Any], name: str, scale: float = 1.0) -> str:
        parts = []
        for a in (1, 2):
            m, h = row[f"{name}.second_half.{a}.mean"], row[f"{name}.second_half.{a}.ci95"]
            parts.append("–" if m is None else f"{m * scale:.3g} ± {(h or 0) * scale:.2g}")
        return ", ".join(parts)

    for r in rows:
        cells = [str(r["point"]), *(r[k] for k in gkeys), str(r["runs"]),
                 f"{r['ok']} / {r['unsettled']} / {r['diverged']}",
                 pair(r, "force_tracking_rms"), pair(r, "f_h_estimation_rms"),
                 pair(r, "f_e_estimation_rms"), pair(r, "position_tracking_rms", 1e3)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


__all__ = ["MAX_RUNS", "SweepError", "check_size", "grid_points", "partial_dir", "sweep"]
