"""Joint position sensor ``y = q + η``, ``η ~ N(0, σ² I)`` (17b), with encoder faults.

Inputs: true ``q`` (rad), a seeded ``numpy.random.Generator`` for the noise and another for the
faults. Outputs: ``y`` (rad), (n,); a missing sample is all NaN. One sample, in order
(`sense`, the kernel both engines call):

1. noise ``y = q + σ n`` (``n`` standard normal; a zero variance draws nothing);
2. outliers: joint ``j`` is replaced by ``q_j + outlier_scale·σ`` or ``q_j − outlier_scale·σ``
   with probability ``outlier_probability`` (half each);
3. quantisation: ``y`` rounded to the nearest multiple of ``resolution`` (half up);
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

from .._jit import njit
from .._types import Vector


@njit(inline="always")
def sense(q, normals, uniforms, sigma, dropout, p_out, out_scale, resolution, faulty, out, n):
    """One sample of ``q`` into ``out`` (module docstring); ``normals`` (n,) standard normals
    (read only if ``σ > 0``), ``uniforms`` (n + 1,) (read only if ``faulty``)."""
    for i in range(n):
        yi = q[i] + sigma * normals[i] if sigma > 0.0 else q[i]
        if faulty and uniforms[1 + i] < p_out:
            off = out_scale * sigma
            yi = q[i] + (off if uniforms[1 + i] < 0.5 * p_out else -off)
        if resolution > 0.0:
            # np.floor stays a float (math.floor is an int64 in numba and overflows); half up
            # where np.round would round half to even
            yi = resolution * np.floor(yi / resolution + 0.5)
        out[i] = yi
    if faulty and uniforms[0] < dropout:
        for i in range(n):
            out[i] = np.nan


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

    @property
    def sigma(self) -> float:
        """The noise's standard deviation (rad)."""
        return math.sqrt(self.noise_variance)

    def draws(self, n: int, rng: np.random.Generator,
              fault_rng: np.random.Generator | None) -> tuple[Vector, Vector]:
        """The random numbers of one sample of ``n`` joints: ``(normals, uniforms)``, zeros
        (and nothing drawn) when not needed."""
        normals = rng.standard_normal(n) if self.sigma > 0.0 else np.zeros(n)
        if not self.faulty:
            return normals, np.zeros(n + 1)
        if fault_rng is None:
            raise ValueError("a sensor with faults needs a fault generator")
        return normals, fault_rng.random(n + 1)

    def measure(self, q: Vector, rng: np.random.Generator,
                fault_rng: np.random.Generator | None = None) -> Vector:
        """One sample of ``y`` (module docstring)."""
        normals, uniforms = self.draws(q.size, rng, fault_rng)
        out = np.empty(q.size)
        sense(np.ascontiguousarray(q, dtype=float), normals, uniforms, self.sigma, self.dropout,
              self.outlier_probability, self.outlier_scale, self.resolution, self.faulty, out,
              q.size)
        return out


__all__ = ["PositionSensor", "sense"]
