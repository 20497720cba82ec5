"""Scenario → components: the one place where configuration becomes objects, read from the
registries (`model.registry.ROBOTS`, `observers.OBSERVERS`, `interaction.ENVIRONMENTS`,
`channel.CHANNELS`, `controllers.CONTROLLERS`)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .._types import Vector, as_matrix
from ..channel import CHANNELS, Channel
from ..channel.coupling import METHODS
from ..channel.network import Link
from ..controllers import CONTROLLERS, MASTER_LAWS, Controller, MasterGains, SlaveGains, TaskGains
from ..interaction import ENVIRONMENTS, OPERATORS, Agent
from ..model import ManipulatorModel
from ..model.registry import ROBOTS
from ..observers import OBSERVERS, ForceObserver, gate_threshold
from ..plant import PositionSensor, RobotPlant
from ..scenarios import Scenario
from .system import Coupling, TeleopSystem

MASTER, SLAVE = +1.0, -1.0  # signs of J(q)ᵀ f in (15a) and (15b)
#: the paper's slave law (the master's is ``controller.master.law``'s)
SLAVE_LAW = "slave-position"


def channel_kind(sc: Scenario) -> str:
    """``ideal`` when neither direction delays, drops or buffers a packet, else ``network``."""
    return "ideal" if all(link.ideal for link in links(sc)) else "network"


def links(sc: Scenario) -> tuple[Link, Link]:
    """The forward (master → slave) and backward `Link` of ``sc.channel``."""
    ch = sc.channel
    link = Link(jitter=ch.jitter, jitter_model=ch.jitter_model, loss=ch.loss,
                loss_model=ch.loss_model, burst_length=ch.burst_length, order=ch.order,
                buffer=ch.buffer, missing=ch.missing)
    return (dataclasses.replace(link, delay=ch.delay[0]),
            dataclasses.replace(link, delay=ch.delay[1]))


def build_channels(sc: Scenario) -> tuple[Channel, Channel]:
    """Both directions (`channel.CHANNELS`): master → slave, slave → master."""
    kind = channel_kind(sc)
    if kind == "ideal":
        return CHANNELS["ideal"](), CHANNELS["ideal"]()
    forward, backward = links(sc)
    return (CHANNELS[kind](forward, sc.dt, sc.seed, "forward"),
            CHANNELS[kind](backward, sc.dt, sc.seed, "backward"))


def build_coupling(sc: Scenario, n: int) -> Coupling:
    """The coupling method over the channel (`channel.coupling`) for an arm of ``n`` joints."""
    ch = sc.channel
    b = np.array(ch.wave_impedance, dtype=float) if ch.wave_impedance else np.ones(n)
    return Coupling(METHODS[ch.method], b, float(ch.max_damping), float(ch.drift_correction))


def build_model(sc: Scenario) -> ManipulatorModel:
    """The arm's description (`model.registry.ROBOTS`); each user takes its own `instance`."""
    return ROBOTS[sc.robot.kind](sc.robot, sc.model.backend)


def true_theta(sc: Scenario, side: str) -> np.ndarray:
    """The true θ of one arm (``robot.slave_theta`` for the slave, when given)."""
    r = sc.robot
    if side == "slave" and r.slave_theta:
        return np.array(r.slave_theta, dtype=float)
    return np.array(r.theta, dtype=float)


def build_environment(sc: Scenario) -> Agent:
    """The slave's environment (`interaction.ENVIRONMENTS`)."""
    e = sc.environment
    cls = ENVIRONMENTS[e.kind]
    if e.kind == "wall":
        return cls(e.stiffness, np.array(e.rest, dtype=float), np.array(e.normal, dtype=float))
    return cls(e.stiffness, np.array(e.rest, dtype=float))


def build_operator(sc: Scenario) -> Agent:
    """The operator's hand (`interaction.OPERATORS`)."""
    op = sc.operator
    if op.kind == "impedance":
        if op.path:
            path = np.array(op.path, dtype=float)
        else:  # hold the end effector where it starts
            z0 = build_model(sc).instance().forward_kinematics(np.array(sc.robot.q0, float))
            path = np.concatenate(([0.0], z0))[None, :]
        return OPERATORS["impedance"](op.stiffness, op.damping, path, op.mass)
    return OPERATORS["force"](np.array(op.amplitude, dtype=float), op.bandwidth)


def build_sensor(sc: Scenario) -> PositionSensor:
    """Both arms' position sensors (identical)."""
    s = sc.sensor
    return PositionSensor(s.noise_variance, s.dropout, s.outlier_probability, s.outlier_scale,
                          s.resolution)


def build_observer(sc: Scenario, model: ManipulatorModel, side: str) -> ForceObserver:
    """The observer of one side (``"master"`` or ``"slave"``) as the scenario says
    (`observers.OBSERVERS`), on its own instance of ``model``."""
    sign = MASTER if side == "master" else SLAVE
    return OBSERVERS[sc.observer].from_scenario(sc, model.instance(), side, sign)


def master_reference(sc: Scenario, n: int) -> Vector:
    """``controller.master.q_ref`` as a vector (n,): zero when empty, ``robot.q0`` for
    ``"start"``."""
    q_ref = sc.controller.master.q_ref
    if q_ref == "start":
        return np.array(sc.robot.q0, dtype=float)
    return np.array(q_ref, dtype=float) if q_ref else np.zeros(n)


def build_master(sc: Scenario, model: ManipulatorModel, q_ref: Vector) -> Controller:
    """The master's law, ``controller.master.law`` (`controllers.MASTER_LAWS`)."""
    gm = sc.controller.master
    cls = CONTROLLERS[MASTER_LAWS[gm.law]]
    if gm.law == "task":
        gains: Any = TaskGains(gm.K_tc, gm.K_tic, gm.dls_damping, gm.task_speed,
                               as_matrix(gm.K_md), as_matrix(gm.K_mp))
    else:
        gains = MasterGains(*(as_matrix(g) for g in (gm.K_mc, gm.K_mic, gm.K_md, gm.K_mp)))
    return cls(model.instance(), gains, sc.dt, q_ref)


def build(sc: Scenario) -> TeleopSystem:
    """Every component of the teleoperator described by ``sc``; each has its own model
    instance (`ManipulatorModel.instance`)."""
    model = build_model(sc)
    gs = sc.controller.slave
    q_ref = master_reference(sc, model.nq)
    sensor = build_sensor(sc)
    channels = build_channels(sc)
    return TeleopSystem(
        model=model,
        plant_m=RobotPlant(model.instance(), true_theta(sc, "master"), build_operator(sc),
                           MASTER, sc.plant.substeps),
        plant_s=RobotPlant(model.instance(), true_theta(sc, "slave"), build_environment(sc),
                           SLAVE, sc.plant.substeps),
        sensor_m=sensor,
        sensor_s=sensor,
        observer_m=build_observer(sc, model, "master"),
        observer_s=build_observer(sc, model, "slave"),
        channel_ms=channels[0],
        channel_sm=channels[1],
        controller_m=build_master(sc, model, q_ref),
        controller_s=CONTROLLERS[SLAVE_LAW](model.instance(),
                                            SlaveGains(as_matrix(gs.K_sd), as_matrix(gs.K_sp))),
        dt=sc.dt,
        q0=np.array(sc.robot.q0, dtype=float),
        v0=np.array(sc.robot.v0, dtype=float),
        coupling=build_coupling(sc, model.nq),
    )


__all__ = ["as_matrix", "build", "build_coupling", "build_environment", "build_master",
           "build_model", "build_observer", "build_operator", "build_sensor", "gate_threshold",
           "master_reference", "true_theta"]
