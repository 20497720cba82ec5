"""The bilateral teleoperator, one sample period at a time. The loop is the architecture.

One period ``[t_k, t_k + dt)``, in this order (`step`):

1. **sense**: ``y = q + η`` on each arm, with the sensor's faults (the only use of the random
   generators: one for the noise, one for the faults); a missing sample arrives as NaN.
2. **estimate**: each observer predicts from ``t_{k−1}`` to ``t_k`` under the torque that
   actually acted over that interval, then uses ``y_k``.
3. **communicate**: master → slave ``(q̂_m, v̂_m, â_m)``, slave → master ``f̂_e``.
4. **control**: master force law (11), (13) and slave position law (12), (14), on estimates
   and delivered packets only.
5. **actuate**: each plant is integrated over the period with its torque held (zero-order
   hold); the true interaction forces act inside the integrator.
6. **record**: one `StepRecord` of truth and estimates at ``t_k``.

Truth and estimate are kept apart by construction: the true forces live in the plants'
agents and reach only the plants and the record.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._types import Vector
from ..channel import MasterToSlave, SlaveToMaster
from ..controllers import MasterForceController, SlavePositionController
from ..model import ManipulatorModel
from ..observers import ForceObserver, Measurement
from ..plant import JointState, PositionSensor, RobotPlant


@dataclass(frozen=True)
class TeleopSystem:
    """Every component of one teleoperator (descriptions only; values live in `TeleopState`)."""

    model: ManipulatorModel
    plant_m: RobotPlant
    plant_s: RobotPlant
    sensor_m: PositionSensor
    sensor_s: PositionSensor
    observer_m: ForceObserver
    observer_s: ForceObserver
    channel_ms: Any
    channel_sm: Any
    controller_m: MasterForceController
    controller_s: SlavePositionController
    dt: float
    q0: Vector
    v0: Vector


@dataclass(frozen=True)
class TeleopState:
    """All evolving values at the start of sample ``k`` (time ``t``)."""

    k: int
    x_m: JointState
    x_s: JointState
    obs_m: Any
    obs_s: Any
    ch_ms: Any
    ch_sm: Any
    ctrl_m: Any
    ctrl_s: Any
    tau_m: Vector
    tau_s: Vector
    y_m: Vector
    y_s: Vector

    def time(self, dt: float) -> float:
        """``t_k = k·dt`` (computed from the index so that time does not drift)."""
        return self.k * dt


@dataclass(frozen=True, slots=True)
class StepRecord:
    """Truth and estimates at one sample time (see `simulation.trajectory.SIGNALS`)."""

    t: float
    q_m: Vector
    v_m: Vector
    q_s: Vector
    v_s: Vector
    y_m: Vector
    y_s: Vector
    q_m_hat: Vector
    v_m_hat: Vector
    q_s_hat: Vector
    v_s_hat: Vector
    z_m: Vector
    z_s: Vector
    f_h: Vector
    f_e: Vector
    f_h_hat: Vector
    f_e_hat: Vector
    theta_m_hat: Vector
    theta_s_hat: Vector
    tau_m: Vector
    tau_s: Vector
    sample_status: Vector


def init(system: TeleopSystem) -> TeleopState:
    """Both arms at rest at ``q0``; observers at their priors; no torque yet."""
    q0, v0 = system.q0, system.v0
    zero = np.zeros_like(q0)
    return TeleopState(
        k=0,
        x_m=JointState(q0.copy(), v0.copy()),
        x_s=JointState(q0.copy(), v0.copy()),
        obs_m=system.observer_m.init(q0, v0, 0.0),
        obs_s=system.observer_s.init(q0, v0, 0.0),
        ch_ms=system.channel_ms.init(),
        ch_sm=system.channel_sm.init(),
        ctrl_m=system.controller_m.init(),
        ctrl_s=system.controller_s.init(),
        tau_m=zero,
        tau_s=zero,
        y_m=q0.copy(),
        y_s=q0.copy(),
    )


def step(system: TeleopSystem, state: TeleopState, rng: np.random.Generator,
         fault_rng: np.random.Generator | None = None) -> tuple[TeleopState, StepRecord]:
    """Advance one sample period (module docstring); returns the new state and the record.

    The record's ``y_m``, ``y_s`` hold the last sample that arrived (a missing one is not
    recorded as NaN); ``sample_status`` says how each observer used its sample.
    """
    sy, dt = system, system.dt
    t = state.time(dt)
    # 1 sense
    y_m = sy.sensor_m.measure(state.x_m.q, rng, fault_rng)
    y_s = sy.sensor_s.measure(state.x_s.q, rng, fault_rng)
    # 2 estimate (the torques in the measurements are the ones held over the last period)
    obs_m, est_m = sy.observer_m.step(state.obs_m, Measurement(t, y_m, state.tau_m))
    obs_s, est_s = sy.observer_s.step(state.obs_s, Measurement(t, y_s, state.tau_s))
    # 3 communicate
    ch_ms, to_slave = sy.channel_ms.step(state.ch_ms, MasterToSlave(est_m.q, est_m.v, est_m.a))
    ch_sm, to_master = sy.channel_sm.step(state.ch_sm, SlaveToMaster(est_s.f))
    # 4 control
    ctrl_m, tau_m = sy.controller_m.step(state.ctrl_m, est_m, to_master.f_e)
    ctrl_s, tau_s = sy.controller_s.step(state.ctrl_s, est_s, to_slave.q, to_slave.v,
                                         to_slave.a)
    # 5 actuate: torques held over [t, t + dt)
    x_m = sy.plant_m.step(state.x_m, tau_m, t, dt)
    x_s = sy.plant_s.step(state.x_s, tau_s, t, dt)
    # 6 record
    held_m = y_m if np.all(np.isfinite(y_m)) else state.y_m
    held_s = y_s if np.all(np.isfinite(y_s)) else state.y_s
    record = StepRecord(
        t=t, q_m=state.x_m.q, v_m=state.x_m.v, q_s=state.x_s.q, v_s=state.x_s.v,
        y_m=held_m, y_s=held_s, q_m_hat=est_m.q, v_m_hat=est_m.v, q_s_hat=est_s.q, v_s_hat=est_s.v,
        z_m=sy.model.forward_kinematics(state.x_m.q), z_s=sy.model.forward_kinematics(state.x_s.q),
        f_h=sy.plant_m.external_force(t, state.x_m), f_e=sy.plant_s.external_force(t, state.x_s),
        f_h_hat=est_m.f, f_e_hat=est_s.f, theta_m_hat=est_m.theta, theta_s_hat=est_s.theta,
        tau_m=tau_m, tau_s=tau_s,
        sample_status=np.array([est_m.sample, est_s.sample], dtype=float),
    )
    new = TeleopState(k=state.k + 1, x_m=x_m, x_s=x_s, obs_m=obs_m, obs_s=obs_s, ch_ms=ch_ms,
                      ch_sm=ch_sm, ctrl_m=ctrl_m, ctrl_s=ctrl_s, tau_m=tau_m, tau_s=tau_s,
                      y_m=held_m, y_s=held_s)
    return new, record


__all__ = ["StepRecord", "TeleopState", "TeleopSystem", "init", "step"]
