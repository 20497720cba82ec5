"""The ESO is the Kalman–Bucy filter of its own state model with the gain frozen at steady
state: the EKF's Riccati equation converges to the algebraic Riccati equation's solution, and
the ESO given that gain is the frozen-gain filter, sample for sample."""

import numpy as np
from scipy.linalg import solve_continuous_are

from teleobs.model import Planar2R
from teleobs.observers import EsoObserver, EsoSettings, Measurement
from teleobs.observers.ekf import kalman_bucy
from teleobs.plant import JointState, RobotPlant

THETA = np.array([1.0, 2.0])
Q0 = np.array([0.3, 1.2])  # away from the singularity
DT, SUB = 1e-3, 4
#: the torque's random-walk intensity ((N·m)²/s) and the sensor's (rad²·s)
Q_D, R_C = 1e2, 1e-8


def _linear(M0):
    """``A``, ``C`` of the ESO's model ``[q, v, d]`` at rest in the horizontal plane (no
    gravity, no Coriolis at v = 0): ``q̇ = v``, ``v̇ = M⁻¹ (τ + d)``, ``ḋ = w``."""
    A = np.zeros((6, 6))
    A[:2, 2:4] = np.eye(2)
    A[2:4, 4:] = np.linalg.inv(M0)
    C = np.hstack((np.eye(2), np.zeros((2, 4))))
    return A, C


def _steady_gain(M0):
    A, C = _linear(M0)
    Q = np.diag([0.0, 0.0, 0.0, 0.0, Q_D, Q_D])
    R = R_C * np.eye(2)
    P = solve_continuous_are(A.T, C.T, Q, R)
    return P, P @ C.T / R_C, A, C, Q, R


def test_the_ekfs_riccati_equation_settles_on_the_algebraic_one():
    M0 = Planar2R().mass_matrix(Q0, THETA)
    P_inf, K, A, C, Q, R = _steady_gain(M0)
    # the filter is stable: every pole of A − K C in the left half-plane
    assert np.linalg.eigvals(A - K @ C).real.max() < -10.0
    P = np.diag([1e-4, 1e-4, 1e-2, 1e-2, 1.0, 1.0])
    x = np.zeros(6)
    # explicit RK4 on this Riccati equation needs h λ(P R⁻¹) < 2.8: 20 substeps
    for _ in range(1500):  # 1.5 s: ~20 times the slowest pole's time constant
        x, P = kalman_bucy(x, P, lambda z: (A @ z, A), Q, C, np.linalg.inv(R), np.zeros(2),
                           DT, 20)
    np.testing.assert_allclose(P, P_inf, rtol=0, atol=1e-9 * np.abs(P_inf).max())


def _frozen_gain_filter(model, K, ys, taus):
    """The EKF's mean equation with its gain frozen, ``ẑ̇ = f(ẑ, τ) + K (y(t) − C ẑ)``, RK4
    with ``y`` linear between samples (numpy, the model's readable dynamics)."""
    z = np.concatenate((ys[0], np.zeros(4)))
    out = [z.copy()]

    def f(z, tau, y):
        q, v, d = z[:2], z[2:4], z[4:]
        drift = np.concatenate((v, model.forward_dynamics(q, v, tau + d, THETA), np.zeros(2)))
        return drift + K @ (y - q)

    h = DT / SUB
    for k in range(1, len(ys)):
        y0, y1, tau = ys[k - 1], ys[k], taus[k]
        for i in range(SUB):
            def y_at(c, i=i, y0=y0, y1=y1):
                return y0 + (i + c) / SUB * (y1 - y0)
            k1 = f(z, tau, y_at(0.0))
            k2 = f(z + 0.5 * h * k1, tau, y_at(0.5))
            k3 = f(z + 0.5 * h * k2, tau, y_at(0.5))
            k4 = f(z + h * k3, tau, y_at(1.0))
            z = z + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(z.copy())
    return np.array(out)


def test_the_eso_given_the_steady_gain_is_the_frozen_gain_ekf():
    """On an arm that moves under a torque and a pushing hand (3 s, 0.3 rad), the ESO's state
    equals the frozen-gain EKF's to 1e-9 of its peak."""
    model = Planar2R()
    _, K, *_ = _steady_gain(model.mass_matrix(Q0, THETA))
    hand = type("Hand", (), {"force": staticmethod(
        lambda t, z, zd: np.array([1.0 + 0.5 * np.sin(3.0 * t), -0.5]))})()
    plant = RobotPlant(model, THETA, hand, 1.0, substeps=4)
    x, held, ys, taus = JointState(Q0.copy(), np.zeros(2)), np.zeros(2), [], []
    for k in range(3000):
        ys.append(x.q.copy())
        taus.append(held)  # the torque over the period that ends at this sample
        held = np.array([0.8 * np.sin(2.0 * k * DT), 0.5 * np.cos(3.0 * k * DT)])
        x = plant.step(x, held, k * DT, DT)
    ys, taus = np.array(ys), np.array(taus)
    assert np.abs(ys - Q0).max() > 0.3
    eso = EsoObserver(model, EsoSettings(K, 1, THETA, DT, substeps=SUB), 1.0)
    state, z = eso.init(ys[0], np.zeros(2)), []
    for k in range(len(ys)):
        state, _ = eso.step(state, Measurement(k * DT, ys[k], taus[k]))
        z.append(state.z)
    z, ref = np.array(z), _frozen_gain_filter(model, K, ys, taus)
    scale = np.abs(ref).max(axis=0)
    assert np.all(np.abs(z - ref).max(axis=0) <= 1e-9 * scale)
    # the external torque is estimated: not a trivial agreement of zeros
    assert np.abs(ref[-1, 4:]).min() > 0.1
