"""`teleobs compare`: every observer on the same cases, as published and at matched delay.

The plan (`Plan`): each registered observer (`observers.OBSERVERS`) under two tunings
(`tuning`: ``published``, its scenario defaults, factor 1; ``matched``, its factor bisected
until the open-loop step's t50 is 50 ms), on

- the open-loop cases of `openloop` (the 2-DOF arm, one noise-free run for t50, overshoot and
  bias, then ``seeds`` runs with σ² = 1e-5 for RMSE and the noise's std);
- the closed-loop presets `CLOSED` (the whole teleoperator, `simulation.simulate`): f̂_e's
  and f̂_h's RMSE over the run and f̂_e's bias over the last second; a preset without random
  draws (no sensor noise or faults, an ideal channel) runs once, the others ``seeds`` times;
- the noise–delay front: each observer's factor bisected for the step t50s `FRONT` × 50 ms
  (within `FRONT_TOLERANCE`), each with ``seeds`` noisy step runs.

Intervals are 95% Student-t over the seeds (`batch.stats.summarise`). Seeds are ``0 … seeds−1``,
each run's noise from ``numpy.random.default_rng(seed)``: the tables never depend on ``jobs``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..batch.jobs import fork_map
from ..batch.stats import summarise
from ..batch.sweep import MAX_RUNS
from ..observers import OBSERVERS
from ..scenarios import Scenario, load_scenario
from ..simulation import simulate
from . import openloop, tuning

CLOSED: tuple[str, ...] = ("paper/nominal", "paper/noise", "paper/params", "paper/both",
                           "panda/payload")
TUNINGS = ("published", "matched")
#: the front's step t50s as multiples of `tuning.TARGET`
FRONT: tuple[float, ...] = (0.4, 0.6, 1.0, 1.6, 2.5, 4.0)
#: a closed-loop run's final window for the bias (s)
BIAS_WINDOW = 1.0
#: N: an open-loop error whose mean moves more than this across the settled window drifts
DRIFT_LIMIT = 0.02
#: a front point's t50 is within this fraction of its target
FRONT_TOLERANCE = 0.03
#: an open-loop step run whose t50 is beyond `tuning.WINDOW` is run again this long (s)
STEP_WINDOW = 6.0


@dataclass(frozen=True)
class Plan:
    """What a compare runs: observers, open-loop cases, closed-loop presets, seeds, the
    closed-loop runs' length (None: each preset's own) and whether the front is swept."""

    observers: tuple[str, ...] = tuple(OBSERVERS)
    open_cases: tuple[str, ...] = tuple(openloop.CASES)
    closed_cases: tuple[str, ...] = CLOSED
    seeds: int = 10
    closed_duration: float | None = None
    front: bool = True


def plan(seeds: int = 10, observers: Sequence[str] | None = None, quick: bool = False) -> Plan:
    """The full comparison, or a quick one (at most 2 seeds, 2 s closed-loop runs)."""
    obs = tuple(observers) if observers else tuple(OBSERVERS)
    unknown = [o for o in obs if o not in OBSERVERS]
    if unknown:
        raise ValueError(f"--observers: {unknown[0]!r} is not an observer "
                         f"({', '.join(OBSERVERS)})")
    twice = [o for i, o in enumerate(obs) if o in obs[:i]]
    if twice:
        raise ValueError(f"--observers: {twice[0]!r} is named twice")
    if seeds < 2:
        raise ValueError(f"--seeds = {seeds}: at least 2 are needed for an interval")
    if seeds > MAX_RUNS:
        raise ValueError(f"--seeds = {seeds}: more than the {MAX_RUNS} runs a study may hold")
    return Plan(observers=obs, seeds=min(seeds, 2) if quick else seeds,
                closed_duration=2.0 if quick else None)


def _calibrate(task: tuple[str, str, str, float, float, float]) -> tuning.Calibration:
    observer, preset, side, target, tolerance, start = task
    return tuning.calibrate(observer, preset, side, target, tolerance, start)


def _step(task: tuple[str, str, dict[str, Any]]) -> dict[str, Any]:
    """The noise-free open-loop step of one observer and tuning: t50 and overshoot."""
    observer, label, over = task
    r = openloop.run("step", observer, over, duration=openloop.T_STEP + tuning.WINDOW)
    if r.status == "ok" and not math.isfinite(openloop.t50(r)):  # slower: a longer run
        r = openloop.run("step", observer, over, duration=openloop.T_STEP + STEP_WINDOW)
    return {"observer": observer, "tuning": label, "status": r.status,
            "t50": openloop.t50(r) if r.status == "ok" else math.nan,
            "overshoot": openloop.overshoot(r) if r.status == "ok" else math.nan}


def open_duration(t50: float) -> float:
    """An open-loop run long enough for five time constants after the step and a 1 s window."""
    if not math.isfinite(t50):
        return openloop.T_STEP + STEP_WINDOW
    return max(openloop.DURATION, openloop.T_STEP + 5.0 * t50 / math.log(2.0) + 1.0)


def _open(task: tuple[str, str, str, float, dict[str, Any], float, int]) -> dict[str, Any]:
    """One open-loop case of one observer and tuning: its clean run and ``seeds`` noisy ones."""
    case, observer, label, scale, over, t50, seeds = task
    d = open_duration(t50)
    clean = openloop.run(case, observer, over, duration=d)
    noisy = [openloop.run(case, observer, over, seed=s, duration=d) for s in range(seeds)]
    m = openloop.measure(clean, t50, noisy, periodic=case != "step")
    return {"case": case, "observer": observer, "tuning": label, "scale": scale, "t50": t50,
            "max_abs": float(np.abs(clean.f_hat).max()) if clean.f_hat.size else math.nan,
            **m}


def random_draws(sc: Scenario) -> bool:
    """Whether a run of ``sc`` draws random numbers (sensor noise or faults, a lossy or
    jittery channel): only then do seeds differ."""
    s, ch = sc.sensor, sc.channel
    return (s.noise_variance > 0 or s.dropout > 0 or s.outlier_probability > 0
            or ch.loss > 0 or ch.jitter > 0 or ch.profile != "ideal")


def closed_scenario(preset: str, observer: str, over: dict[str, Any],
                    duration: float | None) -> Scenario:
    """``preset`` with ``observer`` and the tuning overrides ``over`` (empty: published)."""
    sc = load_scenario(preset, {"observer": observer, **over})
    return sc if duration is None else dataclasses.replace(sc, duration=duration)


def _closed(task: tuple[str, str, str, dict[str, Any], int, float | None]) -> dict[str, Any]:
    """One closed-loop run: status, engine, RMSE of f̂_e and f̂_h, f̂_e's final bias."""
    preset, observer, label, over, seed, duration = task
    sc = closed_scenario(preset, observer, over, duration)
    start = time.perf_counter()
    traj = simulate(sc, seed=seed)
    seconds = time.perf_counter() - start
    t = traj.t
    e_s, e_m = traj.f_e_hat - traj.f_e, traj.f_h_hat - traj.f_h
    last = t >= t[-1] - BIAS_WINDOW if t.size else t.astype(bool)
    done = traj.status != "diverged" and t.size > 0
    return {"case": preset, "observer": observer, "tuning": label,
            "seed": seed, "status": traj.status, "engine": traj.engine,
            "reason": traj.reason or "", "t_diverged": traj.t_diverged,
            "rmse": float(np.sqrt(np.mean(e_s ** 2))) if done else math.nan,
            "rmse_master": float(np.sqrt(np.mean(e_m ** 2))) if done else math.nan,
            "bias": float(np.abs(e_s[last].mean(axis=0)).max()) if done else math.nan,
            "seconds": seconds}


