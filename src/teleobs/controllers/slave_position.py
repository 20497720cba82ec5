"""Slave position controller, Section 3.3.2, eqs. (12) and (14).

::

    T_s = M(q̂_s,θ̂_s) a_s + C(q̂_s,v̂_s,θ̂_s) v̂_s + g(q̂_s,θ̂_s) + J(q̂_s)ᵀ f̂_e     (12)
    a_s = â_m + K_sd (v̂_m − v̂_s) + K_sp (q̂_m − q̂_s)                          (14)

``â_m`` (the paper's ``q̈̂_m``) is the master observer's model acceleration at its current
estimate under the master torque of the last sample period, delivered with ``q̂_m`` and
``v̂_m`` by the channel.

Inputs: the time, `ForceEstimate` (slave), the last delivered `MasterToSlave`. State: none.
Output: ``T_s``. The law is the driver `slave_torque`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._jit import njit
from .._linalg import mtv, mv
from .._types import Matrix, Vector, check_shapes
from ..channel import MasterToSlave
from ..model import ManipulatorModel, driver_for
from ..model.planar2r_kernels import inverse_dynamics, jacobian
from ..observers import ForceEstimate


@dataclass(frozen=True, slots=True)
class SlaveGains:
    """Gain matrices (n, n): ``K_sd`` (1/s), ``K_sp`` (1/s²)."""

    K_sd: Matrix
    K_sp: Matrix


@njit
def slave_work(n, m):
    """Scratch arrays of `slave_torque`."""
    return np.empty((m, n)), np.empty(n), np.empty(n), np.empty(n)


@njit(inline="always")
def slave_torque(model, q, v, f, theta, q_m, v_m, a_m, K_sd, K_sp, work, tau, n, m):
    """(12), (14): ``T_s`` into ``tau``; ``n`` joints, ``m`` task axes."""
    J, d, u, a_s = work
    for i in range(n):
        d[i] = v_m[i] - v[i]
    mv(K_sd, d, u, n, n)
    for i in range(n):
        d[i] = q_m[i] - q[i]
    mv(K_sp, d, a_s, n, n)
    for i in range(n):
        a_s[i] = (a_m[i] + u[i]) + a_s[i]
    inverse_dynamics(model, q, v, a_s, theta, tau)
    jacobian(model, q, J)
    mtv(J, f, u, m, n)
    for i in range(n):
        tau[i] = tau[i] + u[i]


class SlavePositionController:
    """(12), (14): PD tracking of the master's estimated joint trajectory with inverse dynamics."""

    def __init__(self, model: ManipulatorModel, gains: SlaveGains):
        self.model = model
        self.gains = gains
        n = model.nq
        check_shapes("SlavePositionController", K_sd=(gains.K_sd, (n, n)),
                     K_sp=(gains.K_sp, (n, n)))
        self._torque = driver_for(slave_torque, model)

    def init(self) -> None:
        """Stateless."""

    def step(self, state: None, t: float, est: ForceEstimate,
             packet: MasterToSlave) -> tuple[None, Vector]:
        """The torque ``T_s`` to hold over ``[t, t + dt)``, from the slave's estimate and the
        master's last delivered ``(q̂_m, v̂_m, â_m)``."""
        g, model = self.gains, self.model
        tau = np.empty(model.nq)
        self._torque(model.params, est.q, est.v, est.f, est.theta, packet.q, packet.v,
                     packet.a, g.K_sd, g.K_sp, slave_work(model.nq, model.n_task), tau,
                     model.nq, model.n_task)
        return None, tau


__all__ = ["SlaveGains", "SlavePositionController", "slave_torque", "slave_work"]
