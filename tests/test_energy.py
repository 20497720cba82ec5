"""The physical energy audit of `metrics.energy_audit`, against closed forms."""

import numpy as np
import pytest

from teleobs.metrics import compute_metrics, energy_audit
from teleobs.model.registry import ROBOTS
from teleobs.scenarios import load_scenario
from teleobs.simulation import simulate


@pytest.fixture(scope="module")
def nominal():
    sc = load_scenario("paper/nominal", {"duration": 3.0})
    return sc, simulate(sc)


def test_the_spring_stores_what_the_slave_put_in(nominal):
    """∫ f_e · Ż_s dt of f_e = k (Z_s − rest) is the change of ½ k |Z_s − rest|²."""
    sc, traj = nominal
    k, rest = sc.environment.stiffness, np.array(sc.environment.rest)
    stored = 0.5 * k * np.sum((traj.z_s - rest) ** 2, axis=1)
    e = energy_audit(traj)
    assert e["environment_in"] == pytest.approx(stored[-1] - stored[0], rel=1e-4, abs=1e-6)


def test_the_operators_energy_matches_the_jacobian(nominal):
    """A second way to Ż_m: J(q_m) v_m from the true joint state."""
    sc, traj = nominal
    model = ROBOTS["planar2r"](sc.robot, "closed-form")
    zdot = np.array([model.jacobian(q) @ v for q, v in zip(traj.q_m, traj.v_m, strict=True)])
    power = np.sum(traj.f_h * zdot, axis=1)
    expected = np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(traj.t))
    e = energy_audit(traj)
    assert e["operator_in"] == pytest.approx(expected, rel=1e-3)
    assert e["teleoperator"]["final"] == pytest.approx(e["operator_in"] - e["environment_in"])
    assert e["teleoperator"]["min"] <= e["teleoperator"]["final"]
    assert compute_metrics(traj)["energy"] == e


def test_a_run_too_short_has_no_audit():
    traj = simulate(load_scenario("paper/nominal", {"duration": 0.001}))
    assert energy_audit(traj)["operator_in"] is None
