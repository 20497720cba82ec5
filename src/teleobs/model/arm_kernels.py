r"""Compiled arithmetic around the Pinocchio calls of `PinocchioArm` (numba).

Pinocchio's algorithms take a few microseconds each for a 7-joint arm; the small matrix
products that turn their outputs into the EAOB's Jacobian rows took three times as long as
numpy calls. Here they are one compiled pass. Notation as in `pinocchio_arm`: ``J6`` (6, n) is
the tool frame's ``LOCAL_WORLD_ALIGNED`` Jacobian (linear rows 0-2, angular rows 3-5),
``axes`` the world axes of the task force ``f`` (m,).
"""

from __future__ import annotations

import numpy as np

from .._jit import njit

# The kernels write into arrays the caller allocates: numba's boxing of a returned array costs
# more (0.6 µs) than numpy's allocation (0.15 µs).


@njit
def applied_torque(tau, J6, f, axes, sign, out):
    """``out = τ + s Jᵀ f`` with ``J = J6[axes]`` (n,)."""
    for i in range(out.size):
        out[i] = tau[i]
    for c in range(axes.size):
        fc = sign * f[c]
        for i in range(out.size):
            out[i] += J6[axes[c], i] * fc


@njit
def jtd(J6, f, axes, D):
    """``D = ∂(Jᵀ f)/∂q`` (n, n) for revolute joints: ``D[i, j] = f_w · (z_min(i,j) ×
    J_max(i,j))``, ``f_w`` the task force ``f`` in world axes."""
    n = J6.shape[1]
    fw = np.zeros(3)
    for c in range(axes.size):
        fw[axes[c]] = f[c]
    for i in range(n):
        for j in range(i, n):
            # z_i × J_j, then its component along f_w
            cx = J6[4, i] * J6[2, j] - J6[5, i] * J6[1, j]
            cy = J6[5, i] * J6[0, j] - J6[3, i] * J6[2, j]
            cz = J6[3, i] * J6[1, j] - J6[4, i] * J6[0, j]
            d = fw[0] * cx + fw[1] * cy + fw[2] * cz
            D[i, j] = d
            D[j, i] = d


@njit
def acceleration_rows(minv_upper, ddq_dq, ddq_dv, J6, YB, f, sign, axes, out):
    """``out = [∂a/∂q | ∂a/∂v | ∂a/∂f | ∂a/∂θ]`` (n, 2n + m + p) of ``a = FD(q, v, τ + s Jᵀ f, θ)``
    from Pinocchio's ABA derivatives (``minv_upper``: ``M⁻¹``, upper triangle filled) and
    ``YB = ∂τ/∂θ`` (n, p)::

        ∂a/∂q = ∂FD/∂q + s M⁻¹ D,   D[i, j] = fᵀ ∂J_i/∂q_j = f_w · (z_min × J_max)
        ∂a/∂f = s M⁻¹ Jᵀ,           ∂a/∂θ = −M⁻¹ Y B
    """
    n = ddq_dq.shape[0]
    m = axes.size
    p = YB.shape[1]
    Mi = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            Mi[i, j] = minv_upper[i, j]
            Mi[j, i] = minv_upper[i, j]
    D = np.empty((n, n))
    jtd(J6, f, axes, D)
    for i in range(n):
        for j in range(n):
            s = 0.0
            for k in range(n):
                s += Mi[i, k] * D[k, j]
            out[i, j] = ddq_dq[i, j] + sign * s
            out[i, n + j] = ddq_dv[i, j]
        for c in range(m):
            s = 0.0
            for k in range(n):
                s += Mi[i, k] * J6[axes[c], k]
            out[i, 2 * n + c] = sign * s
        for c in range(p):
            s = 0.0
            for k in range(n):
                s += Mi[i, k] * YB[k, c]
            out[i, 2 * n + m + c] = -s


__all__ = ["acceleration_rows", "applied_torque", "jtd"]
