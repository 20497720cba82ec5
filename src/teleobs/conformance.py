"""Conformance checks for every role of the loop, run by the tests over every registered
implementation (`tests/test_conformance.py`): shapes never change, outputs are finite, the same
inputs give bit-identical outputs, inputs are never mutated, and each role's own contract.

- model (`check_model`): the `ManipulatorModel` protocol, shapes of every method, ``M``
  symmetric positive definite, forward and inverse dynamics consistent, ``instance()`` the same
  arm;
- observer (`observers.checks.check_observer`): the `ForceObserver` protocol;
- controller (`check_controller`): ``step(state, t, estimate, packet) -> (state, tau)``, a
  finite torque, deterministic, inputs not mutated (that a controller sees estimates and
  packets only is `tests/simulation/test_loop.py`'s);
- channel (`check_channel`): ``step(state, t, packet) -> (state, delivered | None)``; a channel
  may deliver nothing in a period, and what it delivers is a packet it was sent;
- agent (`check_agent`): ``force(t, z, zdot) -> (m,)``, pure, and its kernel (``kind``,
  ``params``) gives the same force;
- plant (`check_plant`): ``step(state, tau, t, dt) -> state``, a new state, deterministic.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from ._types import Vector
from .interaction.forces import agent_force
from .model import ManipulatorModel
from .observers import ForceEstimate, check_observer
from .plant import JointState, RobotPlant


def _rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


def _same(a: Any, b: Any, what: str) -> None:
    assert np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True), (
        f"{what} differs between two identical calls")


def _finite(value: Any, shape: tuple[int, ...], what: str) -> None:
    value = np.asarray(value)
    assert value.shape == shape, f"{what} must have shape {shape}, got {value.shape}"
    assert np.all(np.isfinite(value)), f"{what} is not finite"


def check_model(model: ManipulatorModel, theta: Vector, seed: int = 0) -> None:
    """Raise ``AssertionError`` naming the first broken rule of the model protocol."""
    n, m, p = model.nq, model.n_task, model.n_theta
    rng = _rng(seed)
    q, v, a = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    tau, f = rng.normal(0, 1, n), rng.normal(0, 1, m)
    kept = [x.copy() for x in (q, v, a, tau, f, theta)]
    calls = {
        "mass_matrix": (lambda: model.mass_matrix(q, theta), (n, n)),
        "coriolis_matrix": (lambda: model.coriolis_matrix(q, v, theta), (n, n)),
        "gravity": (lambda: model.gravity(q, theta), (n,)),
        "forward_kinematics": (lambda: model.forward_kinematics(q), (m,)),
        "jacobian": (lambda: model.jacobian(q), (m, n)),
        "jacobian_transpose_derivative": (lambda: model.jacobian_transpose_derivative(q, f),
                                          (n, n)),
        "forward_dynamics": (lambda: model.forward_dynamics(q, v, tau, theta), (n,)),
        "inverse_dynamics": (lambda: model.inverse_dynamics(q, v, a, theta), (n,)),
        "regressor": (lambda: model.regressor(q, v, a), (n, p)),
        "force_forward_dynamics": (
            lambda: model.force_forward_dynamics(q, v, tau, f, theta, -1.0), (n,)),
        "force_dynamics_derivatives.da_dx": (
            lambda: model.force_dynamics_derivatives(q, v, tau, f, theta, 1.0).da_dx,
            (n, 2 * n + m + p)),
    }
    for name, (call, shape) in calls.items():
        first = call()
        _finite(first, shape, name)
        _same(first, call(), name)
    for x, k in zip((q, v, a, tau, f, theta), kept, strict=True):
        assert np.array_equal(x, k), "a model call mutated its input"
    M = model.mass_matrix(q, theta)
    assert np.allclose(M, M.T) and np.linalg.eigvalsh(M)[0] > 0, "M(q, θ) is not SPD"
    # the dynamics' two directions agree: FD(q, v, ID(q, v, a)) = a
    np.testing.assert_allclose(
        model.forward_dynamics(q, v, model.inverse_dynamics(q, v, a, theta), theta), a,
        rtol=1e-8, atol=1e-8, err_msg="forward_dynamics does not invert inverse_dynamics")
    # an instance is the same arm
    twin = model.instance()
    _same(twin.forward_dynamics(q, v, tau, theta), model.forward_dynamics(q, v, tau, theta),
          "an instance's forward dynamics")


def check_controller(controller: Any, estimate: ForceEstimate, packet: Any, dt: float,
                     n: int, steps: int = 20) -> None:
    """The controller protocol: ``init()``, then ``step(state, t, estimate, packet)``."""
    def run() -> list[np.ndarray]:
        state, out = controller.init(), []
        for k in range(steps):
            kept_est, kept_packet = copy.deepcopy(estimate), copy.deepcopy(packet)
            kept_state = copy.deepcopy(state)
            state_new, tau = controller.step(state, k * dt, estimate, packet)
            for name in ("q", "v", "a", "f", "theta"):
                assert np.array_equal(getattr(estimate, name), getattr(kept_est, name)), (
                    "step() mutated its estimate")
            for field in getattr(packet, "__slots__", ()):
                assert np.array_equal(getattr(packet, field), getattr(kept_packet, field)), (
                    "step() mutated its packet")
            if kept_state is not None:
                for field in getattr(state, "__slots__", ()):
                    assert np.array_equal(getattr(state, field), getattr(kept_state, field)), (
                        "step() mutated the state passed in")
            _finite(tau, (n,), f"torque at step {k}")
            out.append(np.array(tau))
            state = state_new
        return out

    for k, (a, b) in enumerate(zip(run(), run(), strict=True)):
        _same(a, b, f"the torque at step {k}")


def check_channel(channel: Any, packets: list[Any], dt: float) -> None:
    """The channel protocol: ``init()``, ``step(state, t, packet) -> (state, delivered)``;
    what is delivered is None or one of the packets sent so far, unchanged."""
    def run() -> list[Any]:
        state, out = channel.init(), []
        for k, packet in enumerate(packets):
            state, delivered = channel.step(state, k * dt, packet)
            if delivered is not None:
                assert any(delivered is p for p in packets[:k + 1]), (
                    "a channel delivered something it was not sent")
            out.append(delivered)
        return out

    first, second = run(), run()
    assert [id(x) for x in first] == [id(x) for x in second], (
        "a channel delivered differently in two identical runs")


def check_agent(agent: Any, m: int, seed: int = 0) -> None:
    """The agent protocol: ``force(t, z, zdot)`` (m,), finite, pure, equal to its kernel's."""
    rng = _rng(seed)
    for t in (0.0, 0.37, 5.0):
        z, zdot = rng.normal(0, 1, m), rng.normal(0, 1, m)
        kept = (z.copy(), zdot.copy())
        f = agent.force(t, z, zdot)
        _finite(f, (m,), "the agent's force")
        _same(f, agent.force(t, z, zdot), "the agent's force")
        assert np.array_equal(z, kept[0]) and np.array_equal(zdot, kept[1]), (
            "force() mutated its input")
        out = np.empty(m)
        agent_force(agent.kind, agent.params, t, z, zdot, out, m)
        np.testing.assert_array_equal(out, f, err_msg="the agent's kernel gives another force")


def check_plant(plant: RobotPlant, q0: Vector, dt: float, steps: int = 20) -> None:
    """The plant protocol: ``step(state, tau, t, dt)`` returns a new, finite state of the same
    shapes, deterministically, without mutating its inputs."""
    n = q0.size

    def run() -> list[JointState]:
        state, out = JointState(q0.copy(), np.zeros(n)), []
        for k in range(steps):
            tau = np.sin(np.arange(1, n + 1) * k * dt * 3.0)
            kept = (state.q.copy(), state.v.copy(), tau.copy())
            new = plant.step(state, tau, k * dt, dt)
            assert new is not state, "step() must return a new state"
            assert (np.array_equal(state.q, kept[0]) and np.array_equal(state.v, kept[1])
                    and np.array_equal(tau, kept[2])), "step() mutated its input"
            _finite(new.q, (n,), "q")
            _finite(new.v, (n,), "v")
            out.append(new)
            state = new
        return out

    for a, b in zip(run(), run(), strict=True):
        _same(a.q, b.q, "the plant's q")
        _same(a.v, b.v, "the plant's v")


__all__ = ["check_agent", "check_channel", "check_controller",
           "check_model", "check_observer", "check_plant"]
