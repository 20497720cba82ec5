"""`teleobs compare`: every observer on the same cases, as published and at matched delay.

The plan (`Plan`): each registered observer (`observers.OBSERVERS`) under two tunings
(`tuning`: ``published``, its scenario defaults, factor 1; ``matched``, its factor bisected
until the open-loop step's t50 is 50 ms), on

- the open-loop cases of `openloop` (the 2-DOF arm, one noise-free run for t50, overshoot and
  bias, then ``seeds`` runs with σ² = 1e-5 for RMSE and the noise's std);
- the closed-loop presets `CLOSED` (the whole teleoperator, `simulation.simulate`): f̂_e's
  and f̂_h's RMSE over the run and f̂_e's bias over the last second; a preset without random
  draws (no sensor noise or faults, an ideal channel) runs once, the others ``seeds`` times;
- the noise–delay front: each observer's factor set for the step t50s `FRONT` × 50 ms (from
  the slope of log t50 against log factor between the two tunings), each with ``seeds`` noisy
  step runs.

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
    if seeds < 2:
        raise ValueError(f"--seeds = {seeds}: at least 2 are needed for an interval")
    return Plan(observers=obs, seeds=min(seeds, 2) if quick else seeds,
                closed_duration=2.0 if quick else None)


def _calibrate(observer: str) -> tuning.Calibration:
    return tuning.calibrate(observer)


def _step(task: tuple[str, str, float]) -> dict[str, Any]:
    """The noise-free open-loop step of one observer at one factor: t50 and overshoot."""
    observer, label, scale = task
    over = tuning.overrides(observer, scale)
    r = openloop.run("step", observer, over, duration=openloop.T_STEP + tuning.WINDOW)
    if r.status == "ok" and not math.isfinite(openloop.t50(r)):  # slower: a longer run
        r = openloop.run("step", observer, over, duration=openloop.T_STEP + STEP_WINDOW)
    return {"observer": observer, "tuning": label, "scale": scale, "status": r.status,
            "t50": openloop.t50(r) if r.status == "ok" else math.nan,
            "overshoot": openloop.overshoot(r) if r.status == "ok" else math.nan}


def open_duration(t50: float) -> float:
    """An open-loop run long enough for five time constants after the step and a 1 s window."""
    if not math.isfinite(t50):
        return openloop.T_STEP + STEP_WINDOW
    return max(openloop.DURATION, openloop.T_STEP + 5.0 * t50 / math.log(2.0) + 1.0)


def _open(task: tuple[str, str, str, float, float, int]) -> dict[str, Any]:
    """One open-loop case of one observer and tuning: its clean run and ``seeds`` noisy ones."""
    case, observer, label, scale, t50, seeds = task
    over = tuning.overrides(observer, scale)
    d = open_duration(t50)
    clean = openloop.run(case, observer, over, duration=d)
    noisy = [openloop.run(case, observer, over, seed=s, duration=d) for s in range(seeds)]
    m = openloop.measure(clean, t50, noisy)
    return {"case": case, "observer": observer, "tuning": label, "scale": scale, "t50": t50,
            "max_abs": float(np.abs(clean.f_hat).max()) if clean.f_hat.size else math.nan,
            **m}


def random_draws(sc: Scenario) -> bool:
    """Whether a run of ``sc`` draws random numbers (sensor noise or faults, a lossy or
    jittery channel): only then do seeds differ."""
    s, ch = sc.sensor, sc.channel
    return (s.noise_variance > 0 or s.dropout > 0 or s.outlier_probability > 0
            or ch.loss > 0 or ch.jitter > 0 or ch.profile != "ideal")


def closed_scenario(preset: str, observer: str, scale: float,
                    duration: float | None) -> Scenario:
    """``preset`` with ``observer`` at factor ``scale`` of the preset's own tuning."""
    base = load_scenario(preset, {"observer": observer})
    sc = load_scenario(preset, {"observer": observer, **OBSERVERS[observer].speed(base, scale)})
    return sc if duration is None else dataclasses.replace(sc, duration=duration)


