"""Small type aliases shared across the package.

Vectors are always 1-D ``(n,)`` float arrays; matrices ``(n, n)``; trajectories are time-major
``(steps, n)``. Nothing in teleobs returns column vectors or squeezes shapes.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]



def as_matrix(value: object) -> Matrix:
    """A diagonal (given as a vector) or a full matrix (given as rows), as an array."""
    arr = np.array(value, dtype=float)
    return np.diag(arr) if arr.ndim == 1 else arr


def check_shapes(owner: str, **arrays: tuple[Any, tuple[int, ...]]) -> None:
    """Raise ``ValueError`` (one line) for the first array whose shape is not the given one:
    the kernels take their sizes from the model and read arrays without bounds checks."""
    for name, (value, shape) in arrays.items():
        got = np.shape(value)
        if got != shape:
            raise ValueError(f"{owner}: {name} must have shape {shape}, got {got}")


__all__ = ["Matrix", "Vector", "as_matrix", "check_shapes"]
