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
import shutil
import time
from pathlib import Path
from typing import Any

from .._files import Interrupted, OutputError, atomic_dir, to_csv, write_atomically
from ..metrics import ERRORS, finite_or_none
from ..scenarios import load_scenario
from .jobs import ProgressBar, RunResult, RunSpec, run_all
from .stats import get, summarise

WINDOWS = ("whole", "second_half")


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


def _open_staging(staging: Path, definition: dict[str, Any], resume: bool,
                  force: bool) -> dict[str, dict[str, Any]]:
    """Prepare ``staging``; return the runs it already holds (``--resume``), by key."""
    text = json.dumps(definition, sort_keys=True)
    done: dict[str, dict[str, Any]] = {}
    if staging.exists():
        if resume:
            kept = (staging / "definition.json").read_text() if (
                staging / "definition.json").is_file() else ""
            if kept != text:
                raise OutputError(f"{str(staging)!r} holds a different sweep; --force starts "
                                  "this one afresh")
            for f in sorted((staging / "runs").glob("*.json")):
                try:
                    rec = json.loads(f.read_text())
                    done[rec["key"]] = rec
                except (json.JSONDecodeError, KeyError):
                    f.unlink()  # cut off mid-write: run it again
            return done
        if not force:
            raise OutputError(f"{str(staging)!r} holds an interrupted sweep: --resume finishes "
                              "it, --force starts again")
        shutil.rmtree(staging)
    (staging / "runs").mkdir(parents=True)
    write_atomically(staging / "definition.json", text)
    return done


def sweep(scenario: str, seeds: int, out: Path, fixed: dict[str, Any] | None = None,
          grid: dict[str, list[Any]] | None = None, jobs: int | None = None,
          engine: str = "fast", force: bool = False, quiet: bool = False,
          resume: bool = False) -> dict[str, Any]:
    """Run ``scenario`` for seeds ``0 … seeds−1`` at every grid point; write ``out``.

    Each finished run is kept in `partial_dir` as it arrives; ``out`` appears, complete, only
    at the end. After an interruption ``resume=True`` runs only what is missing.
    """
    if out.exists() and not force:
        raise OutputError(f"--out {str(out)!r} already exists (use --force to replace it)")
    fixed, grid = dict(fixed or {}), dict(grid or {})
    points = grid_points(fixed, grid)
    specs: list[tuple[int, RunSpec]] = []
    for i, point in enumerate(points):
        # validate every point before any run starts
        obs = load_scenario(scenario, point).observer
        changes = tuple((k, v) for k, v in point.items() if k not in ("observer", "seed"))
        for seed in range(seeds):
            specs.append((i, RunSpec(scenario, obs, seed, changes, engine=engine)))
    staging = partial_dir(out)
    definition = finite_or_none({"scenario": scenario, "seeds": seeds, "fixed": fixed,
                                 "grid": grid, "engine": engine})
    done = _open_staging(staging, definition, resume, force)
    todo = [s for _, s in specs if s.key not in done]

    def keep(res: RunResult) -> None:
        write_atomically(_run_file(staging, res.spec.key), json.dumps(finite_or_none(
            {"key": res.spec.key, "metrics": res.metrics, "seconds": res.seconds})))

    start = time.perf_counter()
    try:
        fresh = run_all(todo, jobs, None if quiet else ProgressBar("sweep"), keep)
    except KeyboardInterrupt:
        kept = len(list((staging / "runs").glob("*.json")))
        raise Interrupted(f"interrupted: {kept} of {len(specs)} runs kept in {str(staging)!r}; "
                          "the same command with --resume finishes the sweep") from None
    seconds = time.perf_counter() - start
    metrics = {k: r["metrics"] for k, r in done.items()}
    metrics.update({k: r.metrics for k, r in fresh.items()})
    cols = _columns()
    gkeys = list(grid)
    run_rows, summary_rows = [], []
    for i, spec in specs:
        m = metrics[spec.key]
        point = points[i]
        row = {"point": i, **{k: json.dumps(point.get(k)) for k in gkeys},
               "observer": spec.observer, "seed": spec.seed, "status": m["status"],
               "t_diverged": m["t_diverged"], **{c: _value(m, c) for c in cols},
               "command": spec.command()}
        run_rows.append(row)
    for i, point in enumerate(points):
        ms = [metrics[s.key] for j, s in specs if j == i]
        row = {"point": i, **{k: json.dumps(point.get(k)) for k in gkeys}, "runs": len(ms),
               "ok": sum(m["status"] == "ok" for m in ms),
               "unsettled": sum(m["status"] == "unsettled" for m in ms),
               "diverged": sum(m["status"] == "diverged" for m in ms)}
        for c in cols:
            path, axis = c.rsplit(".", 1)
            s = summarise(ms, path)
            a = int(axis) - 1
            inside = s.mean is not None and a < len(s.mean)
            row[f"{c}.mean"] = s.mean[a] if inside else None
            row[f"{c}.ci95"] = s.half_width[a] if inside and s.half_width else None
        summary_rows.append(row)
    with atomic_dir(out, force) as tmp:
        (tmp / "runs.csv").write_text(to_csv(run_rows))
        (tmp / "summary.csv").write_text(to_csv(summary_rows))
        (tmp / "summary.md").write_text(_summary_md(summary_rows, gkeys))
        (tmp / "sweep.json").write_text(json.dumps(finite_or_none({
            **definition, "runs": len(specs), "resumed": len(done),
            "seconds": round(seconds, 3)}), indent=2) + "\n")
    shutil.rmtree(staging, ignore_errors=True)
    return {"runs": len(specs), "points": len(points), "seconds": seconds,
            "resumed": len(done), "summary": summary_rows}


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


__all__ = ["grid_points", "partial_dir", "sweep"]
