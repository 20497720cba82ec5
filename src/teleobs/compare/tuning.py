"""The two tunings of `teleobs compare`: as published, and matched delay.

*As published* is each observer's scenario defaults (the paper's gains for ``eaob`` and
``nicosia``, the literature's for the others). *Matched delay* scales the observer's one tuning
scalar, its class's ``speed(sc, s)`` (the overrides for a factor ``s``; ``s = 1`` is as
published), until the noise-free open-loop step's t50 (`openloop.t50`) is `TARGET` ± `TOLERANCE`:
a bracket by factors of 2 from ``s = 1``, then bisection of ``log s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..observers import OBSERVERS
from . import openloop

TARGET = 0.050  # s
TOLERANCE = 0.0005  # s: half the 1 ms, so the reported t50 is safely inside it
#: the calibration runs' length after the step (s): a t50 beyond it counts as too slow
WINDOW = 1.0
MAX_DOUBLINGS = 14
MAX_BISECTIONS = 40


def overrides(observer: str, s: float) -> dict[str, Any]:
    """The scenario overrides of ``observer`` at tuning factor ``s`` (on the open-loop base)."""
    return OBSERVERS[observer].speed(openloop.base_scenario(observer), s)


def step_t50(observer: str, s: float, duration: float | None = None) -> float:
    """The noise-free open-loop step's t50 at factor ``s`` (NaN: not within the run, or the run
    diverged)."""
    r = openloop.run("step", observer, overrides(observer, s),
                     duration=duration or openloop.T_STEP + WINDOW)
    return openloop.t50(r) if r.status == "ok" else math.nan


@dataclass(frozen=True)
class Calibration:
    """A matched-delay factor: ``scale`` with its step ``t50`` (s), the ``runs`` it took, and
    ``reason`` empty when |t50 − `TARGET`| < `TOLERANCE`, else why not."""

    observer: str
    scale: float
    t50: float
    runs: int
    reason: str = ""

    @property
    def matched(self) -> bool:
        return not self.reason


def _still(t: float, s: float) -> str:
    if not math.isfinite(t):
        return (f"the step never reaches half the step (or the run diverges) at {s:g}× its "
                "published tuning")
    return f"t50 still {t * 1e3:.1f} ms at {s:g}× its published tuning"


def calibrate(observer: str) -> Calibration:
    """Bisect ``observer``'s factor until its step t50 is `TARGET` (module docstring)."""
    runs = 0

    def slow(s: float) -> float:  # t50, a missing one as +inf (too slow or broken)
        nonlocal runs
        runs += 1
        v = step_t50(observer, s)
        return v if math.isfinite(v) else math.inf

    lo_s = hi_s = 1.0
    t = slow(1.0)
    if abs(t - TARGET) < TOLERANCE:
        return Calibration(observer, 1.0, t, runs)
    # bracket: hi_s is fast enough (t50 <= TARGET), lo_s too slow
    if t > TARGET:
        for _ in range(MAX_DOUBLINGS):
            lo_s, hi_s = hi_s, hi_s * 2.0
            t = slow(hi_s)
            if t <= TARGET:
                break
        else:
            return Calibration(observer, hi_s, t, runs, _still(t, hi_s))
    else:
        for _ in range(MAX_DOUBLINGS):
            hi_s, lo_s = lo_s, lo_s / 2.0
            t = slow(lo_s)
            if t > TARGET:
                break
        else:
            return Calibration(observer, lo_s, t, runs, _still(t, lo_s))
    best = (math.inf, hi_s, math.nan)
    for _ in range(MAX_BISECTIONS):
        mid = math.sqrt(lo_s * hi_s)
        t = slow(mid)
        if abs(t - TARGET) < best[0]:
            best = (abs(t - TARGET), mid, t)
        if abs(t - TARGET) < TOLERANCE:
            return Calibration(observer, mid, t, runs)
        if t > TARGET:
            lo_s = mid
        else:
            hi_s = mid
    _, s, t = best
    return Calibration(observer, s, t, runs, f"no factor between {lo_s:.6g} and {hi_s:.6g} "
                       f"gives t50 within {TOLERANCE * 1e3:g} ms of {TARGET * 1e3:g} ms "
                       "(t50 jumps there)")


__all__ = ["Calibration", "TARGET", "TOLERANCE", "calibrate", "overrides", "step_t50"]
