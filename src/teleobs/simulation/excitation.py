r"""Theorem 1's excitation condition along a run: θ̂ is identifiable only while the θ columns of
the acceleration rows (19), ``F₂₄ = ∂a/∂θ = −M⁻¹ Y(q, v, a)`` (n, p), evaluated along the
estimates, excite every direction of θ::

    W(t) = ∫_{t−σ}^{t} F₂₄ᵀ F₂₄ dτ   (p, p),     excitation(t) = λ_min(W(t))

(the paper's ∫_t^{t+σ} taken over the trailing window, so that it is known at ``t``; before
``σ`` the window is the run so far), units (rad/s² per unit of θ)²·s. Derived after the run
from the recorded estimates and torques (row ``k``'s q̂, v̂, f̂, θ̂ and the torque held from
``t_k``), by one function whichever engine ran, for every observer (with the nominal θ of those
that do not estimate it: whether the run could have identified θ).
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from .._types import Matrix
from ..model import ManipulatorModel
from ..model.base import is_closed_form
from ..model.planar2r_kernels import force_rows


@njit(inline="always")
def _window_add(W, ring, k, A, col0, dt):
    """Sample ``k``'s ``dt F₂₄ᵀF₂₄`` (F₂₄ = ``A[:, col0:]``) into the window sum ``W``, the one
    it replaces (``ring`` holds the window's samples) out of it."""
    p = W.shape[0]
    slot = k % ring.shape[0]
    for i in range(p):
        for j in range(p):
            g = 0.0
            for r in range(A.shape[0]):
                g += A[r, col0 + i] * A[r, col0 + j]
            g *= dt
            W[i, j] += g - ring[slot, i, j]
            ring[slot, i, j] = g


@njit(inline="always")
def _smallest(W):
    """λ_min of the window sum; nan for a sum that overflowed (eigvalsh refuses it)."""
    S = 0.5 * (W + W.T)
    if not np.all(np.isfinite(S)):
        return np.nan
    return np.linalg.eigvalsh(S)[0]


@njit
def _excitation_closed_form(geo, q, v, f, theta, tau, sign, dt, w, out):
    """``out[k]`` ← λ_min of the window sum at sample ``k``, streaming: no array a sample but
    ``out`` (a run's memory is the record's, `scenarios.estimate_run`)."""
    n, m, p = q.shape[1], f.shape[1], theta.shape[1]
    x, a, A = np.empty(2 * n + m + p), np.empty(n), np.empty((n, 2 * n + m + p))
    ring, W = np.zeros((w, p, p)), np.zeros((p, p))
    for k in range(q.shape[0]):
        x[:n], x[n:2 * n], x[2 * n:2 * n + m], x[2 * n + m:] = q[k], v[k], f[k], theta[k]
        force_rows(geo, x, tau[k], sign, a, A)
        _window_add(W, ring, k, A, 2 * n + m, dt)
        out[k] = _smallest(W)


@njit
def _excitation_of_columns(columns, dt, w, out):
    ring = np.zeros((w, columns.shape[2], columns.shape[2]))
    W = np.zeros((columns.shape[2], columns.shape[2]))
    for k in range(columns.shape[0]):
        _window_add(W, ring, k, columns[k], 0, dt)
        out[k] = _smallest(W)


def _samples(window: float, dt: float, steps: int) -> int:
    """The window's samples, at most the run's: a longer ring changes nothing but its memory
    (it would never wrap)."""
    return max(round(min(window / dt, steps)), 1)


def theta_columns(model: ManipulatorModel, q: Matrix, v: Matrix, f: Matrix, theta: Matrix,
                  tau: Matrix, sign: float) -> np.ndarray:
    """``F₂₄`` (steps, n, p) at each row of the time-major ``q, v`` (steps, n), ``f``
    (steps, m), ``θ`` (steps, p) and ``τ`` (steps, n)."""
    n, m, p = model.nq, model.n_task, model.n_theta
    out = np.empty((len(q), n, p))
    for k in range(len(q)):
        d = model.force_dynamics_derivatives(q[k], v[k], tau[k], f[k], theta[k], sign)
        out[k] = d.da_dx[:, 2 * n + m:2 * n + m + p]
    return out


def excitation(columns: np.ndarray, dt: float, window: float) -> np.ndarray:
    """``λ_min(W)`` (steps,) of the trailing-window information integral of ``columns``
    (steps, n, p), window ``window`` s (its samples the nearest whole number, at least 1, at
    most the steps)."""
    out = np.empty(len(columns))
    _excitation_of_columns(np.ascontiguousarray(columns, dtype=float), float(dt),
                           _samples(window, dt, len(columns)), out)
    return out


def theta_excitation(model: ManipulatorModel, signals: dict[str, np.ndarray], dt: float,
                     window: float, out: np.ndarray | None = None) -> np.ndarray:
    """The record's ``theta_excitation`` (steps, 2), ``[master, slave]``, from its signals
    (the closed-form arm streamed, compiled; any other arm through `theta_columns`), into
    ``out`` if given (the run's own array: no second copy of a long run)."""
    if out is None:
        out = np.empty((len(signals["t"]), 2))
    for c, (side, force, sign) in enumerate((("m", "f_h_hat", 1.0), ("s", "f_e_hat", -1.0))):
        args = [np.ascontiguousarray(signals[name], dtype=float) for name in
                (f"q_{side}_hat", f"v_{side}_hat", force, f"theta_{side}_hat", f"tau_{side}")]
        if is_closed_form(model):
            _excitation_closed_form(np.asarray(model.params, dtype=float), *args, float(sign),
                                    float(dt), _samples(window, dt, len(out)), out[:, c])
        else:
            q, v, f, theta, tau = args
            out[:, c] = excitation(theta_columns(model, q, v, f, theta, tau, sign), dt, window)
    return out


__all__ = ["excitation", "theta_columns", "theta_excitation"]
