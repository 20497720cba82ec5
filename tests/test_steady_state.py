"""The steady state is the physics: f_e → f_h, so Z_s → rest + f_h / k (20 s runs, EAOB).

The variations below settle robustly: the same outcome when q0 is moved by 1e-12 … 1e-6 rad.
Some set-ups are knife-edge instead (`environment.rest = [0.5, 0.8]`, `stiffness = 10`): a
1e-12 rad change of q0 decides between settling and winding around (see the README).
"""

import numpy as np
import pytest

from teleobs import compute_metrics, load_scenario, simulate

SETTLING = {
    "paper": {},
    "amplitude": {"operator.amplitude": [1.0, -1.0]},
    "amplitude-2": {"operator.amplitude": [1.5, 1.0]},
    "soft": {"environment.stiffness": 2.0, "operator.amplitude": [0.5, 0.5]},
    "all-three": {"environment.stiffness": 20.0, "environment.rest": [1.2, 0.3],
                  "operator.amplitude": [2.0, 4.0]},
}
# k = 3 N/m puts rest + f_h/k at (1.67, 1.67) m, 2.36 m away: beyond the 2 m reach, so the
# contact force can never meet the operator's.
NOT_SETTLING = {"unreachable": {"environment.stiffness": 3.0}}


def _run(args):
    pid, changes = args
    sc = load_scenario(pid, {"duration": 20.0, "observer": "eaob", **changes})
    traj = simulate(sc)
    return sc, traj.status, traj.reason, compute_metrics(traj)


@pytest.fixture(scope="module")
def runs():
    jobs = {name: ("paper/nominal", ch) for name, ch in {**SETTLING, **NOT_SETTLING}.items()}
    jobs["params"] = ("paper/params", {})
    return {name: _run(job) for name, job in jobs.items()}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SETTLING))
def test_contact_force_meets_operator_force(runs, name):
    sc, status, reason, m = runs[name]
    assert status == "ok", reason
    f_h, f_e = np.array(m["final_f_h"]), np.array(m["final_f_e"])
    np.testing.assert_array_less(np.abs(f_e - f_h), 0.03 * np.abs(f_h))
    target = np.array(sc.environment.rest) + f_h / sc.environment.stiffness
    np.testing.assert_array_less(np.abs(np.array(m["final_z_s"]) - target), 5e-3)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(NOT_SETTLING))
def test_a_run_that_does_not_settle_says_so(runs, name):
    _, status, reason, m = runs[name]
    assert status == "unsettled"
    assert reason.startswith("f_h - f_e^ over the last 1 s")
    assert np.abs(np.array(m["final_f_e"]) - np.array(m["final_f_h"])).max() > 0.06


@pytest.mark.slow
def test_parameters_converge_in_the_params_case(runs):
    sc, status, reason, m = runs["params"]
    assert sc.model.theta_scale == 1.2
    for side in ("final_theta_m_hat", "final_theta_s_hat"):
        np.testing.assert_allclose(m[side], [1.0, 2.0], rtol=0.10)


@pytest.mark.slow
def test_parameters_start_at_the_variation():
    traj = simulate(load_scenario("paper/params", {"duration": 0.01}))
    np.testing.assert_allclose(traj.theta_m_hat[0], [1.2, 2.4])
    np.testing.assert_allclose(traj.theta_s_hat[0], [1.2, 2.4])
