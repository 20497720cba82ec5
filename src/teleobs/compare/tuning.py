"""The two tunings of `teleobs compare`: as published, and matched delay.

*As published* is each preset's own observer tuning (the paper's gains for ``eaob`` and
``nicosia``, the literature's defaults for the others). *Matched delay* scales the observer's
one tuning scalar, its class's ``speed(sc, s)`` (the overrides for a factor ``s`` on the
preset's tuning; ``s = 1`` is as published), until the noise-free open-loop step
(`openloop.run`) on that preset's arm and tuning reaches half its height `TARGET` after it,
within `TOLERANCE`: a bracket by factors of `GROWTH` from ``s = 1``, then bisection of ``log s``. A
run that diverges counts as too fast (a larger factor is a faster observer). An observer
whose two sides have keys of their own (``….master.…``, ``….slave.…``) is calibrated on each
side (`matched`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..observers import OBSERVERS
from ..scenarios import load_scenario
from . import openloop

TARGET = 0.050  # s
TOLERANCE = 0.0005  # s: half the 1 ms, so the reported t50 is safely inside it
#: the calibration runs' length after the step (s): a t50 beyond it counts as too slow
WINDOW = 1.0
#: the bracket grows by this factor per run, at most `MAX_STEPS` times (4^20 ≈ 1e12)
GROWTH = 4.0
MAX_STEPS = 20
MAX_BISECTIONS = 40
#: `step_t50` of a run that diverged: faster than any target
DIVERGED = -math.inf


def overrides(observer: str, s: float, preset: str = openloop.PRESET) -> dict[str, Any]:
    """The scenario overrides of ``observer`` at tuning factor ``s`` on ``preset``'s tuning."""
    return OBSERVERS[observer].speed(load_scenario(preset, {"observer": observer}), s)


def step_t50(observer: str, s: float, duration: float | None = None,
             preset: str = openloop.PRESET, side: str = "slave") -> float:
    """The noise-free open-loop step's t50 at factor ``s``: NaN when it is not within the
    run, `DIVERGED` when the run diverged."""
    r = openloop.run("step", observer, overrides(observer, s, preset),
                     duration=duration or openloop.T_STEP + WINDOW, preset=preset, side=side)
    return openloop.t50(r) if r.status == "ok" else DIVERGED


@dataclass(frozen=True)
class Calibration:
    """A matched-delay factor of one side of one preset: ``scale`` with its step ``t50`` (s),
    the ``runs`` it took, and ``reason`` empty when |t50 − target| < tolerance, else why not."""

    observer: str
    scale: float
    t50: float
    runs: int
    reason: str = ""
    preset: str = openloop.PRESET
    side: str = "slave"
    #: the t50 at the factor the bracket started from (1: as published)
    first_t50: float = math.nan

    @property
    def matched(self) -> bool:
        return not self.reason


def _still(t: float, s: float) -> str:
    if t == DIVERGED:
        return f"the step's run diverges at {s:g}× its published tuning"
    if not math.isfinite(t):
        return f"the step never reaches half its height at {s:g}× its published tuning"
    return f"t50 still {t * 1e3:.1f} ms at {s:g}× its published tuning"


def calibrate(observer: str, preset: str = openloop.PRESET, side: str = "slave",
              target: float = TARGET, tolerance: float = TOLERANCE,
              start: float = 1.0) -> Calibration:
    """Bisect ``observer``'s factor until ``side``'s step t50 on ``preset`` is ``target``
    (module docstring), starting the bracket at ``start``."""
    runs = 0

    def t50_at(s: float) -> float:  # a missing t50 (too slow) as +inf
        nonlocal runs
        runs += 1
        v = step_t50(observer, s, preset=preset, side=side)
        return v if not math.isnan(v) else math.inf

    def done(s: float, t: float, reason: str = "") -> Calibration:
        # a diverged or missing t50 is stored as NaN (the reason says which)
        def known(v: float) -> float:
            return v if math.isfinite(v) else math.nan

        return Calibration(observer, s, known(t), runs, reason, preset, side, known(first))

    lo_s = hi_s = start
    t = first = t50_at(start)
    if abs(t - target) < tolerance:
        return done(start, t)
    # bracket: hi_s is fast enough (t50 <= target), lo_s too slow
    if t > target:
        for _ in range(MAX_STEPS):
            lo_s, hi_s = hi_s, hi_s * GROWTH
            t = t50_at(hi_s)
            if abs(t - target) < tolerance:
                return done(hi_s, t)
            if t <= target:
                break
        else:
            return done(hi_s, t, _still(t, hi_s))
    else:
        for _ in range(MAX_STEPS):
            hi_s, lo_s = lo_s, lo_s / GROWTH
            t = t50_at(lo_s)
            if abs(t - target) < tolerance:
                return done(lo_s, t)
            if t > target:
                break
        else:
            return done(lo_s, t, _still(t, lo_s))
    best = (math.inf, hi_s, math.nan)
    for _ in range(MAX_BISECTIONS):
        mid = math.sqrt(lo_s * hi_s)
        t = t50_at(mid)
        if abs(t - target) < best[0]:
            best = (abs(t - target), mid, t)
        if abs(t - target) < tolerance:
            return done(mid, t)
        if t > target:
            lo_s = mid
        else:
            hi_s = mid
    _, s, t = best
    return done(s, t, f"no factor between {lo_s:.6g} and {hi_s:.6g} gives t50 within "
                f"{tolerance * 1e3:g} ms of {target * 1e3:g} ms (t50 jumps there, or the "
                "runs diverge)")


def sides(observer: str, preset: str) -> tuple[str, ...]:
    """The sides ``observer``'s factor is calibrated on for ``preset``: both when its
    ``speed`` has keys of the master's own, else the slave alone (one key serves both)."""
    keys = overrides(observer, 1.0, preset)
    return ("master", "slave") if any(".master." in k for k in keys) else ("slave",)


def matched(observer: str, preset: str, cals: dict[str, Calibration]) -> dict[str, Any]:
    """The matched-delay overrides of ``observer`` on ``preset`` from its calibrations by
    side (`sides`): each side's keys at that side's factor."""
    slave = overrides(observer, cals["slave"].scale, preset)
    if "master" not in cals:
        return slave
    master = overrides(observer, cals["master"].scale, preset)
    out = {k: v for k, v in slave.items() if ".master." not in k}
    out.update({k: v for k, v in master.items() if ".master." in k})
    return out


__all__ = ["DIVERGED", "TARGET", "TOLERANCE", "Calibration", "calibrate", "matched",
           "overrides", "sides", "step_t50"]
