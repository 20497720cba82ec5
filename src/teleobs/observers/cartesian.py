r"""From joint torques to end-effector forces: the map every observer that estimates joint torques
shares (``nicosia``, ``eso``, ``momentum``, ``sta``; the EAOB and its unscented form estimate
``f`` itself, the *native* map). Keys ``cartesian.map``, ``cartesian.singular_threshold``,
``cartesian.damping``.

``f`` solves ``Jᵀ f = τ`` (``J`` (m, n); for m < n in the least-squares sense):

``"dls"`` (default)
    damped least squares, ``f = (J Jᵀ + λ² I)⁻¹ J τ``, with the variable damping of Nakamura and
    Hanafusa (1986): ``λ² = λ_max² (1 − (σ_min / ε)²)`` while the smallest singular value
    ``σ_min`` of ``J`` is below ``ε`` (``singular_threshold``, m), ``λ = 0`` (the exact inverse)
    elsewhere; ``λ_max`` is ``damping`` (m). The paper starts both arms at ``q = 0``, where
    ``det J = l1 l2 sin q2 = 0``: there the damping decides the estimate. How much damping a
    run used is in its ``metrics.json`` (`regularisation`).
``"exact"``
    ``J⁻ᵀ τ`` (the pseudo-inverse for m < n) at every configuration: at an exactly singular
    ``J`` the estimate is not finite and the run stops as diverged.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._jit import njit
from ..model import driver_for
from ..model.planar2r_kernels import jacobian

#: the maps of `cartesian.map` (the EAOB's own is "native")
MAPS = ("dls", "exact")


@njit
def damping_squared(sigma_min, threshold, damping):
    """``λ²`` of the variable damping at ``σ_min`` (module docstring); 0 off the threshold."""
    if damping > 0.0 and sigma_min < threshold:
        return damping ** 2 * (1.0 - (sigma_min / threshold) ** 2)
    return 0.0


@njit
def smallest_singular_value(jac):
    """``σ_min`` of ``J`` (m, n), m ≤ n: from the eigenvalues of ``J Jᵀ``."""
    return math.sqrt(max(np.linalg.eigvalsh(jac @ jac.T)[0], 0.0))


@njit
def damping_along(model, q_hat, m, threshold, damping, sigma, lam2):
    """``σ_min(J(q̂_k))`` and ``λ²`` into ``sigma``, ``lam2`` (steps,) for each row of
    ``q_hat``."""
    J = np.empty((m, q_hat.shape[1]))
    for k in range(q_hat.shape[0]):
        jacobian(model, q_hat[k], J)
        sigma[k] = smallest_singular_value(J)
        lam2[k] = damping_squared(sigma[k], threshold, damping)


@njit
def damped_inverse_transpose(jac, b, threshold, damping, out):
    """Solve ``Jᵀ f = b`` for ``f`` into ``out`` (``J`` (m, n); for m < n in the
    least-squares sense), damped near singularities (module docstring); σ_min from the
    eigenvalues of ``J Jᵀ``."""
    m = jac.shape[0]
    JJt = jac @ jac.T
    sigma_min = smallest_singular_value(jac)
    lam2 = damping_squared(sigma_min, threshold, damping)
    if lam2 == 0.0:
        if sigma_min > 0.0 and m == jac.shape[1]:
            out[:] = np.linalg.solve(jac.T, b)
        elif sigma_min > 0.0:
            # m < n: the least-squares f of Jᵀ f = b (the pseudo-inverse of Jᵀ)
            out[:] = np.linalg.solve(JJt, jac @ b)
        else:
            out[:] = np.nan
        return
    # (J Jᵀ + λ² I) f = J b
    out[:] = np.linalg.solve(JJt + lam2 * np.eye(m), jac @ b)


def map_settings(cfg: Any) -> dict[str, float]:
    """The ``singular_threshold`` and ``damping`` (m) a scenario's ``cartesian`` section gives
    the observers' settings: ``"exact"`` is no damping."""
    damping = 0.0 if cfg.map == "exact" else float(cfg.damping)
    return {"singular_threshold": float(cfg.singular_threshold), "damping": damping}


def regularisation(model: Any, q_hat: np.ndarray, threshold: float,
                   damping: float) -> dict[str, float | None]:
    """How much the map was damped along a run, from the estimated positions ``q_hat``
    (steps, n) it was evaluated at: the smallest ``σ_min(J)`` (m), the share of samples
    damped and the largest ``λ`` (m) used."""
    if not len(q_hat):
        return {"sigma_min": None, "damped_share": None, "max_lambda": None}
    q = np.ascontiguousarray(q_hat, dtype=float)
    sig, lam2 = np.empty(len(q)), np.empty(len(q))
    driver_for(damping_along, model)(model.params, q, model.n_task, float(threshold),
                                     float(damping), sig, lam2)
    return {"sigma_min": float(sig.min()), "damped_share": float(np.mean(lam2 > 0.0)),
            "max_lambda": float(math.sqrt(lam2.max()))}


__all__ = ["MAPS", "damped_inverse_transpose", "damping_along", "damping_squared",
           "map_settings", "regularisation", "smallest_singular_value"]