def _closed(task: tuple[str, str, str, float, int, float | None]) -> dict[str, Any]:
    """One closed-loop run: status, engine, RMSE of f̂_e and f̂_h, f̂_e's final bias."""
    preset, observer, label, scale, seed, duration = task
    sc = closed_scenario(preset, observer, scale, duration)
    start = time.perf_counter()
    traj = simulate(sc, seed=seed)
    seconds = time.perf_counter() - start
    t = traj.t
    e_s, e_m = traj.f_e_hat - traj.f_e, traj.f_h_hat - traj.f_h
    last = t >= t[-1] - BIAS_WINDOW if t.size else t.astype(bool)
    done = traj.status != "diverged" and t.size > 0
    return {"case": preset, "observer": observer, "tuning": label, "scale": scale,
            "seed": seed, "status": traj.status, "engine": traj.engine,
            "reason": traj.reason or "", "t_diverged": traj.t_diverged,
            "rmse": float(np.sqrt(np.mean(e_s ** 2))) if done else math.nan,
            "rmse_master": float(np.sqrt(np.mean(e_m ** 2))) if done else math.nan,
            "bias": float(np.abs(e_s[last].mean(axis=0)).max()) if done else math.nan,
            "seconds": seconds}


def front_scales(cal: tuning.Calibration, published: dict[str, Any]) -> list[float]:
    """The factors whose step t50 should be `FRONT` × 50 ms: t50 ∝ s^−γ with γ from the two
    tunings (γ = 1 when they coincide or the slope is not usable)."""
    s_m, t_m, t_p = cal.scale, cal.t50, float(published["t50"])
    gamma = 1.0
    if abs(math.log(s_m)) > 1e-6 and math.isfinite(t_p) and t_p > 0 and t_m > 0:
        g = math.log(t_p / t_m) / math.log(s_m)
        gamma = g if g > 0.05 else 1.0
    return [s_m * r ** (-1.0 / gamma) for r in FRONT]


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

    # compile (or load) every kernel here once: forked workers inherit them
    for o in p.observers:
        openloop.run("step", o, duration=0.01)
    start = time.perf_counter()
    cals = {c.observer: c for c in phase("calibrate", _calibrate, list(p.observers))}
    scales = {(o, "published"): 1.0 for o in p.observers}
    scales.update({(o, "matched"): cals[o].scale for o in p.observers})
    steps = phase("step", _step, [(o, lab, scales[(o, lab)]) for o in p.observers
                                  for lab in TUNINGS])
    by_step = {(r["observer"], r["tuning"]): r for r in steps}
    front_tasks = []
    if p.front:
        for o in p.observers:
            front_tasks += [(o, f"front{i}", s) for i, s in
                            enumerate(front_scales(cals[o], by_step[(o, "published")]))]
    front_steps = phase("front t50", _step, front_tasks) if front_tasks else []
    for r in front_steps:
        by_step[(r["observer"], r["tuning"])] = r
    open_tasks = [(c, o, lab, scales[(o, lab)], by_step[(o, lab)]["t50"], p.seeds)
                  for c in p.open_cases for o in p.observers for lab in TUNINGS]
    open_rows = phase("open loop", _open, open_tasks)
    front_rows = phase("front", _open, [("step", r["observer"], r["tuning"], r["scale"],
                                         r["t50"], p.seeds) for r in front_steps])
    closed_tasks = []
    for c in p.closed_cases:
        seeds = p.seeds if random_draws(load_scenario(c)) else 1
        closed_tasks += [(c, o, lab, scales[(o, lab)], s, p.closed_duration)
                         for o in p.observers for lab in TUNINGS for s in range(seeds)]
    for c in p.closed_cases:  # the compiled loop too, before the workers fork
        for o in p.observers:
            simulate(closed_scenario(c, o, 1.0, 0.003))
    closed_runs = phase("closed loop", _closed, closed_tasks)
    return {"plan": p, "calibrations": cals, "steps": by_step, "open": open_rows,
            "front": front_rows, "closed": closed_runs,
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
    if r["status"] != "ok":
        return r["status"]
    bad = sum(s != "ok" for s in r["noisy_status"])
    if bad:
        return f"diverged {bad}/{len(r['noisy_status'])}"
    return "ok" if math.isfinite(r["bias"]) else "slow"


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


COLUMNS = ("case", "loop", "observer", "tuning", "scale", "t50_ms", "overshoot_pct", "bias_N",
           "rmse_N", "rmse_ci_N", "noise_std_N", "noise_std_ci_N", "rmse_master_N",
           "rmse_master_ci_N", "max_abs_N", "runs", "engine", "status", "reason")


def tables(res: dict[str, Any]) -> tuple[list[dict[str, Any]], list[dict[str, Any]],
                                        list[dict[str, Any]]]:
    """``(compare rows, front rows, calibration rows)`` in the plan's order."""
    p: Plan = res["plan"]
    steps = res["steps"]
    rows = []
    for r in res["open"]:
        step = steps[(r["observer"], r["tuning"])]
        rm, rh, _ = _interval(r["rmse"])
        nm, nh, _ = _interval(r["noise_std"])
        is_step = r["case"] in ("step", "inertia")
        rows.append({"case": r["case"], "loop": "open", "observer": r["observer"],
                     "tuning": r["tuning"], "scale": r["scale"],
                     "t50_ms": 1e3 * step["t50"] if is_step else math.nan,
                     "overshoot_pct": 100 * step["overshoot"] if r["case"] == "step"
                     else math.nan, "bias_N": r["bias"], "rmse_N": rm, "rmse_ci_N": rh,
                     "noise_std_N": nm, "noise_std_ci_N": nh, "rmse_master_N": math.nan,
                     "rmse_master_ci_N": math.nan, "max_abs_N": r["max_abs"],
                     "runs": 1 + len(r["rmse"]), "engine": "reference",
                     "status": _open_status(r), "reason": r["reason"]})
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
                rows.append({"case": c, "loop": "closed", "observer": o, "tuning": lab,
                             "scale": rs[0]["scale"], "t50_ms": math.nan,
                             "overshoot_pct": math.nan, "bias_N": bm, "rmse_N": rm,
                             "rmse_ci_N": rh, "noise_std_N": math.nan,
                             "noise_std_ci_N": math.nan, "rmse_master_N": mm,
                             "rmse_master_ci_N": mh, "max_abs_N": math.nan, "runs": len(rs),
                             "engine": "/".join(sorted({r["engine"] for r in rs})),
                             "status": _closed_status(rs), "reason": _reason(rs)})
    front = []
    for r in sorted(res["front"], key=lambda r: (p.observers.index(r["observer"]),
                                                 r["scale"])):
        nm, nh, _ = _interval(r["noise_std"])
        front.append({"observer": r["observer"], "scale": r["scale"],
                      "t50_ms": 1e3 * r["t50"], "noise_std_N": nm, "noise_std_ci_N": nh,
                      "bias_N": r["bias"], "runs": 1 + len(r["noise_std"]),
                      "status": _open_status(r)})
    cals = []
    for o in p.observers:
        c = res["calibrations"][o]
        pub = steps[(o, "published")]["t50"]
        cals.append({"observer": o, "knob": knob(o),
                     "published_t50_ms": 1e3 * pub, "scale": c.scale, "t50_ms": 1e3 * c.t50,
                     "runs": c.runs, "matched": c.matched, "reason": c.reason})
    return rows, front, cals


__all__ = ["CLOSED", "COLUMNS", "FRONT", "Plan", "TUNINGS", "closed_scenario", "front_scales",
           "knob", "open_duration", "plan", "random_draws", "run", "tables"]
