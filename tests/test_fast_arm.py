"""`teleobs.fast.arm.ArmEaob`, operation by operation, against the readable EAOB it overrides
(whole runs of the two are compared in tests/simulation/test_robots.py)."""

import numpy as np
import pytest

from teleobs.fast.arm import ArmEaob, _nis, _spd_solve
from teleobs.observers import ekf
from teleobs.scenarios import load_scenario
from teleobs.simulation.build import build_model, build_observer


def _pair(side, pid="panda/payload", **extra):
    sc = load_scenario(pid, extra)
    model = build_model(sc)
    return (build_observer(sc, model, side), build_observer(sc, model, side, ArmEaob),
            np.array(sc.robot.q0))


def _random_state(ref, q0, rng):
    n, m = ref.n, ref.m
    x = np.concatenate((q0 + rng.uniform(-0.3, 0.3, n), rng.uniform(-1, 1, n),
                        rng.normal(0, 5, m), rng.uniform(0.1, 3.0, ref.p)))
    A = rng.normal(0, 1, (x.size, x.size))
    # small enough for explicit RK4 on the Kalman–Bucy Riccati equation (h λ(P R⁻¹) < 2.8)
    P = A @ A.T / x.size * 1e-5 + np.eye(x.size) * 1e-6
    return x, P


def _close(a, b, tol=1e-12):
    scale = 1.0 + np.abs(b).max()
    assert np.abs(a - b).max() <= tol * scale, np.abs(a - b).max() / scale


@pytest.mark.parametrize("pid", ["panda/payload", "ur5/contact"])
@pytest.mark.parametrize("side", ["master", "slave"])
def test_each_filter_operation_equals_the_readable_one(pid, side, rng):
    ref, fast, q0 = _pair(side, pid, **{"eaob.substeps": 2})
    Q = ref.settings.Q
    for _ in range(3):
        x, P = _random_state(ref, q0, rng)
        tau = rng.normal(0, 10, ref.n)
        y = x[:ref.n] + rng.normal(0, 1e-3, ref.n)
        for got, want in [(fast._predict(x, P, tau, Q, 1e-3), ref._predict(x, P, tau, Q, 1e-3)),
                          (fast._predict(x, P, tau, 0 * Q, 1e-3),
                           ref._predict(x, P, tau, 0 * Q, 1e-3)),
                          # the Kalman–Bucy gain moves θ between RK4 stages
                          (fast._absorb(x, P, tau, y, 1e-3), ref._absorb(x, P, tau, y, 1e-3)),
                          (fast._correct(x, P, y), ref._correct(x, P, y))]:
            _close(got[0], want[0])
            _close(got[1], want[1])
        assert fast._nis(x, P, y, ref.R_d) == pytest.approx(ref._nis(x, P, y, ref.R_d),
                                                            rel=1e-12)


def test_inputs_are_not_mutated(rng):
    ref, fast, q0 = _pair("slave")
    x, P = _random_state(ref, q0, rng)
    tau, y = rng.normal(0, 10, ref.n), q0.copy()
    x0, P0, tau0 = x.copy(), P.copy(), tau.copy()
    fast._predict(x, P, tau, ref.settings.Q, 1e-3)
    fast._absorb(x, P, tau, y, 1e-3)
    fast._correct(x, P, y)
    np.testing.assert_array_equal(x, x0)
    np.testing.assert_array_equal(P, P0)
    np.testing.assert_array_equal(tau, tau0)


def test_solve_is_cholesky_with_an_lu_fallback(rng):
    A = rng.normal(0, 1, (7, 7))
    S, B = A @ A.T + np.eye(7), rng.normal(0, 1, (7, 17))
    np.testing.assert_allclose(_spd_solve(S, B), np.linalg.solve(S, B), rtol=1e-10, atol=1e-12)
    # indefinite: the Cholesky pivot fails and LU answers
    S2 = A + A.T
    np.testing.assert_allclose(_spd_solve(S2, B), np.linalg.solve(S2, B), rtol=1e-8, atol=1e-10)
    x, P = rng.normal(0, 1, 17), np.eye(17) * 1e-6
    y, R = x[:7] + 0.1, -np.eye(7)
    H = np.eye(7, 17)
    assert _nis(x, P, y, R) == pytest.approx(ekf.nis(x, P, y, H, R), rel=1e-10)
