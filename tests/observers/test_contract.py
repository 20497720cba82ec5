"""Every registered observer passes the conformance check, on both sides."""

import numpy as np
import pytest

from teleobs.observers import DISCRETISATIONS, OBSERVERS, check_observer
from teleobs.observers.eaob import FORMS
from teleobs.scenarios import load_scenario
from teleobs.simulation.build import build_model, build_observer

#: (observer, EAOB discretisation, order, form): every registered observer, the EAOB in each
#: discretisation, order and covariance form
CASES = ([("eaob", d, 1, f) for d in DISCRETISATIONS for f in FORMS]
         + [("eaob", "cd-ekf", S, f) for S in (2, 3) for f in FORMS]
         + [(n, "cd-ekf", 1, "standard") for n in OBSERVERS if n != "eaob"])


@pytest.mark.parametrize("side", ["master", "slave"])
@pytest.mark.parametrize("name, disc, order, form", CASES)
def test_observer_conforms(name, side, disc, order, form):
    sc = load_scenario("paper/noise", {"observer": name, "eaob.discretisation": disc,
                                       "eaob.order": order, "eaob.form": form})
    model = build_model(sc)
    obs = build_observer(sc, model, side)
    assert isinstance(obs, OBSERVERS[name])
    # whether its θ is an estimate: the run summary and the report show "–" where it is not
    assert OBSERVERS[name].estimates_theta is (name in ("eaob", "eaob-ukf"))
    check_observer(obs, np.array([0.3, 0.9]), sc.dt, model.n_task, model.n_theta)
    # and at the paper's singular start
    check_observer(obs, np.zeros(2), sc.dt, model.n_task, model.n_theta, steps=10)


@pytest.mark.parametrize("pid", ["panda/payload", "ur5/contact"])
@pytest.mark.parametrize("name", sorted(OBSERVERS))
def test_observer_conforms_on_urdf_robots(pid, name):
    sc = load_scenario(pid, {"observer": name})
    model = build_model(sc)
    obs = build_observer(sc, model, "slave")
    check_observer(obs, np.array(sc.robot.q0), sc.dt, model.n_task, model.n_theta, steps=15)


@pytest.mark.parametrize("disc, order, form", [(d, 1, "standard") for d in DISCRETISATIONS]
                         + [("cd-ekf", 3, "standard"), ("cd-ekf", 1, "sqrt"),
                            ("cd-ekf", 3, "sqrt")])
@pytest.mark.parametrize("side", ["master", "slave"])
def test_eaob_on_a_pinocchio_arm_conforms(side, disc, order, form):
    sc = load_scenario("panda/payload", {"eaob.discretisation": disc, "eaob.order": order,
                                         "eaob.form": form})
    model = build_model(sc)
    obs = build_observer(sc, model, side)
    check_observer(obs, np.array(sc.robot.q0), sc.dt, model.n_task, model.n_theta, steps=15)
