"""The EAOB: exact Jacobian, reduction to a plain EKF, force and parameter recovery."""

import numpy as np
import pytest
from scipy.linalg import expm

from teleobs.interaction import Spring
from teleobs.model import Planar2R
from teleobs.observers import DISCRETISATIONS, EaobSettings, ExtendedActiveObserver, Measurement
from teleobs.observers.ekf import correct
from teleobs.plant import JointState, RobotPlant


def _settings(**kw):
    base = dict(Q=np.diag([1e-10] * 4 + [5.0, 5.0, 0.1, 0.1]), R=np.diag([1e-7, 1e-7]),
                P0=np.diag([1e-4] * 4 + [5.0, 5.0, 0.1, 0.1]), theta0=np.array([1.0, 2.0]),
                f0=np.zeros(2), dt=1e-3, discretisation="kalman-bucy", substeps=2)
    base.update(kw)
    return EaobSettings(**base)


@pytest.mark.parametrize("sign", [+1.0, -1.0], ids=["master", "slave"])
def test_jacobian_matches_finite_differences(model, sign, rng):
    obs = ExtendedActiveObserver(model, _settings(), sign)
    for _ in range(20):
        x = np.concatenate((rng.uniform(-3, 3, 2), rng.uniform(-2, 2, 2), rng.normal(size=2) * 3,
                            rng.uniform(0.5, 3, 2)))
        tau = rng.normal(size=2) * 5
        f, F = obs.drift_and_jacobian(x, tau)
        np.testing.assert_allclose(f, obs.drift(x, tau), rtol=1e-13, atol=1e-13)
        eps = 1e-6
        F_fd = np.stack([(obs.drift(x + eps * e, tau) - obs.drift(x - eps * e, tau)) / (2 * eps)
                         for e in np.eye(8)], axis=1)
        np.testing.assert_allclose(F, F_fd, rtol=1e-6, atol=1e-6)


def test_jacobian_force_block_sign():
    """∂q̈/∂f = s M⁻¹ Jᵀ: opposite on the two sides (the paper's ∓ is not relied on)."""
    m = Planar2R()
    x = np.array([0.3, 0.9, 0, 0, 0, 0, 1.0, 2.0])
    _, Fm = ExtendedActiveObserver(m, _settings(), +1.0).drift_and_jacobian(x, np.zeros(2))
    _, Fs = ExtendedActiveObserver(m, _settings(), -1.0).drift_and_jacobian(x, np.zeros(2))
    minv_jt = np.linalg.solve(m.mass_matrix(x[:2], x[6:]), m.jacobian(x[:2]).T)
    np.testing.assert_allclose(Fm[2:4, 4:6], minv_jt, rtol=1e-12)
    np.testing.assert_allclose(Fs[2:4, 4:6], -minv_jt, rtol=1e-12)


class PlainEkf:
    """A separate 4-state EKF on [q, v] with known force and θ, written from scratch here:
    its own drift, a finite-difference Jacobian, its own RK4 and Kalman–Bucy/CD-EKF forms."""

    def __init__(self, model, theta, f, sign, Q, R, dt, disc, substeps):
        self.m, self.theta, self.f, self.sign = model, theta, f, sign
        self.Q, self.R, self.dt, self.disc, self.sub = Q, R, dt, disc, substeps
        self.H = np.hstack((np.eye(2), np.zeros((2, 2))))

    def drift(self, x, tau):
        q, v = x[:2], x[2:]
        a = self.m.forward_dynamics(q, v, tau + self.sign * self.m.jacobian(q).T @ self.f,
                                    self.theta)
        return np.concatenate((v, a))

    def jac(self, x, tau, eps=1e-7):
        return np.stack([(self.drift(x + eps * e, tau) - self.drift(x - eps * e, tau)) / (2 * eps)
                         for e in np.eye(4)], axis=1)

    def step(self, x, P, y, tau):
        Rinv = np.linalg.inv(self.R)
        H = self.H
        kb = self.disc == "kalman-bucy"

        def d(x, P):
            F = self.jac(x, tau)
            dx = self.drift(x, tau)
            dP = F @ P + P @ F.T + (self.Q if self.disc != "discrete" else 0 * self.Q)
            if kb:
                dx = dx + P @ H.T @ Rinv @ (y - H @ x)
                dP = dP - P @ H.T @ Rinv @ H @ P
            return dx, dP

        h = self.dt / self.sub
        for _ in range(self.sub):
            k1 = d(x, P)
            k2 = d(x + h / 2 * k1[0], P + h / 2 * k1[1])
            k3 = d(x + h / 2 * k2[0], P + h / 2 * k2[1])
            k4 = d(x + h * k3[0], P + h * k3[1])
            x = x + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            P = P + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        P = (P + P.T) / 2
        if kb:
            return x, P
        if self.disc == "discrete":
            P = P + self.Q
        Rd = self.R / self.dt if self.disc == "cd-ekf" else self.R
        S = H @ P @ H.T + Rd
        K = P @ H.T @ np.linalg.inv(S)
        return x + K @ (y - H @ x), (np.eye(4) - K @ H) @ P


