"""The operator's force: a step through a critically damped second-order filter (4.3.1).

``f_h(t) = A (1 − e^{−ωt} (1 + ωt))`` per axis: the step response of ``ω² / (s + ω)²``. The paper
uses ``A = 2 N``, ``ω = 2 rad/s`` (``4 / (s² + 4s + 4)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._types import Vector


@dataclass(frozen=True, slots=True)
class FilteredStep:
    """Amplitude ``amplitude`` (N, per axis), filter bandwidth ``bandwidth`` (rad/s)."""

    amplitude: Vector
    bandwidth: float

    def force(self, t: float, z: Vector, zdot: Vector) -> Vector:
        """``f_h(t)``; independent of the end effector's motion."""
        wt = self.bandwidth * max(t, 0.0)
        return self.amplitude * (1.0 - math.exp(-wt) * (1.0 + wt))

    def profile(self, t: np.ndarray) -> np.ndarray:
        """``f_h`` at many times, (steps, m)."""
        wt = self.bandwidth * np.maximum(t, 0.0)
        return np.outer(1.0 - np.exp(-wt) * (1.0 + wt), self.amplitude)


__all__ = ["FilteredStep"]