#: the scenario sections each observer reads (its tuning), besides dt, robot, model, cartesian
READS: dict[str, tuple[str, ...]] = {"eaob": ("eaob",), "eaob-ukf": ("eaob", "ukf"),
                                     "nicosia": ("nicosia",), "eso": ("eso",),
                                     "sta": ("sta",), "momentum": ("momentum",)}


def _reads(observer: str, sc: Scenario) -> tuple[str, ...]:
    names = READS.get(observer, tuple(n for n in ("eaob", "ukf", "nicosia", "eso", "sta",
                                                  "momentum", "cartesian")))
    if observer == "momentum" and sc.momentum.velocity_source != "difference":
        names = (*names, *READS[sc.momentum.velocity_source])
    return names


def _side_view(section: Any, side: str) -> Any:
    """A section as one side sees it: its ``master`` and ``slave`` parts both that side's."""
    if hasattr(section, "master") and hasattr(section, "slave"):
        mine = getattr(section, side)
        return dataclasses.replace(section, master=mine, slave=mine)
    return section


def calibration_key(observer: str, preset: str, side: str) -> str:
    """What a calibration depends on: the observer, and the open-loop scenario's dt, arm,
    model, map and the sections the observer reads (`READS`, as ``side`` sees them). Presets
    (and sides) that share these share one calibration: the step is symmetric in the side's
    sign up to the Coriolis terms of the estimate's transient velocity (the ESO's t50 differs
    by 1e-4 of itself between the sides)."""
    sc = openloop.base_scenario(observer, preset=preset)
    parts = [sc.dt, sc.robot, sc.model, sc.cartesian]
    parts += [_side_view(getattr(sc, name), side) for name in _reads(observer, sc)]
    return repr((observer, parts))