@pytest.mark.parametrize("disc", DISCRETISATIONS)
@pytest.mark.parametrize("sign", [+1.0, -1.0], ids=["master", "slave"])
def test_frozen_eaob_equals_plain_ekf(disc, sign):
    """Force and θ states with zero process noise and an exact initial value reduce the EAOB to
    a plain EKF on [q, v]: the q and v estimates must agree."""
    model = Planar2R()
    theta, f = np.array([1.0, 2.0]), np.array([1.5, -0.7])
    Q4 = np.diag([1e-6, 1e-6, 1e-3, 1e-3])
    R = np.diag([1e-5, 1e-5])
    Q8 = np.zeros((8, 8))
    Q8[:4, :4] = Q4
    P0 = np.zeros((8, 8))
    P0[:4, :4] = np.diag([1e-4, 1e-4, 1e-2, 1e-2])
    eaob = ExtendedActiveObserver(model, _settings(Q=Q8, R=R, P0=P0, theta0=theta, f0=f,
                                                   discretisation=disc), sign)
    plain = PlainEkf(model, theta, f, sign, Q4, R, 1e-3, disc, 2)
    plant = RobotPlant(model, theta, Spring(0.0, np.zeros(2)), sign, 4)
    rng = np.random.default_rng(7)
    x_true = JointState(np.array([0.4, 0.8]), np.zeros(2))
    q0 = x_true.q + np.array([0.01, -0.01])
    st = eaob.init(q0, np.zeros(2))
    x4, P4 = np.concatenate((q0, np.zeros(2))), P0[:4, :4].copy()
    tau = np.zeros(2)
    for k in range(400):
        t = k * 1e-3
        y = x_true.q + np.sqrt(1e-5) * rng.standard_normal(2)
        st, est = eaob.step(st, Measurement(t, y, tau))
        if k == 0:
            if disc != "kalman-bucy":
                x4, P4, _ = correct(x4, P4, y, plain.H, R / 1e-3 if disc == "cd-ekf" else R)
        else:
            x4, P4 = plain.step(x4, P4, y, tau)
        np.testing.assert_allclose(est.q, x4[:2], atol=1e-8)
        np.testing.assert_allclose(est.v, x4[2:], atol=1e-6)
        np.testing.assert_array_equal(est.f, f)
        np.testing.assert_array_equal(est.theta, theta)
        tau = np.array([np.sin(5 * t), np.cos(3 * t)]) * 2 + model.jacobian(x_true.q).T @ f * 0
        x_true = plant.step(x_true, tau, t, 1e-3)


def _excited_run(disc, theta0, steps=4000, force=(1.5, -1.0), sign=-1.0, q_theta=0.05):
    """Slave-side EAOB on an arm pushed by a constant force, with persistent excitation."""
    model = Planar2R()
    theta = np.array([1.0, 2.0])
    f_true = np.array(force)

    class Constant:
        def force(self, t, z, zdot):
            return f_true

    plant = RobotPlant(model, theta, Constant(), sign, 2)
    obs = ExtendedActiveObserver(model, _settings(
        Q=np.diag([1e-10] * 4 + [1.0, 1.0, q_theta, q_theta]),
        P0=np.diag([1e-4] * 4 + [5.0, 5.0, 0.5, 0.5]), theta0=np.array(theta0),
        discretisation=disc), sign)
    x = JointState(np.array([0.3, 1.2]), np.zeros(2))
    st = obs.init(x.q, x.v)
    tau = np.zeros(2)
    for k in range(steps):
        t = k * 1e-3
        st, est = obs.step(st, Measurement(t, x.q.copy(), tau))
        # PD around a moving set-point keeps the arm excited and bounded
        ref = np.array([0.3 + 0.5 * np.sin(2 * t), 1.2 + 0.4 * np.sin(3.1 * t)])
        tau = 40 * (ref - x.q) - 8 * x.v
        x = plant.step(x, tau, t, 1e-3)
    return est, f_true, theta


@pytest.mark.parametrize("disc", ["kalman-bucy", "cd-ekf"])
def test_constant_force_and_parameters_recovered(disc):
    est, f_true, theta = _excited_run(disc, theta0=[1.2, 2.4])
    np.testing.assert_allclose(est.f, f_true, atol=0.05)
    np.testing.assert_allclose(est.theta, theta, rtol=0.03)


def test_joseph_update_keeps_covariance_symmetric_psd(rng):
    A = rng.normal(size=(8, 8))
    P = A @ A.T + 1e-9 * np.eye(8)
    H = np.hstack((np.eye(2), np.zeros((2, 6))))
    for _ in range(200):
        _, P, _ = correct(np.zeros(8), P, rng.normal(size=2), H, 1e-12 * np.eye(2))
        P = P + 1e-9 * np.eye(8)
    np.testing.assert_array_equal(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0


def test_unknown_discretisation_is_rejected():
    with pytest.raises(ValueError, match="discretisation"):
        ExtendedActiveObserver(Planar2R(), _settings(discretisation="euler"), 1.0)


def test_discrete_covariance_prediction_is_transition_form():
    """The 'discrete' form predicts P⁻ = Φ P Φᵀ + Q with Φ of the linearised drift."""
    model = Planar2R()
    obs = ExtendedActiveObserver(model, _settings(discretisation="discrete", substeps=8), 1.0)
    st = obs.init(np.array([0.2, 0.7]), np.zeros(2))
    x0 = st.x
    _, F = obs.drift_and_jacobian(x0, np.zeros(2))
    Phi = expm(F * 1e-3)
    # a measurement equal to the prediction with a huge R leaves P ≈ P⁻
    huge = ExtendedActiveObserver(model, _settings(discretisation="discrete", substeps=8,
                                                   R=np.eye(2) * 1e12), 1.0)
    st2, _ = huge.step(huge.init(x0[:2], x0[2:4]), Measurement(1e-3, x0[:2], np.zeros(2)))
    expected = Phi @ st.P @ Phi.T + huge.settings.Q
    np.testing.assert_allclose(st2.P, expected, rtol=1e-4, atol=1e-12)
