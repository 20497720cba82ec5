"""URDF robots end to end: the paper's arm through Pinocchio equals the closed form, and the
Panda and UR5 presets estimate the contact force and the unknown payload."""

from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from shared_runs import preset_run

from teleobs import load_scenario, simulate
from teleobs.metrics import compute_metrics
from teleobs.scenarios import ScenarioError
from teleobs.simulation import SIGNALS

# its module-scoped runs are costly, and shared with test_engines' robot golden cases: one
# worker takes them all
pytestmark = pytest.mark.xdist_group("robots")


def _backend_pair(args):
    pid, observer = args
    # 2 s: the equivalence of the two models is there from the first sample (1e-6 over a
    # transient, a contact and θ̂ adapting), and the readable Pinocchio loop is ~1 ms a sample
    sc = load_scenario(pid, {"observer": observer, "duration": 2.0})
    closed = simulate(sc)  # compiled closed form (held to the reference at 1e-9)
    pin = simulate(load_scenario(pid, {"observer": observer, "duration": 2.0,
                                       "model.backend": "pinocchio"}))
    worst = max(np.abs(getattr(pin, n) - getattr(closed, n)).max(initial=0.0)
                / (1.0 + np.abs(getattr(closed, n)).max(initial=0.0)) for n in SIGNALS)
    return closed.status, pin.status, closed.n_steps, pin.n_steps, worst


@pytest.mark.slow
def test_paper_arm_through_pinocchio_gives_the_closed_form_trajectories():
    cases = [("paper/nominal", "eaob"), ("paper/both", "eaob"), ("paper/nominal", "nicosia")]
    with ProcessPoolExecutor(2) as pool:
        for case, (s1, s2, n1, n2, worst) in zip(cases, pool.map(_backend_pair, cases),
                                                 strict=True):
            assert s1 == s2 and n1 == n2, case
            assert worst < 1e-6, (case, worst)


ROBOT_CASES = {"panda/payload": 1.5, "ur5/contact": 0.8}


@pytest.fixture(scope="module")
def robot_runs():
    # the same runs as two of test_engines' golden cases: simulated once (`shared_runs`)
    return {(pid, obs): compute_metrics(preset_run(pid, obs)) for pid in ROBOT_CASES
            for obs in ("eaob", "nicosia")}


@pytest.mark.slow
@pytest.mark.parametrize("pid", list(ROBOT_CASES))
def test_eaob_estimates_payload_and_contact_force(robot_runs, pid):
    m = robot_runs[(pid, "eaob")]
    assert m["status"] == "ok", m["reason"]
    mass = ROBOT_CASES[pid]
    assert abs(m["final_theta_s_hat"][0] - mass) < 0.05 * mass
    assert abs(m["final_theta_m_hat"][0]) < 0.05  # the master carries nothing
    assert max(m["f_e_estimation_rms"]["second_half"]) < 0.1
    # the contact is real: the wall pushes back with the operator's force
    np.testing.assert_allclose(m["final_f_e"], m["final_f_h"], atol=0.05 * 5.0)


@pytest.mark.slow
@pytest.mark.parametrize("pid", list(ROBOT_CASES))
def test_nicosia_with_the_nominal_model_is_far_worse(robot_runs, pid):
    eaob, nic = robot_runs[(pid, "eaob")], robot_runs[(pid, "nicosia")]
    assert nic["status"] != "diverged"
    assert max(nic["f_e_estimation_rms"]["second_half"]) > 10 * max(
        eaob["f_e_estimation_rms"]["second_half"])
    assert nic["final_theta_s_hat"] == [0.0]  # no adaptation: the payload stays unknown


def test_robot_presets_are_listed():
    from teleobs.scenarios import preset_ids

    assert {"panda/payload", "ur5/contact"} <= set(preset_ids())
    sc = load_scenario("panda/payload")
    assert len(sc.robot.q0) == 7 and len(sc.eaob.slave.Q) == 17


@pytest.mark.parametrize("changes, key", [
    ({"robot.name": "kuka"}, "robot.name"),
    ({"robot.name": "", "robot.urdf": "no/such.urdf"}, "robot.urdf"),
    ({"robot.tool_frame": "hand"}, "robot.tool_frame"),
    ({"robot.task_axes": [0, 3]}, "robot.task_axes"),
    ({"robot.q0": [0.0] * 6}, "robot.q0"),
    ({"eaob.slave.Q": [1.0] * 8}, "eaob.slave.Q"),
    ({"robot.slave_theta": [-1.0]}, "robot.slave_theta"),
    ({"model.backend": "pinocchio"}, "model.backend"),
    ({"environment.normal": [0.0, 0.0]}, "environment.normal"),
])
def test_bad_robot_keys_name_the_key(changes, key):
    with pytest.raises(ScenarioError) as exc:
        load_scenario("panda/payload", changes)
    assert str(exc.value).startswith(key + " = ") and "\n" not in str(exc.value)


def test_a_robot_default_of_the_wrong_size_must_be_set():
    from teleobs.scenarios import scenario_from_dict

    robot = {"kind": "urdf", "name": "panda", "theta": [0.0], "gravity": [0.0, 0.0, -9.81],
             "q0": [0.0] * 7, "v0": [0.0] * 7}
    with pytest.raises(ScenarioError, match=r"operator.amplitude = \(not set\): this robot "
                                            r"needs 3 entries"):
        scenario_from_dict({"robot": robot})


# Kalman-Bucy's 9 s of Pinocchio steps: slow (the other two keep the fast lane on the Panda)
@pytest.mark.parametrize("disc", [pytest.param("kalman-bucy", marks=pytest.mark.slow),
                                  "cd-ekf", "discrete"])
def test_every_discretisation_runs_the_panda(disc):
    tr = simulate(load_scenario("panda/payload", {"duration": 0.3,
                                                  "eaob.discretisation": disc}))
    assert tr.status != "diverged", tr.reason
    assert tr.q_s.shape == (301, 7) and tr.f_e_hat.shape == (301, 2)
    assert tr.theta_s_hat.shape == (301, 1)


@pytest.mark.parametrize("sign", [+1.0, -1.0])
def test_panda_eaob_jacobian_matches_finite_differences(sign, rng):
    from teleobs.simulation.build import build_model, build_observer

    sc = load_scenario("panda/payload")
    model = build_model(sc)
    obs = build_observer(sc, model, "master" if sign > 0 else "slave")
    for _ in range(3):
        x = np.concatenate((np.array(sc.robot.q0) + rng.uniform(-0.3, 0.3, 7),
                            rng.uniform(-1, 1, 7), rng.normal(0, 5, 2), [rng.uniform(0, 3)]))
        tau = rng.normal(0, 10, 7)
        f, F = obs.drift_and_jacobian(x, tau)

        def aba_drift(xx):
            # a second implementation of (17a): Pinocchio's ABA, not its derivatives
            q, v, ff, th = obs.split(xx)
            return np.concatenate((v, obs.model.force_forward_dynamics(q, v, tau, ff, th, sign),
                                   np.zeros(3)))

        np.testing.assert_allclose(f, aba_drift(x), rtol=1e-12, atol=1e-10)
        # the accelerations reach 1e3 rad/s² with ~1e-11 of round-off: a step of 1e-5 keeps the
        # difference quotient's noise near 1e-6
        eps = 1e-5
        F_fd = np.stack([(aba_drift(x + eps * e) - aba_drift(x - eps * e)) / (2 * eps)
                         for e in np.eye(x.size)], axis=1)
        np.testing.assert_allclose(F, F_fd, rtol=1e-5, atol=1e-5)