def _front_start(cal: tuning.Calibration) -> float:
    """Where a front point's bracket starts: the matched factor, or the published tuning
    when the matched one was not found (it may be where the runs diverge)."""
    return cal.scale if cal.matched else 1.0


Progress = Callable[[str, int, int], None]


def run(p: Plan, jobs: int | None = None, progress: Progress | None = None) -> dict[str, Any]:
    """Everything `Plan` asks for; the raw results, which `tables` summarises."""
    seconds: dict[str, float] = {}

    def phase(name: str, fn: Callable[[Any], Any], tasks: list[Any]) -> list[Any]:
        out: list[Any] = []
        began = time.perf_counter()

        def take(row: Any) -> None:
            out.append(row)
            if progress:
                progress(name, len(out), len(tasks))

        fork_map(fn, tasks, jobs, take)
        seconds[name] = time.perf_counter() - began
        return out

    presets = list(dict.fromkeys([openloop.PRESET, *p.closed_cases]))
    # compile (or load) every kernel here once: forked workers inherit them
    for o in p.observers:
        for pr in presets:
            openloop.run("step", o, duration=0.003, preset=pr)
            simulate(closed_scenario(pr, o, {}, 0.003))
    start = time.perf_counter()
    # one calibration per observer, side and distinct arm and tuning
    wanted = {(o, pr, side): calibration_key(o, pr, side) for o in p.observers
              for pr in presets for side in tuning.sides(o, pr)}
    unique = list(dict.fromkeys(wanted.values()))
    first = {key: task for task, key in reversed(list(wanted.items()))}
    found = phase("calibrate", _calibrate, [(*first[k], tuning.TARGET, tuning.TOLERANCE, 1.0)
                                             for k in unique])
    by_key = dict(zip(unique, found, strict=True))
    cals = {task: by_key[key] for task, key in wanted.items()}
    over: dict[tuple[str, str, str], dict[str, Any]] = {}
    for o in p.observers:
        for pr in presets:
            mine = {side: cals[(o, pr, side)] for side in tuning.sides(o, pr)}
            over[(o, pr, "published")] = {}
            over[(o, pr, "matched")] = tuning.matched(o, pr, mine)
    base = openloop.PRESET
    steps = phase("step", _step, [(o, lab, over[(o, base, lab)]) for o in p.observers
                                  for lab in TUNINGS])
    by_step = {(r["observer"], r["tuning"]): r for r in steps}
    front_cals: list[tuning.Calibration] = []
    if p.front:
        front_cals = phase("front t50", _calibrate, [
            (o, base, "slave", r * tuning.TARGET, FRONT_TOLERANCE * r * tuning.TARGET,
             _front_start(cals[(o, base, "slave")])) for o in p.observers for r in FRONT])
    scale = {(o, "published"): 1.0 for o in p.observers}
    scale.update({(o, "matched"): cals[(o, base, "slave")].scale for o in p.observers})
    open_tasks = [(c, o, lab, scale[(o, lab)], over[(o, base, lab)],
                   by_step[(o, lab)]["t50"], p.seeds)
                  for c in p.open_cases for o in p.observers for lab in TUNINGS]
    open_rows = phase("open loop", _open, open_tasks)
    front_rows = phase("front", _open, [
        ("step", c.observer, "front", c.scale, tuning.overrides(c.observer, c.scale), c.t50,
         p.seeds) for c in front_cals])
    for r, fc in zip(front_rows, front_cals, strict=True):
        r["matched"], r["calibration"] = fc.matched, fc.reason
    closed_tasks = []
    for c in p.closed_cases:
        seeds = p.seeds if random_draws(load_scenario(c)) else 1
        closed_tasks += [(c, o, lab, over[(o, c, lab)], s, p.closed_duration)
                         for o in p.observers for lab in TUNINGS for s in range(seeds)]
    closed_runs = phase("closed loop", _closed, closed_tasks)
    return {"plan": p, "calibrations": cals, "steps": by_step, "open": open_rows,
            "front": front_rows, "closed": closed_runs, "overrides": over,
            "seconds": time.perf_counter() - start, "phases": seconds}


