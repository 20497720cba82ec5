"""The closed-form 2-link model against its identities and against finite differences."""

import numpy as np
import pytest

from teleobs.model import ManipulatorModel, Planar2R


def _random_point(rng):
    q = rng.uniform(-np.pi, np.pi, 2)
    v = rng.uniform(-3, 3, 2)
    a = rng.uniform(-5, 5, 2)
    theta = rng.uniform(0.3, 3.0, 2)
    return q, v, a, theta


def _fd(fun, x, eps=1e-6):
    """Central finite-difference Jacobian of fun at x."""
    cols = []
    for i in range(x.size):
        d = np.zeros_like(x)
        d[i] = eps
        cols.append((fun(x + d) - fun(x - d)) / (2 * eps))
    return np.stack(cols, axis=-1)


def test_satisfies_protocol(model):
    assert isinstance(model, ManipulatorModel)


def test_paper_mass_matrix_is_eq_15():
    q = np.array([0.3, 0.7])
    theta = np.array([1.0, 2.0])
    c2 = np.cos(0.7)
    expected = np.array([[1.0 + 4.0 + 4.0 * c2, 2.0 + 2.0 * c2], [2.0 + 2.0 * c2, 2.0]])
    np.testing.assert_allclose(Planar2R().mass_matrix(q, theta), expected, rtol=1e-15)


def test_paper_coriolis_product_is_eq_15():
    q, v, theta = np.array([0.3, 0.7]), np.array([0.4, -1.1]), np.array([1.0, 2.0])
    s2 = np.sin(0.7)
    # the paper's V of (15)
    V = np.array([[-2 * 2.0 * v[1] * s2, -2.0 * v[1] * s2], [2.0 * v[0] * s2, 0.0]])
    np.testing.assert_allclose(Planar2R().coriolis_matrix(q, v, theta) @ v, V @ v, rtol=1e-14)


def test_mass_matrix_symmetric_positive_definite(model, rng):
    for _ in range(50):
        q, _, _, theta = _random_point(rng)
        M = model.mass_matrix(q, theta)
        np.testing.assert_array_equal(M, M.T)
        assert np.all(np.linalg.eigvalsh(M) > 0)


def test_mdot_minus_2c_is_skew(model, rng):
    for _ in range(50):
        q, v, _, theta = _random_point(rng)
        # Ṁ = Σ_j ∂M/∂q_j v_j by finite differences along v
        eps = 1e-6
        mdot = (model.mass_matrix(q + eps * v, theta) - model.mass_matrix(q - eps * v, theta)) / (
            2 * eps
        )
        N = mdot - 2 * model.coriolis_matrix(q, v, theta)
        np.testing.assert_allclose(N, -N.T, atol=1e-8)
        assert abs(v @ N @ v) < 1e-7  # finite-difference noise of Ṁ


def test_forward_and_inverse_dynamics_agree(model, rng):
    for _ in range(50):
        q, v, a, theta = _random_point(rng)
        tau = model.inverse_dynamics(q, v, a, theta)
        np.testing.assert_allclose(model.forward_dynamics(q, v, tau, theta), a, rtol=1e-12,
                                   atol=1e-12)
        M = model.mass_matrix(q, theta)
        nle = model.coriolis_matrix(q, v, theta) @ v + model.gravity(q, theta)
        np.testing.assert_allclose(tau, M @ a + nle, rtol=1e-13, atol=1e-12)


def test_regressor_is_linear_in_theta(model, rng):
    for _ in range(50):
        q, v, a, theta = _random_point(rng)
        np.testing.assert_allclose(model.regressor(q, v, a) @ theta,
                                   model.inverse_dynamics(q, v, a, theta), rtol=1e-13, atol=1e-12)


def test_gravity_is_gradient_of_potential(model, rng):
    # point masses: U = −m1 g_w·p1 − m2 g_w·Z, with m_i = θ_i / l_i²
    l1, l2 = model.link_lengths
    gw = np.array(model.gravity_vector)
    for _ in range(20):
        q, _, _, theta = _random_point(rng)

        def potential(qq, theta=theta):
            p1 = l1 * np.array([np.cos(qq[0]), np.sin(qq[0])])
            p2 = model.forward_kinematics(qq)
            return -(theta[0] / l1**2) * gw @ p1 - (theta[1] / l2**2) * gw @ p2

        grad = _fd(lambda qq: np.atleast_1d(potential(qq)), q)[0]
        np.testing.assert_allclose(model.gravity(q, theta), grad, atol=1e-7)


def test_jacobian_is_derivative_of_kinematics(model, rng):
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 2)
        np.testing.assert_allclose(model.jacobian(q), _fd(model.forward_kinematics, q), atol=1e-8)
        l1, l2 = model.link_lengths
        assert np.linalg.det(model.jacobian(q)) == pytest.approx(l1 * l2 * np.sin(q[1]), abs=1e-12)


def test_jacobian_transpose_derivative(model, rng):
    for _ in range(20):
        q, f = rng.uniform(-np.pi, np.pi, 2), rng.normal(size=2) * 5
        expected = _fd(lambda qq: model.jacobian(qq).T @ f, q)
        np.testing.assert_allclose(model.jacobian_transpose_derivative(q, f), expected, atol=1e-7)


def test_forward_dynamics_derivatives_against_finite_differences(model, rng):
    for _ in range(30):
        q, v, _, theta = _random_point(rng)
        tau = rng.normal(size=2) * 10
        d = model.forward_dynamics_derivatives(q, v, tau, theta)
        np.testing.assert_allclose(d.a, model.forward_dynamics(q, v, tau, theta), rtol=1e-12)
        fd = model.forward_dynamics
        np.testing.assert_allclose(d.da_dq, _fd(lambda x: fd(x, v, tau, theta), q), atol=1e-6)
        np.testing.assert_allclose(d.da_dv, _fd(lambda x: fd(q, x, tau, theta), v), atol=1e-6)
        np.testing.assert_allclose(d.da_dtau, _fd(lambda x: fd(q, v, x, theta), tau), atol=1e-7)
        np.testing.assert_allclose(d.da_dtheta, _fd(lambda x: fd(q, v, tau, x), theta),
                                   rtol=1e-5, atol=1e-6)


def test_singular_configuration_is_stretched_arm():
    m = Planar2R()
    assert np.linalg.matrix_rank(m.jacobian(np.zeros(2))) == 1
    np.testing.assert_allclose(m.forward_kinematics(np.zeros(2)), [2.0, 0.0])
