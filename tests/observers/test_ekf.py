"""The pure filter functions against closed forms on linear systems."""

import numpy as np
from scipy.linalg import expm, solve_continuous_are

from teleobs.observers.ekf import correct, kalman_bucy, propagate


def _linear(A):
    return lambda x: (A @ x, A)


def test_correct_matches_scalar_kalman_closed_form():
    P, R, x, y = 4.0, 1.0, 2.0, 3.0
    mean, cov, innov = correct(np.array([x]), np.array([[P]]), np.array([y]), np.eye(1),
                               np.array([[R]]))
    K = P / (P + R)
    assert np.isclose(mean[0], x + K * (y - x))
    assert np.isclose(cov[0, 0], (1 - K) * P)
    assert np.isclose(innov[0], y - x)


def test_propagate_matches_van_loan():
    """Linear x' = A x with intensity Q: P(dt) = Φ P Φᵀ + ∫ Φ Q Φᵀ, by Van Loan's method."""
    A = np.array([[0.0, 1.0, 0.0], [-4.0, -0.5, 1.0], [0.0, 0.0, 0.0]])
    Q = np.diag([1e-3, 2e-2, 0.3])
    P0 = np.diag([1e-2, 1e-1, 1.0])
    x0 = np.array([0.2, -0.1, 0.5])
    dt = 1e-2
    mean, cov = propagate(x0, P0, _linear(A), Q, dt, substeps=10)
    Phi = expm(A * dt)
    n = 3
    big = np.zeros((2 * n, 2 * n))
    big[:n, :n], big[:n, n:], big[n:, n:] = -A, Q, A.T
    E = expm(big * dt)
    Qd = E[n:, n:].T @ E[:n, n:]
    np.testing.assert_allclose(mean, Phi @ x0, rtol=1e-10)
    np.testing.assert_allclose(cov, Phi @ P0 @ Phi.T + Qd, rtol=1e-9, atol=1e-14)
    np.testing.assert_array_equal(cov, cov.T)


def test_kalman_bucy_reaches_the_algebraic_riccati_solution():
    """Integrated long enough, (8b) settles at the continuous ARE's solution."""
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    H = np.array([[1.0, 0.0]])
    Q = np.diag([0.0, 1.0])
    R = np.array([[1e-2]])
    P = np.eye(2)
    x = np.zeros(2)
    for _ in range(400):
        x, P = kalman_bucy(x, P, _linear(A), Q, H, np.linalg.inv(R), np.zeros(1), 0.01, 4)
    P_are = solve_continuous_are(A.T, H.T, Q, R)
    np.testing.assert_allclose(P, P_are, rtol=1e-6)


def test_kalman_bucy_scalar_closed_form():
    """ẋ = 0, y = x + v: P(t) = P0 / (1 + P0 t / R); the estimate is the weighted mean."""
    P0, R, y, x0, t = 2.0, 0.5, 1.0, 0.0, 0.3
    x, P = kalman_bucy(np.array([x0]), np.array([[P0]]), _linear(np.zeros((1, 1))),
                       np.zeros((1, 1)), np.eye(1), np.array([[1 / R]]), np.array([y]), t, 50)
    Pt = P0 / (1 + P0 * t / R)
    assert np.isclose(P[0, 0], Pt, rtol=1e-8)
    # x(t) − y = (x0 − y) P(t) / P0
    assert np.isclose(x[0] - y, (x0 - y) * Pt / P0, rtol=1e-8)
