"""Every registered implementation of every role passes its conformance check
(`teleobs.conformance`; the observers' is in tests/observers/test_contract.py)."""

import numpy as np
import pytest

from teleobs import conformance
from teleobs.channel import CHANNELS, MasterToSlave, SlaveToMaster
from teleobs.channel.network import Link
from teleobs.controllers import CONTROLLERS, MasterGains, SlaveGains, TaskGains
from teleobs.interaction import ENVIRONMENTS, OPERATORS
from teleobs.model.registry import BACKENDS, ROBOTS
from teleobs.observers import ForceEstimate
from teleobs.plant import RobotPlant
from teleobs.scenarios import load_scenario
from teleobs.simulation.build import build_model, true_theta

#: one scenario per registered robot (and backend)
ROBOT_CASES = {("planar2r", b): ("paper/nominal", {"model.backend": b}) for b in BACKENDS}
ROBOT_CASES.update({("urdf", "panda"): ("panda/payload", {}), ("urdf", "ur5"): ("ur5/contact", {})})


def test_every_robot_kind_has_a_case():
    assert {kind for kind, _ in ROBOT_CASES} == set(ROBOTS)


def _model(case):
    pid, changes = ROBOT_CASES[case]
    sc = load_scenario(pid, changes)
    return sc, build_model(sc)


@pytest.mark.parametrize("case", list(ROBOT_CASES), ids=["-".join(c) for c in ROBOT_CASES])
def test_every_model_conforms(case):
    sc, model = _model(case)
    conformance.check_model(model, true_theta(sc, "slave") + 0.3)


def _estimate(model, rng):
    n, m, p = model.nq, model.n_task, model.n_theta
    return ForceEstimate(q=rng.uniform(-1, 1, n), v=rng.uniform(-1, 1, n),
                         a=rng.normal(0, 1, n), f=rng.normal(0, 1, m),
                         theta=np.abs(rng.normal(1, 0.2, p)))


def _controller(name, model, dt):
    n = model.nq
    if name == "master-force":
        return CONTROLLERS[name](model.instance(), MasterGains(*(np.eye(n) * g for g in
                                                                  (0.5, 1.4, 20.0, 100.0))), dt)
    if name == "master-task":
        return CONTROLLERS[name](model.instance(), TaskGains(0.02, 0.3, 0.05, 1.0,
                                                             np.eye(n) * 20.0,
                                                             np.eye(n) * 100.0), dt)
    return CONTROLLERS[name](model.instance(), SlaveGains(np.eye(n) * 20.0, np.eye(n) * 100.0))


@pytest.mark.parametrize("case", [("planar2r", "closed-form"), ("urdf", "panda")],
                         ids=["planar2r", "panda"])
@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_every_controller_conforms(name, case, rng):
    sc, model = _model(case)
    est = _estimate(model, rng)
    n, m = model.nq, model.n_task
    packet = (SlaveToMaster(rng.normal(0, 1, m)) if name.startswith("master-") else
              MasterToSlave(rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.normal(0, 1, n)))
    conformance.check_controller(_controller(name, model, sc.dt), est, packet, sc.dt, n)


@pytest.mark.parametrize("name", sorted(CHANNELS))
def test_every_channel_conforms(name, rng):
    packets = [SlaveToMaster(rng.normal(0, 1, 2)) for _ in range(30)]
    # a network that delays, reorders and drops (a channel is built from its settings)
    settings = {"network": (Link(delay=0.004, jitter=0.003, loss=0.2, order="allow"), 1e-3, 7)}
    conformance.check_channel(CHANNELS[name](*settings.get(name, ())), packets, 1e-3)


#: a hand on a path of three waypoints (m task axes)
_PATH = np.column_stack(([0.0, 0.5, 2.0], [[0.0], [0.3], [0.1]] * np.ones((3, 1))))
AGENTS = {"force": lambda m: OPERATORS["force"](np.linspace(1.0, 2.0, m), 2.0),
          "impedance": lambda m: OPERATORS["impedance"](
              200.0, 10.0, np.column_stack((_PATH[:, 0], np.repeat(_PATH[:, 1:], m, axis=1)))),
          "spring": lambda m: ENVIRONMENTS["spring"](5.0, np.ones(m)),
          "wall": lambda m: ENVIRONMENTS["wall"](1000.0, np.zeros(m), np.eye(m)[0])}


def test_every_agent_kind_has_a_case():
    assert set(AGENTS) == set(OPERATORS) | set(ENVIRONMENTS)


@pytest.mark.parametrize("m", [2, 3])
@pytest.mark.parametrize("name", sorted(AGENTS))
def test_every_agent_conforms(name, m):
    conformance.check_agent(AGENTS[name](m), m)


@pytest.mark.parametrize("agent", sorted(AGENTS))
@pytest.mark.parametrize("case", [("planar2r", "closed-form"), ("planar2r", "pinocchio"),
                                  ("urdf", "ur5")], ids=["planar2r", "planar2r-pin", "ur5"])
def test_every_plant_conforms(case, agent):
    sc, model = _model(case)
    plant = RobotPlant(model.instance(), true_theta(sc, "slave"), AGENTS[agent](model.n_task),
                       -1.0, sc.plant.substeps)
    conformance.check_plant(plant, np.array(sc.robot.q0, dtype=float) + 0.1, sc.dt)


class _Broken:
    """A channel that invents a packet: the check must refuse it."""

    def init(self):
        return None

    def step(self, state, t, packet):
        return None, SlaveToMaster(np.zeros(2))


def test_the_checks_can_fail(rng):
    with pytest.raises(AssertionError, match="not sent"):
        conformance.check_channel(_Broken(), [SlaveToMaster(np.ones(2))], 1e-3)

    class Mutating:
        kind, params = OPERATORS["force"].kind, np.array([2.0, 1.0, 1.0])

        def force(self, t, z, zdot):
            z += 1.0
            return np.ones(2)

    with pytest.raises(AssertionError):
        conformance.check_agent(Mutating(), 2)
    sc, model = _model(("planar2r", "closed-form"))

    class Leaky:  # a controller whose torque depends on a hidden call counter
        calls = 0

        def init(self):
            return None

        def step(self, state, t, est, packet):
            Leaky.calls += 1
            return None, np.full(2, float(Leaky.calls))

    with pytest.raises(AssertionError, match="differs"):
        conformance.check_controller(Leaky(), _estimate(model, rng), SlaveToMaster(np.ones(2)),
                                     1e-3, 2)


def test_an_agent_kind_without_a_law_is_an_error_not_a_divergence():
    from teleobs.interaction.forces import agent_force
    from teleobs.simulation.engines import NUMERICAL_ERRORS

    with pytest.raises(NotImplementedError, match="unknown agent kind"):
        agent_force(99, np.ones(3), 0.0, np.zeros(2), np.zeros(2), np.empty(2), 2)
    assert not issubclass(NotImplementedError, NUMERICAL_ERRORS)
