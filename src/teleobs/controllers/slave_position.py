"""Slave position controller, Section 3.3.2, eqs. (12) and (14).

::

    T_s = M(q̂_s,θ̂_s) a_s + C(q̂_s,v̂_s,θ̂_s) v̂_s + g(q̂_s,θ̂_s) + J(q̂_s)ᵀ f̂_e     (12)
    a_s = â_m + K_sd (v̂_m − v̂_s) + K_sp (q̂_m − q̂_s)                          (14)

``â_m`` (the paper's ``q̈̂_m``) is the master observer's model acceleration at its current
estimate under the master torque of the last sample period, delivered with ``q̂_m`` and
``v̂_m`` by the channel.

Inputs: `ForceEstimate` (slave), the master's ``q̂, v̂, â``. State: none. Output: ``T_s``.
"""

from __future__ import annotations

from dataclasses import dataclass

from .._types import Matrix, Vector
from ..model import ManipulatorModel
from ..observers import ForceEstimate


@dataclass(frozen=True, slots=True)
class SlaveGains:
    """Gain matrices (n, n): ``K_sd`` (1/s), ``K_sp`` (1/s²)."""

    K_sd: Matrix
    K_sp: Matrix


class SlavePositionController:
    """(12), (14): PD tracking of the master's estimated joint trajectory with inverse dynamics."""

    def __init__(self, model: ManipulatorModel, gains: SlaveGains):
        self.model = model
        self.gains = gains

    def init(self) -> None:
        """Stateless."""
        return None

    def step(self, state: None, est: ForceEstimate, q_m: Vector, v_m: Vector,
             a_m: Vector) -> tuple[None, Vector]:
        """The torque ``T_s`` to hold over the next sample period."""
        g = self.gains
        a_s = a_m + g.K_sd @ (v_m - est.v) + g.K_sp @ (q_m - est.q)
        tau = self.model.inverse_dynamics(est.q, est.v, a_s, est.theta)
        return None, tau + self.model.jacobian(est.q).T @ est.f


__all__ = ["SlaveGains", "SlavePositionController"]
