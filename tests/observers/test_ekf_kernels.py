"""The filter kernels one by one against the dense numpy EKF of `observers.ekf` (the oracle),
and the EAOB's whole step (`eaob_kernels.eaob_step`) against the oracle's step, on the
closed-form arm and on a Pinocchio arm, in every discretisation."""

import math

import numpy as np
import pytest

from teleobs.model import Planar2R
from teleobs.observers import (
    DISCRETISATIONS,
    EaobSettings,
    EaobState,
    ExtendedActiveObserver,
    Measurement,
    ekf,
)
from teleobs.observers.ekf_kernels import cov_derivative, joseph_correct, nis
from teleobs.scenarios import load_scenario
from teleobs.simulation.build import build_model, build_observer


def _spd(rng, n, scale=1.0):
    A = rng.normal(size=(n, n))
    return scale * (A @ A.T + 0.1 * np.eye(n))


def _H(n, nx):
    return np.hstack((np.eye(n), np.zeros((n, nx - n))))


@pytest.mark.parametrize("kb", [False, True])
def test_cov_derivative_is_f_p_plus_p_ft_plus_q(kb, rng):
    n, nx = 3, 9
    x, y = rng.normal(size=nx), rng.normal(size=n)
    P, Q, R = _spd(rng, nx), _spd(rng, nx, 0.1), _spd(rng, n, 0.01)
    a, A = rng.normal(size=n), rng.normal(size=(n, nx))
    F = np.zeros((nx, nx))
    F[:n, n:2 * n] = np.eye(n)
    F[n:2 * n] = A
    want_x = np.concatenate((x[n:2 * n], a, np.zeros(nx - 2 * n)))
    want_P = F @ P + P @ F.T + Q
    if kb:
        K = P @ _H(n, nx).T @ np.linalg.inv(R)
        want_x = want_x + K @ (y - x[:n])
        want_P = want_P - K @ _H(n, nx) @ P
    out_x, out_P, work = np.empty(nx), np.empty((nx, nx)), np.empty((nx, nx))
    cov_derivative(x, P, a, A, Q, kb, y, np.linalg.inv(R), n, nx, out_x, out_P, work)
    np.testing.assert_allclose(out_x, want_x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out_P, want_P, rtol=1e-11, atol=1e-11)


def test_joseph_correct_and_nis_equal_the_oracle(rng):
    for n, nx in ((2, 8), (7, 17)):
        x, y = rng.normal(size=nx), rng.normal(size=n)
        P, R = _spd(rng, nx), _spd(rng, n, 0.01)
        want_x, want_P, _ = ekf.correct(x, P, y, _H(n, nx), R)
        want_nis = ekf.nis(x, P, y, _H(n, nx), R)
        L, r = np.empty((n, n)), np.empty(n)
        assert nis(x, P, y, R, L, r, n) == pytest.approx(want_nis, rel=1e-11)
        got_x, got_P = x.copy(), P.copy()
        joseph_correct(got_x, got_P, y, R, np.empty((nx, 2 * n)), L, np.empty((nx, nx)), r, n, nx)
        np.testing.assert_allclose(got_x, want_x, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(got_P, want_P, rtol=1e-10, atol=1e-12)
        np.testing.assert_array_equal(got_P, got_P.T)


def test_an_indefinite_innovation_covariance_is_a_numerical_error():
    P = -np.eye(8)
    with pytest.raises(ValueError, match="not positive definite"):
        nis(np.zeros(8), P, np.ones(2), 0.5 * np.eye(2), np.empty((2, 2)), np.empty(2), 2)


def _oracle_step(obs, x, P, dt, tau, y):
    """`ExtendedActiveObserver.step`'s mathematics by the dense numpy EKF."""
    st = obs.settings
    n, nx = obs.n, obs.nx
    H = _H(n, nx)
    drift_jac = lambda xx: obs.drift_and_jacobian(xx, tau)  # noqa: E731
    used = bool(np.isfinite(y).all())
    if st.discretisation == "kalman-bucy":
        if used and st.gate < math.inf and ekf.nis(x, P, y, H, obs.R_d) > st.gate:
            used = False
        if used:
            return ekf.kalman_bucy(x, P, drift_jac, st.Q, H, obs.R_inv, y, dt, st.substeps)
        return ekf.propagate(x, P, drift_jac, st.Q, dt, st.substeps)
    Q = st.Q if st.discretisation == "cd-ekf" else np.zeros_like(st.Q)
    x, P = ekf.propagate(x, P, drift_jac, Q, dt, st.substeps)
    if st.discretisation == "discrete":
        P = P + st.Q
    if used and st.gate < math.inf and ekf.nis(x, P, y, H, obs.R_d) > st.gate:
        used = False
    if used:
        x, P, _ = ekf.correct(x, P, y, H, obs.R_d)
    return x, P


def _observers():
    paper = Planar2R(link_lengths=(0.8, 1.1), gravity_vector=(0.0, -9.81))
    cases = []
    for disc in DISCRETISATIONS:
        settings = EaobSettings(Q=np.diag([1e-6] * 4 + [1.0, 1.0, 0.1, 0.1]),
                                R=np.diag([1e-5, 2e-5]), P0=np.eye(8) * 0.1,
                                theta0=np.array([1.0, 2.0]), f0=np.zeros(2), discretisation=disc,
                                gate=9.21)
        cases.append(pytest.param(ExtendedActiveObserver(paper, settings, -1.0),
                                  id=f"planar2r-{disc}"))
    for disc in DISCRETISATIONS:
        sc = load_scenario("panda/payload", {"eaob.discretisation": disc})
        obs = build_observer(sc, build_model(sc), "master")
        cases.append(pytest.param(obs, id=f"panda-{disc}", marks=pytest.mark.slow
                                  if disc != "cd-ekf" else ()))
    return cases


@pytest.mark.parametrize("obs", _observers())
@pytest.mark.parametrize("sample", ["used", "missing", "outlier"])
def test_the_eaob_step_equals_the_dense_oracle(obs, sample, rng):
    n, nx = obs.n, obs.nx
    q = rng.uniform(-1.0, 1.0, n)
    x = np.concatenate((q, rng.uniform(-0.5, 0.5, n), rng.normal(0, 2, obs.m),
                        np.abs(obs.settings.theta0) + 0.5))
    # Kalman–Bucy by explicit RK4 is stable only for h λ_max(P R⁻¹) below ~2.8 (`eaob`)
    P = _spd(rng, nx, 1e-8 if obs.settings.discretisation == "kalman-bucy" else 1e-3)
    tau = rng.normal(0, 2, n)
    y = q + 1e-3 * rng.normal(size=n)
    if sample == "missing":
        y[0] = np.nan
    elif sample == "outlier":
        y[-1] += 5.0
    want_x, want_P = _oracle_step(obs, x, P, 1e-3, tau, y)
    kept = (x.copy(), P.copy(), y.copy())
    state, est = obs.step(EaobState(0.0, x, P), Measurement(1e-3, y, tau))
    np.testing.assert_array_equal(x, kept[0])  # inputs are not mutated
    np.testing.assert_array_equal(P, kept[1])
    np.testing.assert_allclose(state.x, want_x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(state.P, want_P, rtol=1e-8, atol=1e-13)
    expected = {"used": 0, "missing": 1, "outlier": 2}[sample]
    if sample == "outlier" and obs.settings.gate == math.inf:
        expected = 0
    assert est.sample == expected
