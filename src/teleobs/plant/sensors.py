"""Joint position sensor ``y = q + η``, ``η ~ N(0, σ² I)`` (17b), with encoder faults.

Inputs: true ``q`` (rad), a seeded ``numpy.random.Generator`` for the noise and another for the
faults. Outputs: ``y`` (rad), (n,); a missing sample is all NaN. One sample, in order:

1. noise ``y = q + σ n`` (``n`` standard normal; a zero variance draws nothing);
2. outliers: joint ``j`` is replaced by ``q_j + outlier_scale·σ`` or ``q_j − outlier_scale·σ``
   with probability ``outlier_probability`` (half each);
3. quantisation: ``y`` rounded to the nearest multiple of ``resolution``;
4. dropout: with probability ``dropout`` the whole sample is missing and arrives as NaN, as
   many robot drivers deliver it; observers treat any non-finite sample as missing.

Faults draw ``n + 1`` uniforms a sample (``[dropout, outlier_1 … outlier_n]``) from their own
generator, and only when a fault probability is non-zero: switching faults on leaves the
noise sequence unchanged, and fault-free runs consume no fault draws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._types import Vector


@dataclass(frozen=True, slots=True)
class PositionSensor:
    """Gaussian encoder noise of variance ``noise_variance`` (rad²) per sample and joint, and
    the faults of the module docstring (probabilities per sample; ``outlier_scale`` in σ;
    ``resolution`` in rad, 0 for none)."""

    noise_variance: float = 0.0
    dropout: float = 0.0
    outlier_probability: float = 0.0
    outlier_scale: float = 100.0
    resolution: float = 0.0

    @property
    def faulty(self) -> bool:
        """Whether samples draw fault uniforms."""
        return self.dropout > 0.0 or self.outlier_probability > 0.0

    def measure(self, q: Vector, rng: np.random.Generator,
                fault_rng: np.random.Generator | None = None) -> Vector:
        """One sample of ``y`` (module docstring)."""
        sigma = math.sqrt(self.noise_variance)
        y = q + sigma * rng.standard_normal(q.size) if sigma > 0.0 else q.copy()
        u = None
        if self.faulty:
            if fault_rng is None:
                raise ValueError("a sensor with faults needs a fault generator")
            u = fault_rng.random(q.size + 1)
            p = self.outlier_probability
            for j in range(q.size):
                if u[1 + j] < p:
                    offset = self.outlier_scale * sigma
                    y[j] = q[j] + (offset if u[1 + j] < 0.5 * p else -offset)
        if self.resolution > 0.0:
            # round half up, the same in both engines (np.round rounds half to even)
            y = self.resolution * np.floor(y / self.resolution + 0.5)
        if u is not None and u[0] < self.dropout:
            y[:] = np.nan
        return y


__all__ = ["PositionSensor"]
