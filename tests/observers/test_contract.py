"""Every registered observer passes the conformance check, on both sides."""

import numpy as np
import pytest

from teleobs.observers import OBSERVERS, check_observer
from teleobs.scenarios import load_scenario
from teleobs.simulation.build import build_model, build_observer


@pytest.mark.parametrize("disc", ["kalman-bucy", "cd-ekf", "discrete"])
@pytest.mark.parametrize("side", ["master", "slave"])
@pytest.mark.parametrize("name", sorted(OBSERVERS))
def test_observer_conforms(name, side, disc):
    if name != "eaob" and disc != "kalman-bucy":
        pytest.skip("discretisation applies to the EAOB only")
    sc = load_scenario("paper/noise", {"observer": name, "eaob.discretisation": disc})
    model = build_model(sc)
    obs = build_observer(sc, model, side)
    assert isinstance(obs, OBSERVERS[name])
    check_observer(obs, np.array([0.3, 0.9]), sc.dt, model.n_task, model.n_theta)
    # and at the paper's singular start
    check_observer(obs, np.zeros(2), sc.dt, model.n_task, model.n_theta, steps=10)
