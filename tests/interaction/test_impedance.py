"""The impedance operator: a hand of stiffness K and damping B on a piecewise-linear path."""

import numpy as np
import pytest

from teleobs.interaction import OPERATORS, Impedance
from teleobs.scenarios import ScenarioError, load_scenario
from teleobs.simulation import simulate
from teleobs.simulation.build import build_operator

K, B = 200.0, 10.0
PATH = np.array([[0.5, 1.0, 0.0], [1.5, 1.2, 0.4], [2.0, 1.2, 0.4]])


def _ref(t):
    """z_ref and ż_ref of PATH, written out by hand."""
    if t < 0.5:
        return np.array([1.0, 0.0]), np.zeros(2)
    if t < 1.5:
        rate = np.array([0.2, 0.4])
        return np.array([1.0, 0.0]) + (t - 0.5) * rate, rate
    return np.array([1.2, 0.4]), np.zeros(2)


@pytest.mark.parametrize("t", [0.0, 0.49, 0.5, 0.75, 1.0, 1.49, 1.5, 1.7, 2.0, 9.0])
def test_force_is_stiffness_and_damping_about_the_path(t):
    hand = Impedance(K, B, PATH)
    z, zdot = np.array([0.9, 0.1]), np.array([0.3, -0.2])
    ref, rate = _ref(t)
    np.testing.assert_allclose(hand.force(t, z, zdot), K * (ref - z) + B * (rate - zdot),
                               rtol=0, atol=1e-12)
    # on the path, moving with it: no force
    np.testing.assert_allclose(hand.force(t, ref, rate), 0.0, atol=1e-12)


def test_an_empty_path_holds_the_start():
    sc = load_scenario("paper/nominal", {"operator.kind": "impedance"})
    hand = build_operator(sc)
    assert isinstance(hand, OPERATORS["impedance"])
    traj = simulate(load_scenario("paper/nominal", {"operator.kind": "impedance",
                                                    "duration": 0.5}))
    np.testing.assert_allclose(traj.f_h[0], 0.0, atol=1e-12)  # it starts where it is held
    # the spring pulls the slave, the hand holds the master: a force grows against the motion
    assert np.abs(traj.f_h[-1]).max() > 0.01


def test_the_engines_agree_on_a_path():
    changes = {"operator.kind": "impedance", "duration": 1.0,
               "operator.path": [[0.0, 2.0, 0.0], [1.0, 1.8, 0.3]]}
    sc = load_scenario("paper/nominal", changes)
    fast, ref = simulate(sc, engine="fast"), simulate(sc, engine="reference")
    assert fast.engine == "fast" and ref.engine == "reference"
    for name in ("q_m", "q_s", "f_h", "f_e_hat", "tau_m"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=0, atol=1e-9)
    # at t = 0 the arm is at rest on the path's start [2, 0]: only the path's rate pulls
    np.testing.assert_allclose(ref.z_m[0], [2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(ref.f_h[0], B * np.array([-0.2, 0.3]), atol=1e-9)


@pytest.mark.parametrize(("changes", "words"), [
    ({"operator.path": [[0.0, 1.0]]}, "expected waypoints of 3 numbers"),
    ({"operator.path": [[1.0, 1.0, 0.0], [0.5, 1.0, 0.0]]}, "increasing"),
    ({"operator.path": [[-1.0, 1.0, 0.0]]}, "increasing"),
    ({"operator.kind": "robot"}, "operator.kind = 'robot'"),
    ({"operator.stiffness": -1}, "operator.stiffness = -1"),
])
def test_bad_operator_keys(changes, words):
    with pytest.raises(ScenarioError) as err:
        load_scenario("paper/nominal", {"operator.kind": "impedance", **changes})
    assert words in str(err.value) and "\n" not in str(err.value)
