"""The true arm ("the plant"), integrated over one sample period with the torque held.

Master (15a): ``M q̈ + C q̇ + g = T_m + J(q)ᵀ f_h``; slave (15b): ``… = T_s − J(q)ᵀ f_e``.
The external force comes from an interaction agent (operator or environment) evaluated inside
the integrator's right-hand side, because a contact force depends on the state within the step.

Inputs: torque ``tau`` (N·m, held over ``[t, t + dt)``). State: `JointState`. Outputs: the state
at ``t + dt``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._types import Vector
from ..interaction import Agent
from ..model import ManipulatorModel
from .integrators import integrate


@dataclass(frozen=True, slots=True)
class JointState:
    """Joint positions ``q`` (rad) and velocities ``v`` (rad/s), each (n,)."""

    q: Vector
    v: Vector


@dataclass(frozen=True, slots=True)
class RobotPlant:
    """One true arm: a model, its true ``theta``, the agent pushing on it and the force sign.

    ``force_sign`` is +1 on the master (the operator's force drives it) and −1 on the slave (the
    environment's reaction opposes it), as in (15).
    """

    model: ManipulatorModel
    theta: Vector
    agent: Agent
    force_sign: float
    substeps: int = 10

    def external_force(self, t: float, state: JointState) -> Vector:
        """The agent's end-effector force (N) at ``t`` for ``state``."""
        z = self.model.forward_kinematics(state.q)
        zdot = self.model.jacobian(state.q) @ state.v
        return self.agent.force(t, z, zdot)

    def acceleration(self, t: float, q: Vector, v: Vector, tau: Vector) -> Vector:
        """True joint acceleration with the interaction force included."""
        jac = self.model.jacobian(q)
        f = self.agent.force(t, self.model.forward_kinematics(q), jac @ v)
        return self.model.forward_dynamics(q, v, tau + self.force_sign * (jac.T @ f), self.theta)

    def step(self, state: JointState, tau: Vector, t: float, dt: float) -> JointState:
        """Integrate over ``[t, t + dt]`` with ``tau`` held."""
        n = state.q.size

        def rhs(tt: float, x: Vector) -> Vector:
            return np.concatenate((x[n:], self.acceleration(tt, x[:n], x[n:], tau)))

        x = integrate(rhs, t, np.concatenate((state.q, state.v)), dt, self.substeps)
        return JointState(x[:n], x[n:])


__all__ = ["JointState", "RobotPlant"]
