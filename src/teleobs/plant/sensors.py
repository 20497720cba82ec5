"""Joint position sensor ``y = q + η``, ``η ~ N(0, σ² I)`` (17b).

Inputs: true ``q`` (rad), a seeded ``numpy.random.Generator``. Outputs: ``y`` (rad), (n,).
A zero variance draws nothing, so noise-free runs consume no random numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._types import Vector


@dataclass(frozen=True, slots=True)
class PositionSensor:
    """Gaussian encoder noise of variance ``noise_variance`` (rad²) per sample and joint."""

    noise_variance: float = 0.0

    def measure(self, q: Vector, rng: np.random.Generator) -> Vector:
        """One sample of ``y = q + η``."""
        if self.noise_variance == 0.0:
            return q.copy()
        return q + math.sqrt(self.noise_variance) * rng.standard_normal(q.size)


__all__ = ["PositionSensor"]
