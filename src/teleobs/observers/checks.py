"""Conformance check every registered observer passes (``check_observer``).

It drives an observer through a short, excited run and checks the protocol of `observers.base`:
shapes never change, outputs are finite, the same inputs give bit-identical outputs, inputs and
states passed in are never mutated, the state returned can be fed back in, and a missing
(NaN) sample every seventh step is reported as `MISSING` and still gives finite outputs.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np

from .._types import Vector
from .base import MISSING, ForceEstimate, ForceObserver, Measurement


def _arrays(obj: object) -> list[np.ndarray]:
    if dataclasses.is_dataclass(obj):
        return [v for f in dataclasses.fields(obj)
                if isinstance(v := getattr(obj, f.name), np.ndarray)]
    return []


def check_observer(observer: ForceObserver, q0: Vector, dt: float, n_task: int, n_theta: int,
                   steps: int = 50, seed: int = 0) -> None:
    """Raise ``AssertionError`` naming the first broken rule of the observer protocol."""
    n = q0.size

    def run() -> list[ForceEstimate]:
        rng = np.random.default_rng(seed)
        state = observer.init(q0.copy(), np.zeros(n), 0.0)
        out = []
        for k in range(steps):
            y = q0 + 0.01 * np.sin(k * dt * 7.0) + 1e-4 * rng.standard_normal(n)
            if k % 7 == 3:
                y[:] = np.nan
            meas = Measurement(k * dt, y, np.sin(k * dt * np.arange(1, n + 1) * 3.0))
            kept_meas = copy.deepcopy(meas)
            kept_state = copy.deepcopy(state)
            new_state, est = observer.step(state, meas)
            for a, b in zip(_arrays(meas), _arrays(kept_meas), strict=True):
                assert np.array_equal(a, b, equal_nan=True), "step() mutated its Measurement"
            for a, b in zip(_arrays(state), _arrays(kept_state), strict=True):
                assert np.array_equal(a, b, equal_nan=True), "step() mutated the state passed in"
            assert isinstance(est, ForceEstimate), "step() must return a ForceEstimate"
            for name, size in (("q", n), ("v", n), ("a", n), ("f", n_task), ("theta", n_theta)):
                value = getattr(est, name)
                assert isinstance(value, np.ndarray) and value.shape == (size,), (
                    f"estimate.{name} must have shape ({size},), got {np.shape(value)}")
                assert np.all(np.isfinite(value)), f"estimate.{name} is not finite at step {k}"
            if k % 7 == 3:
                assert est.sample == MISSING, "a NaN sample must be reported as MISSING"
            out.append(est)
            state = new_state
        return out

    first, second = run(), run()
    for k, (a, b) in enumerate(zip(first, second, strict=True)):
        for name in ("q", "v", "a", "f", "theta"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), (
                f"estimate.{name} differs between two identical runs at step {k}")


__all__ = ["check_observer"]