def knob(observer: str) -> str:
    """What ``observer``'s tuning factor scales, from its ``speed`` docstring."""
    doc = " ".join((OBSERVERS[observer].speed.__doc__ or "").split())
    text = doc.split("tuning scalar", 1)[-1].lstrip(":, ")
    return text.split(" (")[0].split("; ")[0].split(", as")[0].rstrip(".").replace("``", "")


def _interval(values: list[float]) -> tuple[float, float, int]:
    """Mean, 95% half-width and count over the finite values (NaN, NaN, 0 when none)."""
    s = summarise([{"x": [v]} for v in values if math.isfinite(v)], "x")
    if s.mean is None or s.half_width is None:
        return math.nan, math.nan, 0
    return s.mean[0], s.half_width[0], s.n


def _open_status(r: dict[str, Any]) -> str:
    """``ok``, ``diverged`` (the noise-free run), ``diverged k/N`` (noisy runs), ``slow`` (no
    settled window in the run) or ``drifting`` (the noise-free error's mean moves by more than
    `DRIFT_LIMIT` across the settled window: no bias to speak of)."""
    if r["status"] != "ok":
        return r["status"]
    bad = sum(s != "ok" for s in r["noisy_status"])
    if bad:
        return f"diverged {bad}/{len(r['noisy_status'])}"
    if not r["window"]:
        return "slow"
    return "drifting" if r["drift"] > DRIFT_LIMIT else "ok"


def _closed_status(rs: list[dict[str, Any]]) -> str:
    """``ok``, or the count of each status (``diverged 3/10, ok 7/10``), with the earliest
    divergence's time when a run diverged."""
    counts: dict[str, int] = {}
    for r in rs:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    if set(counts) == {"ok"}:
        return "ok"
    text = ", ".join(f"{k} {v}/{len(rs)}" for k, v in sorted(counts.items()))
    times = [r["t_diverged"] for r in rs if r["status"] == "diverged"
             and r["t_diverged"] is not None]
    return text + (f" (from {min(times):.3g} s)" if times else "")


def _reason(rs: list[dict[str, Any]]) -> str:
    """The reason of the earliest divergence (or of the first unsettled run), else empty."""
    bad = sorted((r for r in rs if r["status"] == "diverged"),
                 key=lambda r: r["t_diverged"] or 0.0)
    bad = bad or [r for r in rs if r["status"] != "ok"]
    return bad[0]["reason"] if bad else ""


COLUMNS = ("case", "loop", "observer", "tuning", "scale", "scale_master", "t50_ms",
           "overshoot_pct", "bias_N", "drift_N", "error_N", "rmse_N", "rmse_ci_N", "noise_std_N",
           "noise_std_ci_N", "rmse_master_N", "rmse_master_ci_N", "max_abs_N", "runs", "engine",
           "status", "reason")


def _flag(status: str, cals: dict[str, tuning.Calibration]) -> str:
    """A matched row's status, with the sides whose calibration did not reach the target."""
    missed = [f"{side} not matched" for side, c in cals.items() if not c.matched]
    return status + ("; " + ", ".join(missed) if missed else "")


