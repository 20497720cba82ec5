"""Master force controller, Section 3.3.1, eqs. (11) and (13).

::

    T_m = M(q̂,θ̂) a_m + C(q̂,v̂,θ̂) v̂ + g(q̂,θ̂) − J(q̂)ᵀ f̂_h                    (11)
    a_m = −K_md v̂ + K_mp (q_f − q̂)                                          (13a)
    q_f = K_mc J(q̂)ᵀ (f̂_h − f̂_e) + K_mic ∫₀ᵗ J(q̂)ᵀ (f̂_h − f̂_e) dτ           (13b)

All inputs are estimates: ``q̂, v̂, θ̂, f̂_h`` from the master's observer and ``f̂_e`` as delivered
by the channel from the slave's. The integral is accumulated by the rectangle rule, one sample
period at a time, including the current sample.

Inputs: `ForceEstimate` (master), ``f_e_hat`` (N, (m,)). State: `MasterState`. Output: ``T_m``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._types import Matrix, Vector
from ..model import ManipulatorModel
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


class MasterForceController:
    """(11), (13): the master makes the estimated environment force follow the operator's."""

    def __init__(self, model: ManipulatorModel, gains: MasterGains, dt: float,
                 q_ref: Vector | None = None):
        self.model = model
        self.gains = gains
        self.dt = dt
        # (13a) about q_ref: a_m = −K_md v̂ + K_mp (q_ref + q_f − q̂); the paper's q_ref = 0
        self.q_ref = np.zeros(model.nq) if q_ref is None else np.asarray(q_ref, dtype=float)

    def init(self) -> MasterState:
        """Zero integral."""
        return MasterState(np.zeros(self.model.nq))

    def step(self, state: MasterState, est: ForceEstimate,
             f_e_hat: Vector) -> tuple[MasterState, Vector]:
        """The torque ``T_m`` to hold over the next sample period."""
        g = self.gains
        jt = self.model.jacobian(est.q).T
        err = jt @ (est.f - f_e_hat)
        integral = state.integral + self.dt * err
        q_f = g.K_mc @ err + g.K_mic @ integral
        a_m = -g.K_md @ est.v + g.K_mp @ ((self.q_ref + q_f) - est.q)
        tau = self.model.inverse_dynamics(est.q, est.v, a_m, est.theta) - jt @ est.f
        return MasterState(integral), tau


__all__ = ["MasterForceController", "MasterGains", "MasterState"]
