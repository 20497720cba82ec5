"""The true arm's integrator, the agents and the sensor."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from teleobs.interaction import FilteredStep, Spring
from teleobs.model import Planar2R
from teleobs.plant import JointState, PositionSensor, RobotPlant

FREE = Spring(0.0, np.zeros(2))


def _reference(plant, x, tau, dt):
    # a second implementation: M a = τ + s Jᵀ f − C v − g from the model's separate terms
    m, th = plant.model, plant.theta

    def rhs(t, s):
        q, v = s[:2], s[2:]
        f = plant.agent.force(t, m.forward_kinematics(q), m.jacobian(q) @ v)
        b = tau + plant.force_sign * m.jacobian(q).T @ f - m.coriolis_matrix(q, v, th) @ v \
            - m.gravity(q, th)
        return np.concatenate((v, np.linalg.solve(m.mass_matrix(q, th), b)))

    sol = solve_ivp(rhs, (0.0, dt), np.concatenate((x.q, x.v)), method="DOP853", rtol=1e-13,
                    atol=1e-14)
    return sol.y[:, -1]


@pytest.mark.parametrize("substeps, tol", [(2, 1e-9), (4, 1e-10)])
def test_rk4_accuracy_over_one_sample(substeps, tol, rng):
    """Stated accuracy: with 2 substeps the state after one 1 ms sample is within 1e-9 of
    DOP853 at rtol 1e-13, for speeds up to 5 rad/s and torques up to 50 N·m."""
    plant = RobotPlant(Planar2R(), np.array([1.0, 2.0]), Spring(5.0, np.ones(2)), -1.0, substeps)
    worst = 0.0
    for _ in range(30):
        x = JointState(rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2))
        tau = rng.uniform(-50, 50, 2)
        new = plant.step(x, tau, 0.0, 1e-3)
        worst = max(worst, np.abs(np.concatenate((new.q, new.v)) - _reference(plant, x, tau,
                                                                            1e-3)).max())
    assert worst < tol


@pytest.mark.parametrize("gravity", [(0.0, 0.0), (0.0, -9.81)])
def test_energy_conserved_without_torque_or_contact(gravity):
    model = Planar2R(gravity_vector=gravity)
    theta = np.array([1.0, 2.0])
    plant = RobotPlant(model, theta, FREE, 1.0, 2)
    l1, l2 = model.link_lengths
    gw = np.array(gravity)

    def energy(x):
        p1 = l1 * np.array([np.cos(x.q[0]), np.sin(x.q[0])])
        potential = -(theta[0] / l1**2) * gw @ p1 - (theta[1] / l2**2) * gw @ \
            model.forward_kinematics(x.q)
        return 0.5 * x.v @ model.mass_matrix(x.q, theta) @ x.v + potential

    x = JointState(np.array([0.3, 1.1]), np.array([1.5, -2.0]))
    e0 = energy(x)
    for k in range(5000):
        x = plant.step(x, np.zeros(2), k * 1e-3, 1e-3)
    assert abs(energy(x) - e0) < 1e-7 * max(1.0, abs(e0))


def test_torque_is_held_and_force_sign_applied():
    """With the arm at rest, one tiny step moves it as a = M⁻¹ (τ ± Jᵀ f)."""
    model = Planar2R()
    theta = np.array([1.0, 2.0])
    spring = Spring(5.0, np.ones(2))
    q = np.array([0.4, 0.9])
    tau = np.array([0.3, -0.2])
    for sign in (+1.0, -1.0):
        plant = RobotPlant(model, theta, spring, sign, 2)
        dt = 1e-6
        new = plant.step(JointState(q, np.zeros(2)), tau, 0.0, dt)
        f = spring.force(0.0, model.forward_kinematics(q), np.zeros(2))
        a = np.linalg.solve(model.mass_matrix(q, theta), tau + sign * model.jacobian(q).T @ f)
        np.testing.assert_allclose(new.v / dt, a, rtol=1e-5)


def test_filtered_step_is_the_response_of_the_prefilter():
    """f(t) = A(1 − e^{−ωt}(1 + ωt)) solves f'' + 2ω f' + ω² f = ω² A with f(0) = f'(0) = 0."""
    op = FilteredStep(np.array([2.0, -1.0]), 2.0)
    t = np.linspace(0.0, 5.0, 5001)
    f = np.array([op.force(ti, None, None) for ti in t])
    h = t[1] - t[0]
    d1 = np.gradient(f, h, axis=0)
    d2 = np.gradient(d1, h, axis=0)
    resid = d2 + 4.0 * d1 + 4.0 * f - 4.0 * op.amplitude
    assert np.abs(resid[5:-5]).max() < 1e-4
    np.testing.assert_allclose(f[0], 0.0)
    np.testing.assert_allclose(f[-1], op.amplitude, rtol=1e-3)


def test_spring_force():
    np.testing.assert_allclose(Spring(5.0, np.ones(2)).force(0.0, np.array([2.0, 0.0]), None),
                               [5.0, -5.0])


def test_sensor_noise_is_seeded_and_has_the_given_variance():
    s = PositionSensor(1e-5)
    q = np.zeros(2)
    a = np.array([s.measure(q, np.random.default_rng(3)) for _ in range(1)])
    b = np.array([s.measure(q, np.random.default_rng(3)) for _ in range(1)])
    np.testing.assert_array_equal(a, b)
    rng = np.random.default_rng(0)
    y = np.array([s.measure(q, rng) for _ in range(20000)])
    assert y.shape == (20000, 2)
    np.testing.assert_allclose(y.var(axis=0), 1e-5, rtol=0.05)
    np.testing.assert_allclose(y.mean(axis=0), 0.0, atol=1e-4)


def test_noise_free_sensor_draws_nothing():
    rng = np.random.default_rng(5)
    state = rng.bit_generator.state
    y = PositionSensor(0.0).measure(np.array([0.1, 0.2]), rng)
    assert rng.bit_generator.state == state
    np.testing.assert_array_equal(y, [0.1, 0.2])
