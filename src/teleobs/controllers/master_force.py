"""Master force controller, Section 3.3.1, eqs. (11) and (13).

::

    T_m = M(q̂,θ̂) a_m + C(q̂,v̂,θ̂) v̂ + g(q̂,θ̂) − J(q̂)ᵀ f̂_h                    (11)
    a_m = −K_md v̂ + K_mp (q_ref + q_f − q̂)                                  (13a)
    q_f = K_mc J(q̂)ᵀ (f̂_h − f̂_e) + K_mic ∫₀ᵗ J(q̂)ᵀ (f̂_h − f̂_e) dτ           (13b)

All inputs are estimates: ``q̂, v̂, θ̂, f̂_h`` from the master's observer and ``f̂_e`` as delivered
by the channel from the slave's. The integral is accumulated by the rectangle rule, one sample
period at a time, including the current sample. ``q_ref`` is zero in the paper.

Inputs: the time, `ForceEstimate` (master), the last delivered `SlaveToMaster`. State:
`MasterState`. Output: ``T_m``. The law is the driver `master_torque`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._jit import njit
from .._linalg import mtv, mv
from .._types import Matrix, Vector, check_shapes
from ..channel import SlaveToMaster
from ..model import ManipulatorModel, driver_for
from ..model.planar2r_kernels import inverse_dynamics, jacobian
from ..observers import ForceEstimate


@dataclass(frozen=True, slots=True)
class MasterGains:
    """Gain matrices (n, n): ``K_mc``, ``K_mic`` (rad/(N·m), rad/(N·m·s)), ``K_md`` (1/s),
    ``K_mp`` (1/s²)."""

    K_mc: Matrix
    K_mic: Matrix
    K_md: Matrix
    K_mp: Matrix


@dataclass(frozen=True, slots=True)
class MasterState:
    """``integral`` of ``Jᵀ(f̂_h − f̂_e)`` over time (N·m·s), (n,)."""

    integral: Vector


@njit
def master_work(n, m):
    """Scratch arrays of `master_torque`."""
    return np.empty((m, n)), np.empty(m), np.empty(n), np.empty(n), np.empty(n), np.empty(n)


@njit(inline="always")
def master_torque(model, q, v, f_h, f_e, effort, joint, theta, integral, K_mc, K_mic, K_md, K_mp,
                  dt, q_ref, work, tau, n, m):
    """(11), (13): ``T_m`` into ``tau``, the integral of (13b) updated in place; ``n``
    joints, ``m`` task axes. With ``joint`` true the slave's side arrives as a joint torque
    ``effort`` (n,) (a coupling method, `channel.coupling`) and ``Jᵀ f̂_e`` of (13b) is that
    torque; else as ``f_e`` (m,), the paper's."""
    J, d, err, u, w, a_m = work
    jacobian(model, q, J)
    if joint:
        # err = Jᵀ f̂_h − F_m
        mtv(J, f_h, err, m, n)
        for i in range(n):
            err[i] = err[i] - effort[i]
    else:
        for c in range(m):
            d[c] = f_h[c] - f_e[c]
        # err = Jᵀ (f̂_h − f̂_e)
        mtv(J, d, err, m, n)
    for i in range(n):
        integral[i] = integral[i] + dt * err[i]
    # q_f = K_mc err + K_mic ∫ err, kept in u
    mv(K_mc, err, u, n, n)
    mv(K_mic, integral, w, n, n)
    for i in range(n):
        u[i] = u[i] + w[i]
    for i in range(n):
        err[i] = (q_ref[i] + u[i]) - q[i]
    hold_accel(K_md, K_mp, v, err, w, a_m, n)
    master_output(model, q, v, a_m, theta, f_h, J, w, tau, n, m)


@njit(inline="always")
def hold_accel(K_md, K_mp, v, err, w, a_m, n):
    """(13a): ``a_m = −K_md v̂ + K_mp err``, ``err`` the joint reference minus ``q̂`` (the
    paper's ``q_ref + q_f − q̂``; the task law's ``q_r − q̂``); ``w`` scratch (n,)."""
    mv(K_md, v, w, n, n)
    mv(K_mp, err, a_m, n, n)
    for i in range(n):
        a_m[i] = -w[i] + a_m[i]


@njit(inline="always")
def master_output(model, q, v, a_m, theta, f_h, J, w, tau, n, m):
    """(11): ``tau = M(q̂,θ̂) a_m + C(q̂,v̂,θ̂) v̂ + g(q̂,θ̂) − J(q̂)ᵀ f̂_h``, ``J`` holding
    ``J(q̂)``; ``w`` scratch (n,)."""
    inverse_dynamics(model, q, v, a_m, theta, tau)
    mtv(J, f_h, w, m, n)
    for i in range(n):
        tau[i] = tau[i] - w[i]


class MasterForceController:
    """(11), (13): the master makes the estimated environment force follow the operator's."""

    def __init__(self, model: ManipulatorModel, gains: MasterGains, dt: float,
                 q_ref: Vector | None = None):
        self.model = model
        self.gains = gains
        self.dt = dt
        self.q_ref = np.zeros(model.nq) if q_ref is None else np.asarray(q_ref, dtype=float)
        n = model.nq
        check_shapes("MasterForceController", K_mc=(gains.K_mc, (n, n)),
                     K_mic=(gains.K_mic, (n, n)), K_md=(gains.K_md, (n, n)),
                     K_mp=(gains.K_mp, (n, n)), q_ref=(self.q_ref, (n,)))
        self._torque = driver_for(master_torque, model)

    def init(self) -> MasterState:
        """Zero integral."""
        return MasterState(np.zeros(self.model.nq))

    def step(self, state: MasterState, t: float, est: ForceEstimate,
             packet: SlaveToMaster) -> tuple[MasterState, Vector]:
        """The torque ``T_m`` to hold over ``[t, t + dt)``, from the master's estimate and the
        slave's last delivered ``f̂_e`` (or, with a coupling method, the torque ``effort``)."""
        g, model = self.gains, self.model
        integral = state.integral.copy()
        tau = np.empty(model.nq)
        joint = packet.effort is not None
        effort = packet.effort if joint else np.zeros(model.nq)
        self._torque(model.params, est.q, est.v, est.f, np.ascontiguousarray(packet.f_e),
                     np.ascontiguousarray(effort), joint, est.theta, integral, g.K_mc, g.K_mic,
                     g.K_md, g.K_mp, float(self.dt), self.q_ref,
                     master_work(model.nq, model.n_task), tau, model.nq, model.n_task)
        return MasterState(integral), tau


__all__ = ["MasterForceController", "MasterGains", "MasterState", "hold_accel",
           "master_output", "master_torque", "master_work"]
