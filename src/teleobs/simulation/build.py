"""Scenario → components: the one place where configuration becomes objects."""

from __future__ import annotations

import math

import numpy as np
from scipy.special import chdtri

from ..channel import CHANNELS
from ..controllers import MasterForceController, MasterGains, SlaveGains, SlavePositionController
from ..interaction import FilteredStep, Spring, Wall
from ..model import ManipulatorModel, Planar2R
from ..observers import (
    EaobSettings,
    ExtendedActiveObserver,
    ForceObserver,
    NicosiaObserver,
    NicosiaSettings,
)
from ..plant import PositionSensor, RobotPlant
from ..scenarios import Scenario
from .system import TeleopSystem

MASTER, SLAVE = +1.0, -1.0  # signs of J(q)ᵀ f in (15a) and (15b)


def as_matrix(value: tuple) -> np.ndarray:
    """A diagonal (given as a vector) or a full matrix (given as rows), as an array."""
    arr = np.array(value, dtype=float)
    return np.diag(arr) if arr.ndim == 1 else arr


def closed_form(sc: Scenario) -> bool:
    """Whether `build_model` gives the closed-form `Planar2R` (else a `PinocchioArm`)."""
    return sc.robot.kind == "planar2r" and sc.model.backend == "closed-form"


def build_model(sc: Scenario) -> ManipulatorModel:
    """The arm's description (shared by plants, observers and controllers): the closed-form
    `Planar2R`, or a `PinocchioArm` (a URDF robot, or the paper's arm with
    ``model.backend = "pinocchio"``)."""
    r = sc.robot
    if closed_form(sc):
        return Planar2R(link_lengths=tuple(r.link_lengths),  # type: ignore[arg-type]
                        gravity_vector=tuple(r.gravity))  # type: ignore[arg-type]
    from ..model.pinocchio_arm import PinocchioArm, payload_parameters, planar_point_masses
    from ..model.robots import planar_arm_model, urdf_arm

    if r.kind == "planar2r":
        lengths = tuple(r.link_lengths)
        B, pi0 = planar_point_masses(lengths)  # type: ignore[arg-type]
        return PinocchioArm(planar_arm_model(lengths), "tool", (0, 1),  # type: ignore[arg-type]
                            B, pi0, (*r.gravity, 0.0))
    model, frame = urdf_arm(r.name, r.urdf, r.tool_frame)
    B, pi0 = payload_parameters(model, frame, r.payload_offset)
    return PinocchioArm(model, frame, r.task_axes, B, pi0, r.gravity)


def true_theta(sc: Scenario, side: str) -> np.ndarray:
    """The true θ of one arm (``robot.slave_theta`` for the slave, when given)."""
    r = sc.robot
    if side == "slave" and r.slave_theta:
        return np.array(r.slave_theta, dtype=float)
    return np.array(r.theta, dtype=float)


def build_environment(sc: Scenario) -> Spring | Wall:
    """The slave's environment."""
    e = sc.environment
    if e.kind == "wall":
        return Wall(e.stiffness, np.array(e.rest, dtype=float), np.array(e.normal, dtype=float))
    return Spring(e.stiffness, np.array(e.rest, dtype=float))


def gate_threshold(probability: float, n: int) -> float:
    """The chi²(n) quantile at ``probability``: the largest normalised innovation squared a
    sample may have (``inf`` for ``probability = 1``, no gate)."""
    return float(chdtri(n, 1.0 - probability)) if probability < 1.0 else math.inf


def build_sensor(sc: Scenario) -> PositionSensor:
    """Both arms' position sensors (identical)."""
    s = sc.sensor
    return PositionSensor(s.noise_variance, s.dropout, s.outlier_probability, s.outlier_scale,
                          s.resolution)


def build_observer(sc: Scenario, model: ManipulatorModel, side: str,
                   eaob: type[ExtendedActiveObserver] = ExtendedActiveObserver) -> ForceObserver:
    """The observer of one side (``"master"`` or ``"slave"``) as the scenario says; ``eaob``:
    the EAOB class (the readable one, or its compiled twin `teleobs.fast.arm.ArmEaob`)."""
    sign = MASTER if side == "master" else SLAVE
    theta0 = sc.model.theta_scale * np.array(sc.robot.theta)
    if sc.observer == "eaob":
        cfg = getattr(sc.eaob, side)
        settings = EaobSettings(Q=as_matrix(cfg.Q), R=as_matrix(cfg.R), P0=as_matrix(cfg.P0),
                                theta0=theta0, f0=np.array(cfg.f0), dt=sc.dt,
                                discretisation=sc.eaob.discretisation,
                                substeps=sc.eaob.substeps,
                                gate=gate_threshold(sc.eaob.gate, model.nq))
        return eaob(model, settings, sign)
    cfg = getattr(sc.nicosia, side)
    nsettings = NicosiaSettings(K1=as_matrix(cfg.K1), K2=as_matrix(cfg.K2), theta=theta0,
                                dt=sc.dt, substeps=sc.nicosia.substeps,
                                singular_threshold=sc.nicosia.singular_threshold,
                                damping=sc.nicosia.damping)
    return NicosiaObserver(model, nsettings, sign)


def build(sc: Scenario, eaob: type[ExtendedActiveObserver] = ExtendedActiveObserver
          ) -> TeleopSystem:
    """Every component of the teleoperator described by ``sc`` (``eaob`` as for
    `build_observer`)."""
    model = build_model(sc)
    operator = FilteredStep(np.array(sc.operator.amplitude), sc.operator.bandwidth)
    sensor = build_sensor(sc)
    gm, gs = sc.controller.master, sc.controller.slave
    q_ref = np.array(gm.q_ref, dtype=float) if gm.q_ref else np.zeros(model.nq)
    return TeleopSystem(
        model=model,
        plant_m=RobotPlant(model, true_theta(sc, "master"), operator, MASTER, sc.plant.substeps),
        plant_s=RobotPlant(model, true_theta(sc, "slave"), build_environment(sc), SLAVE,
                           sc.plant.substeps),
        sensor_m=sensor,
        sensor_s=sensor,
        observer_m=build_observer(sc, model, "master", eaob),
        observer_s=build_observer(sc, model, "slave", eaob),
        channel_ms=CHANNELS["ideal"](),
        channel_sm=CHANNELS["ideal"](),
        controller_m=MasterForceController(
            model, MasterGains(*(as_matrix(g) for g in (gm.K_mc, gm.K_mic, gm.K_md, gm.K_mp))),
            sc.dt, q_ref),
        controller_s=SlavePositionController(model, SlaveGains(as_matrix(gs.K_sd),
                                                               as_matrix(gs.K_sp))),
        dt=sc.dt,
        q0=np.array(sc.robot.q0, dtype=float),
        v0=np.array(sc.robot.v0, dtype=float),
    )


__all__ = ["as_matrix", "build", "build_environment", "build_model", "build_observer",
           "build_sensor", "gate_threshold", "true_theta"]
