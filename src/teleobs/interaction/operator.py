"""The operator's force: a step through a critically damped second-order filter (4.3.1).

``f_h(t) = A (1 − e^{−ωt} (1 + ωt))`` per axis: the step response of ``ω² / (s + ω)²``. The paper
uses ``A = 2 N``, ``ω = 2 rad/s`` (``4 / (s² + 4s + 4)``). The equation is `forces.agent_force`'s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._types import Vector
from .forces import FILTERED_STEP, agent_force


@dataclass(frozen=True, slots=True)
class FilteredStep:
    """Amplitude ``amplitude`` (N, per axis), filter bandwidth ``bandwidth`` (rad/s)."""

    amplitude: Vector
    bandwidth: float

    kind = FILTERED_STEP

    @property
    def params(self) -> Vector:
        """``[ω, A…]`` (`forces.agent_force`)."""
        return np.array([self.bandwidth, *np.asarray(self.amplitude, dtype=float)])

    def force(self, t: float, z: Vector, zdot: Vector) -> Vector:
        """``f_h(t)``; independent of the end effector's motion."""
        out = np.empty(np.size(self.amplitude))
        # the force depends on time only
        agent_force(self.kind, self.params, float(t), out, out, out, out.size)
        return out


__all__ = ["FilteredStep"]
