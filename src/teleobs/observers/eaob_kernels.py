r"""The EAOB's step (Sections 3.2, 4.2.1, eqs. (17)-(19)) as one compiled driver, used by the
readable `ExtendedActiveObserver` and by the compiled loop.

State layout ``x = [q (n) | v (n) | f (m) | θ (p) | f⁽¹⁾ … f⁽ˢ⁻¹⁾ (m each)]``, ``nx = 2n + S m +
p`` (the force chain of order ``S``, `force_chain`; ``S = 1`` the paper's). The driver calls the
model through ``force_rows`` (the closed-form arm's, `model.planar2r_kernels.force_rows`, when
compiled; a Pinocchio arm's in its Python twin, `_jit.python_twin`) and the filter through
`ekf_kernels`; the RK4 scheme is `plant.integrators`'.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from .._linalg import all_finite, symmetrise
from ..model.planar2r_kernels import N_TASK, N_THETA, NQ, force_rows
from ..plant.integrators import NODES, rk4_combine, rk4_point
from .base import MISSING, REJECTED, USED
from .ekf_kernels import (
    cov_derivative,
    factor_add_noise,
    factor_derivative,
    factor_product,
    joseph_correct,
    nis,
    outside_box,
    project_box,
    sqrt_commit,
    sqrt_innovation,
)
from .force_chain import chain_drift

#: `EaobSettings.discretisation` codes, in the order of `eaob.DISCRETISATIONS`
KALMAN_BUCY, CD_EKF, DISCRETE = 0, 1, 2


@njit
def eaob_work(n, nx):
    """The scratch arrays of `eaob_step` (allocate once a run, reuse every sample)."""
    # A's columns past θ (the force chain's derivatives) stay 0: the model writes only its own
    return (np.empty((4, nx)), np.empty((4, nx, nx)), np.empty(nx), np.empty((nx, nx)),
            np.empty(n), np.zeros((n, nx)), np.empty((nx, nx)), np.empty((nx, 2 * n)),
            np.empty((n, n)), np.empty(n), np.zeros((nx, nx)),
            # `project_box`'s, sized for any p ≤ nx
            np.empty(nx), np.empty((nx, nx)), np.empty(nx), np.empty(nx))


@njit
def eaob_step(model, x, P, dt, tau, y, sign, n, m, nx, order, Q, R_d, Rinv, disc, substeps,
              gate, lo, hi, work):
    """One EAOB step in place on ``x`` (nx,), ``P`` (nx, nx): predict over ``dt`` under the
    torque ``tau`` held, then use the sample ``y`` (n,); returns `USED`, `MISSING` (a
    non-finite entry: predict only) or `REJECTED` (NIS above ``gate``: predict only).

    ``disc``: `CD_EKF` (RK4 on ``ẋ = f``, ``Ṗ = F P + P Fᵀ + Q``, then a Joseph update with
    ``R_d = R / Ts``), `KALMAN_BUCY` ((18) with ``y`` held; the gate uses ``R_d``) or `DISCRETE`
    (``P⁻ = Φ P Φᵀ + Q``, ``R_d = R``). ``Rinv`` = ``R⁻¹`` (Kalman–Bucy). ``n`` joints,
    ``m`` force axes, ``nx`` states, ``order`` the force chain's ``S``; ``lo``, ``hi`` (p,)
    the bounds of θ̂ (``∓inf``: none), kept by `project_box` at the end of the step;
    ``work``: `eaob_work`.
    """
    kx, kp, xs, Ps, a, A, AP, K, L, r, zero, x0, Lf, rf, held = work
    nn = nx * nx
    kp2 = kp.reshape(4, nn)
    P1, Ps1 = P.reshape(nn), Ps.reshape(nn)
    sample = USED if all_finite(y, n) else MISSING
    kb = disc == KALMAN_BUCY
    if (kb and sample == USED and dt > 0.0 and gate < math.inf
            and nis(x, P, y, R_d, L, r, n) > gate):
        sample = REJECTED
    absorb = kb and sample == USED
    if dt > 0.0:
        Qi = zero if disc == DISCRETE else Q
        h = dt / substeps
        for _ in range(substeps):
            for s in range(4):
                if s == 0:
                    px, pP = x, P
                else:
                    rk4_point(x, kx[s - 1], NODES[s] * h, xs, nx)
                    rk4_point(P1, kp2[s - 1], NODES[s] * h, Ps1, nn)
                    px, pP = xs, Ps
                force_rows(model, px, tau, sign, a, A)
                cov_derivative(px, pP, a, A, Qi, absorb, y, Rinv, n, nx, kx[s], kp[s], AP)
                chain_drift(px, pP, kx[s], kp[s], n, m, nx, order)
            rk4_combine(x, kx, h, nx)
            rk4_combine(P1, kp2, h, nn)
        symmetrise(P, nx)
        if disc == DISCRETE:
            for i in range(nx):
                for k in range(nx):
                    P[i, k] = P[i, k] + Q[i, k]
    if not kb:
        if sample == USED and gate < math.inf and nis(x, P, y, R_d, L, r, n) > gate:
            sample = REJECTED
        if sample == USED:
            joseph_correct(x, P, y, R_d, K, L, AP, r, n, nx)
    # θ̂ kept in its box (eaob.theta_min, theta_max) at the end of the step (Kalman–Bucy's
    # stages absorb y inside the prediction: within a sample they may see θ̂ outside it)
    if outside_box(x, lo, hi, 2 * n + m):
        project_box(x, P, lo, hi, 2 * n + m, nx, x0, Lf, rf, held)
    return sample


_NX = 2 * NQ + N_TASK + N_THETA


@njit
def eaob_step_closed_form(geo, x, P, dt, tau, y, sign, order, Q, R_d, Rinv, disc, substeps,
                          gate, lo, hi):
    """`eaob_step` on the closed-form arm with its sizes as constants and its own scratch: the
    call a Python caller makes for the paper's arm (the readable observer, `teleobs bench`);
    numba unboxes 16 arguments instead of 20 and a tuple of 15 arrays."""
    # the paper's S = 1 with its size a constant (the loops' trip counts known: ~1.4× faster)
    if order == 1:
        return eaob_step(geo, x, P, dt, tau, y, sign, NQ, N_TASK, _NX, 1, Q, R_d, Rinv, disc,
                         substeps, gate, lo, hi, eaob_work(NQ, _NX))
    return eaob_step_chain(geo, x, P, dt, tau, y, sign, order, Q, R_d, Rinv, disc, substeps,
                           gate, lo, hi, eaob_work(NQ, Q.shape[0]))


@njit
def eaob_step_chain(geo, x, P, dt, tau, y, sign, order, Q, R_d, Rinv, disc, substeps, gate,
                    lo, hi, work):
    """`eaob_step` on the closed-form arm with a force chain (``order`` > 1), the state's size
    read from ``Q``: one compilation for every order (one per order doubled the compile
    time)."""
    return eaob_step(geo, x, P, dt, tau, y, sign, NQ, N_TASK, Q.shape[0], order, Q, R_d, Rinv,
                     disc, substeps, gate, lo, hi, work)


# -- the square-root form (`eaob.form = "sqrt"`) ---------------------------------------------


@njit
def sqrt_work(n, nx):
    """The scratch arrays of `eaob_step_sqrt`."""
    return (np.empty((4, nx)), np.empty((4, nx, nx)), np.empty(nx), np.empty((nx, nx)),
            np.empty(n), np.zeros((n, nx)), np.empty((nx, nx)), np.empty((nx, nx)),
            np.empty((nx, nx)), np.empty((n + nx, 2 * n)), np.empty((nx, 2 * nx)),
            np.empty(2 * nx), np.empty((n, n)), np.empty(n), np.zeros((nx, nx)),
            np.empty(nx), np.empty((nx, nx)), np.empty(nx), np.empty(nx))


@njit
def eaob_step_sqrt(model, x, S, dt, tau, y, sign, n, m, nx, order, Q, B, Rh, R_d, Rinv, disc,
                   substeps, gate, lo, hi, work):
    """`eaob_step` in square-root form: the lower-triangular factor ``S`` (``P = S Sᵀ``) is
    carried instead of ``P`` (in place, like ``x``), so that ``P`` stays symmetric positive
    definite whatever the round-off. The same filter, term for term: each RK4 stage takes
    `cov_derivative`'s ``Ṗ`` at ``P = S Sᵀ`` to ``Ṡ`` (`factor_derivative`); `DISCRETE` adds
    ``Q = B Bᵀ`` by triangularising ``[S | B]``; the update is the array algorithm
    (`sqrt_innovation`, `sqrt_commit`) with ``R_d = R½ R½ᵀ`` (``Rh``). Gates and bounds
    (``lo``, ``hi``) as `eaob_step`."""
    kx, kS, xs, Ss, a, A, AP, P, Pdot, pre, D, v, L, r, zero, x0, Lf, rf, held = work
    nn = nx * nx
    kS2 = kS.reshape(4, nn)
    S1, Ss1 = S.reshape(nn), Ss.reshape(nn)
    sample = USED if all_finite(y, n) else MISSING
    kb = disc == KALMAN_BUCY
    if kb and sample == USED and dt > 0.0 and gate < math.inf:
        factor_product(S, P, nx)
        if nis(x, P, y, R_d, L, r, n) > gate:
            sample = REJECTED
    absorb = kb and sample == USED
    if dt > 0.0:
        Qi = zero if disc == DISCRETE else Q
        h = dt / substeps
        for _ in range(substeps):
            for s in range(4):
                if s == 0:
                    px, pS = x, S
                else:
                    rk4_point(x, kx[s - 1], NODES[s] * h, xs, nx)
                    rk4_point(S1, kS2[s - 1], NODES[s] * h, Ss1, nn)
                    px, pS = xs, Ss
                factor_product(pS, P, nx)
                force_rows(model, px, tau, sign, a, A)
                cov_derivative(px, P, a, A, Qi, absorb, y, Rinv, n, nx, kx[s], Pdot, AP)
                chain_drift(px, P, kx[s], Pdot, n, m, nx, order)
                # AP is free after cov_derivative: it and Ṗ itself are the factor's work
                factor_derivative(pS, Pdot, AP, Pdot, kS[s], nx)
            rk4_combine(x, kx, h, nx)
            rk4_combine(S1, kS2, h, nn)
        if disc == DISCRETE:
            factor_add_noise(S, B, D, v, nx, nx)
    if not kb and sample == USED:
        if sqrt_innovation(x, S, y, Rh, pre, v, r, n, nx) > gate:
            sample = REJECTED
        else:
            sqrt_commit(x, S, pre, r, n, nx)
    if outside_box(x, lo, hi, 2 * n + m):
        factor_product(S, P, nx)
        project_box(x, P, lo, hi, 2 * n + m, nx, x0, Lf, rf, held)
    return sample


@njit
def eaob_step_sqrt_closed_form(geo, x, S, dt, tau, y, sign, order, Q, B, Rh, R_d, Rinv, disc,
                               substeps, gate, lo, hi):
    """`eaob_step_sqrt` on the closed-form arm with its own scratch (the readable observer's
    call, `teleobs bench`'s); ``S = 1`` with its size a constant, as `eaob_step_closed_form`."""
    if order == 1:
        return eaob_step_sqrt(geo, x, S, dt, tau, y, sign, NQ, N_TASK, _NX, 1, Q, B, Rh, R_d,
                              Rinv, disc, substeps, gate, lo, hi, sqrt_work(NQ, _NX))
    nx = Q.shape[0]
    return eaob_step_sqrt(geo, x, S, dt, tau, y, sign, NQ, N_TASK, nx, order, Q, B, Rh, R_d,
                          Rinv, disc, substeps, gate, lo, hi, sqrt_work(NQ, nx))


__all__ = ["CD_EKF", "DISCRETE", "KALMAN_BUCY", "MISSING", "REJECTED", "USED", "eaob_step",
           "eaob_step_chain", "eaob_step_closed_form", "eaob_step_sqrt",
           "eaob_step_sqrt_closed_form", "eaob_work", "sqrt_work"]
