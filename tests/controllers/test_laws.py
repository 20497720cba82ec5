"""The control laws' kernels against the paper's equations written here in numpy, from the
model's separate terms (M, C, g, J): the master law (11), (13) and the slave law (12), (14)."""

import numpy as np
import pytest

from teleobs.channel import MasterToSlave, SlaveToMaster
from teleobs.controllers import (
    MasterForceController,
    MasterGains,
    SlaveGains,
    SlavePositionController,
)
from teleobs.model import Planar2R
from teleobs.observers import ForceEstimate
from teleobs.scenarios import load_scenario
from teleobs.simulation.build import build_model


def _models():
    sc = load_scenario("panda/payload")
    return [Planar2R(link_lengths=(0.8, 1.2), gravity_vector=(0.0, -9.81)), build_model(sc)]


def _estimate(model, rng):
    n, m, p = model.nq, model.n_task, model.n_theta
    return ForceEstimate(q=rng.uniform(-1, 1, n), v=rng.uniform(-1, 1, n),
                         a=rng.normal(0, 1, n), f=rng.normal(0, 2, m),
                         theta=np.abs(rng.normal(1.0, 0.2, p)))


def _tau_id(model, q, v, a, theta):
    # M a + C v + g from the separate terms
    return model.mass_matrix(q, theta) @ a + model.coriolis_matrix(q, v, theta) @ v \
        + model.gravity(q, theta)


@pytest.mark.parametrize("model", _models(), ids=["planar2r", "panda"])
def test_master_law_is_eqs_11_and_13(model, rng):
    n = model.nq
    g = MasterGains(*(np.diag(rng.uniform(0.1, 2.0, n)) for _ in range(4)))
    dt, q_ref = 1e-3, rng.normal(0, 0.1, n)
    ctrl = MasterForceController(model, g, dt, q_ref)
    state = ctrl.init()
    integral = np.zeros(n)
    for k in range(3):
        est = _estimate(model, rng)
        f_e = rng.normal(0, 2, model.n_task)
        state, tau = ctrl.step(state, k * dt, est, SlaveToMaster(f_e))
        J = model.jacobian(est.q)
        err = J.T @ (est.f - f_e)
        integral = integral + dt * err
        q_f = g.K_mc @ err + g.K_mic @ integral                                  # (13b)
        a_m = -g.K_md @ est.v + g.K_mp @ (q_ref + q_f - est.q)                   # (13a)
        want = _tau_id(model, est.q, est.v, a_m, est.theta) - J.T @ est.f       # (11)
        np.testing.assert_allclose(tau, want, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(state.integral, integral, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("model", _models(), ids=["planar2r", "panda"])
def test_slave_law_is_eqs_12_and_14(model, rng):
    n = model.nq
    g = SlaveGains(np.diag(rng.uniform(1, 30, n)), np.diag(rng.uniform(10, 300, n)))
    ctrl = SlavePositionController(model, g)
    est = _estimate(model, rng)
    packet = MasterToSlave(rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.normal(0, 1, n))
    _, tau = ctrl.step(ctrl.init(), 0.0, est, packet)
    a_s = packet.a + g.K_sd @ (packet.v - est.v) + g.K_sp @ (packet.q - est.q)   # (14)
    want = _tau_id(model, est.q, est.v, a_s, est.theta) + model.jacobian(est.q).T @ est.f
    np.testing.assert_allclose(tau, want, rtol=1e-9, atol=1e-9)                    # (12)