def tables(res: dict[str, Any]) -> tuple[list[dict[str, Any]], list[dict[str, Any]],
                                        list[dict[str, Any]]]:
    """``(compare rows, front rows, calibration rows)`` in the plan's order."""
    p: Plan = res["plan"]
    steps, cals = res["steps"], res["calibrations"]
    base = openloop.PRESET

    def side_cals(o: str, preset: str) -> dict[str, tuning.Calibration]:
        # by the side asked for (a shared calibration was run on one side, `calibration_key`)
        return {side: cals[(o, preset, side)] for side in ("master", "slave")
                if (o, preset, side) in cals}

    rows = []
    for r in res["open"]:
        step = steps[(r["observer"], r["tuning"])]
        rm, rh, _ = _interval(r["rmse"])
        nm, nh, _ = _interval(r["noise_std"])
        status = _open_status(r)
        if r["tuning"] == "matched":
            status = _flag(status, {"slave": cals[(r["observer"], base, "slave")]})
        rows.append({"case": r["case"], "loop": "open", "observer": r["observer"],
                     "tuning": r["tuning"], "scale": r["scale"], "scale_master": math.nan,
                     "t50_ms": 1e3 * step["t50"] if r["case"] == "step" else math.nan,
                     "overshoot_pct": 100 * step["overshoot"] if r["case"] == "step"
                     else math.nan, "bias_N": r["bias"], "drift_N": r["drift"],
                     "error_N": r["error"],
                     "rmse_N": rm, "rmse_ci_N": rh,
                     "noise_std_N": nm, "noise_std_ci_N": nh, "rmse_master_N": math.nan,
                     "rmse_master_ci_N": math.nan, "max_abs_N": r["max_abs"],
                     "runs": 1 + len(r["rmse"]), "engine": "reference",
                     "status": status, "reason": r["reason"]})
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in res["closed"]:
        groups.setdefault((r["case"], r["observer"], r["tuning"]), []).append(r)
    for c in p.closed_cases:
        for o in p.observers:
            for lab in TUNINGS:
                rs = sorted(groups.get((c, o, lab), []), key=lambda r: r["seed"])
                if not rs:
                    continue
                rm, rh, _ = _interval([r["rmse"] for r in rs])
                mm, mh, _ = _interval([r["rmse_master"] for r in rs])
                bm, _, _ = _interval([r["bias"] for r in rs])
                by_side = {side: k.scale for side, k in side_cals(o, c).items()}
                status = _closed_status(rs)
                if lab == "matched":
                    status = _flag(status, side_cals(o, c))
                rows.append({"case": c, "loop": "closed", "observer": o, "tuning": lab,
                             "scale": by_side["slave"] if lab == "matched" else 1.0,
                             "scale_master": (by_side.get("master", math.nan)
                                              if lab == "matched" else math.nan),
                             "t50_ms": math.nan, "overshoot_pct": math.nan, "bias_N": bm,
                             "drift_N": math.nan, "error_N": math.nan, "rmse_N": rm,
                             "rmse_ci_N": rh,
                             "noise_std_N": math.nan, "noise_std_ci_N": math.nan,
                             "rmse_master_N": mm, "rmse_master_ci_N": mh,
                             "max_abs_N": math.nan, "runs": len(rs),
                             "engine": "/".join(sorted({r["engine"] for r in rs})),
                             "status": status, "reason": _reason(rs)})
    front = []
    for r in sorted(res["front"], key=lambda r: (p.observers.index(r["observer"]),
                                                 r["scale"])):
        nm, nh, _ = _interval(r["noise_std"])
        status = _open_status(r)
        if not r["matched"]:
            status += f"; t50 off its target: {r['calibration']}"
        front.append({"observer": r["observer"], "scale": r["scale"],
                      "t50_ms": 1e3 * r["t50"], "noise_std_N": nm, "noise_std_ci_N": nh,
                      "bias_N": r["bias"], "runs": 1 + len(r["noise_std"]),
                      "status": status})
    table = []
    for (o, preset, side), c in cals.items():
        table.append({"observer": o, "preset": preset, "side": side, "knob": knob(o),
                      "published_t50_ms": 1e3 * c.first_t50, "scale": c.scale,
                      "t50_ms": 1e3 * c.t50, "runs": c.runs, "matched": c.matched,
                      "reason": c.reason})
    return rows, front, table


__all__ = ["CLOSED", "COLUMNS", "DRIFT_LIMIT", "FRONT", "Plan", "TUNINGS", "calibration_key",
           "closed_scenario", "knob", "open_duration", "plan", "random_draws", "run", "tables"]
