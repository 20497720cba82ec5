"""The Pinocchio-backed model against the closed form (the paper's arm) and against finite
differences (Panda, UR5)."""

import numpy as np
import pytest

from teleobs.model import Planar2R
from teleobs.model.base import ForceDynamicsDerivatives
from teleobs.model.pinocchio_arm import PinocchioArm, payload_parameters, planar_point_masses
from teleobs.model.robots import load_robot, planar_arm_model


def _paper(lengths=(1.0, 1.0), gravity=(0.0, 0.0)):
    B, pi0 = planar_point_masses(lengths)
    arm = PinocchioArm(planar_arm_model(lengths), "tool", (0, 1), B, pi0, (*gravity, 0.0))
    return arm, Planar2R(link_lengths=lengths, gravity_vector=gravity)


CASES = [((1.0, 1.0), (0.0, 0.0)), ((0.7, 1.3), (0.0, -9.81)), ((1.2, 0.8), (3.0, -4.0))]


@pytest.mark.parametrize("lengths, gravity", CASES)
def test_paper_arm_through_pinocchio_equals_the_closed_form(lengths, gravity, rng):
    arm, ref = _paper(lengths, gravity)
    assert (arm.nq, arm.n_task, arm.n_theta) == (2, 2, 2)
    for _ in range(25):
        q, v = rng.uniform(-3, 3, 2), rng.uniform(-2, 2, 2)
        tau, f = rng.normal(0, 5, 2), rng.normal(0, 3, 2)
        th = rng.uniform(0.3, 3.0, 2)
        close = dict(rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(arm.mass_matrix(q, th), ref.mass_matrix(q, th), **close)
        np.testing.assert_allclose(arm.coriolis_matrix(q, v, th) @ v,
                                   ref.coriolis_matrix(q, v, th) @ v, **close)
        np.testing.assert_allclose(arm.gravity(q, th), ref.gravity(q, th), **close)
        np.testing.assert_allclose(arm.forward_kinematics(q), ref.forward_kinematics(q), **close)
        np.testing.assert_allclose(arm.jacobian(q), ref.jacobian(q), **close)
        np.testing.assert_allclose(arm.jacobian_transpose_derivative(q, f),
                                   ref.jacobian_transpose_derivative(q, f), **close)
        a = ref.forward_dynamics(q, v, tau, th)
        np.testing.assert_allclose(arm.forward_dynamics(q, v, tau, th), a, **close)
        np.testing.assert_allclose(arm.inverse_dynamics(q, v, a, th),
                                   ref.inverse_dynamics(q, v, a, th), **close)
        np.testing.assert_allclose(arm.regressor(q, v, a), ref.regressor(q, v, a), **close)
        dp, dr = (m.forward_dynamics_derivatives(q, v, tau, th) for m in (arm, ref))
        for name in ("a", "da_dq", "da_dv", "da_dtau", "da_dtheta"):
            np.testing.assert_allclose(getattr(dp, name), getattr(dr, name), rtol=1e-9,
                                       atol=1e-9, err_msg=name)
        for s in (1.0, -1.0):
            # the EAOB's fused call (compiled products) against the closed form's composition
            fp, fr = (m.force_dynamics_derivatives(q, v, tau, f, th, s) for m in (arm, ref))
            np.testing.assert_allclose(fp.a, fr.a, **close)
            np.testing.assert_allclose(fp.da_dx, fr.da_dx, rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(arm.force_forward_dynamics(q, v, tau, f, th, s), fr.a,
                                       **close)


@pytest.fixture(params=["panda", "ur5"])
def robot(request):
    model, frame = load_robot(request.param)
    B, pi0 = payload_parameters(model, frame, (0.0, 0.0, 0.05))
    return PinocchioArm(model, frame, (0, 1, 2), B, pi0, (0.0, 0.0, -9.81))


def test_shipped_robots_have_their_joints(robot):
    assert robot.nq in (6, 7) and robot.n_task == 3 and robot.n_theta == 1


def test_derivatives_match_finite_differences(robot, rng):
    n = robot.nq
    for _ in range(3):
        q, v = rng.uniform(-1.5, 1.5, n), rng.uniform(-1, 1, n)
        tau, f, th = rng.normal(0, 5, n), rng.normal(0, 10, 3), np.array([1.5])
        d = robot.forward_dynamics_derivatives(q, v, tau, th)
        eps = 1e-6

        def fd(fun, x):
            return np.stack([(fun(x + eps * e) - fun(x - eps * e)) / (2 * eps)
                             for e in np.eye(x.size)], axis=1)

        np.testing.assert_allclose(d.a, robot.forward_dynamics(q, v, tau, th), rtol=1e-12)
        np.testing.assert_allclose(d.da_dq, fd(lambda x: robot.forward_dynamics(x, v, tau, th),
                                               q), rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(d.da_dv, fd(lambda x: robot.forward_dynamics(q, x, tau, th),
                                               v), rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(d.da_dtheta, fd(lambda x: robot.forward_dynamics(q, v, tau, x),
                                                   th), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(robot.jacobian_transpose_derivative(q, f),
                                   fd(lambda x: robot.jacobian(x).T @ f, q), rtol=1e-5,
                                   atol=1e-6)
        np.testing.assert_allclose(robot.jacobian(q), fd(robot.forward_kinematics, q),
                                   rtol=1e-6, atol=1e-8)


def test_fused_force_derivatives_equal_their_composition(robot, rng):
    """`PinocchioArm.force_dynamics_derivatives` (one pass, compiled products) against the
    same rows composed here from the model's separate methods:
    ``∂a/∂q = ∂FD/∂q + s M⁻¹ ∂(Jᵀ f)/∂q``, ``∂a/∂f = s M⁻¹ Jᵀ``."""

    def force_dynamics_derivatives(model, q, v, tau, f, theta, sign):
        jac = model.jacobian(q)
        d = model.forward_dynamics_derivatives(q, v, tau + sign * (jac.T @ f), theta)
        s_minv = sign * d.da_dtau
        da_dq = d.da_dq + s_minv @ model.jacobian_transpose_derivative(q, f)
        return ForceDynamicsDerivatives(
            a=d.a, da_dx=np.hstack((da_dq, d.da_dv, s_minv @ jac.T, d.da_dtheta)))

    def force_forward_dynamics(model, q, v, tau, f, theta, sign):
        return model.forward_dynamics(q, v, tau + sign * (model.jacobian(q).T @ f), theta)

    n = robot.nq
    for s in (1.0, -1.0):
        q, v = rng.uniform(-1.5, 1.5, n), rng.uniform(-1, 1, n)
        tau, f, th = rng.normal(0, 5, n), rng.normal(0, 10, 3), np.array([0.7])
        got = robot.force_dynamics_derivatives(q, v, tau, f, th, s)
        want = force_dynamics_derivatives(robot, q, v, tau, f, th, s)
        assert got.da_dx.shape == (n, 2 * n + 3 + 1)
        np.testing.assert_allclose(got.a, want.a, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got.da_dx, want.da_dx, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(robot.force_forward_dynamics(q, v, tau, f, th, s),
                                   force_forward_dynamics(robot, q, v, tau, f, th, s),
                                   rtol=1e-12, atol=1e-12)


def test_phantom_regressor_equals_pinocchios_regressor(rng):
    """∂τ/∂θ by the RNEA of the parameters B[:, c] against Y(q, v, a) B, for a payload, a
    mass-free rotational inertia, and a first moment without a mass (which needs Y)."""
    import pinocchio as pin

    model, frame = load_robot("panda")
    B_pay, pi0 = payload_parameters(model, frame, (0.01, 0.0, 0.05))
    B_rot = np.zeros_like(B_pay)
    B_rot[10 * 3 + 4:10 * 3 + 10, 0] = [0.1, 0.01, 0.2, 0.0, 0.02, 0.3]  # I of link 4 alone
    B_mom = np.zeros_like(B_pay)
    B_mom[10 * 5 + 1, 0] = 1.0  # m c_x of link 6 alone
    B_two = np.hstack((B_pay, B_rot))
    for B, phantom in ((B_pay, True), (B_two, True), (np.hstack((B_two, B_mom)), False)):
        arm = PinocchioArm(model, frame, (0, 1, 2), B, pi0, (0.0, 0.0, -9.81))
        assert (arm._phantoms is not None) == phantom
        for _ in range(3):
            q, v, a = rng.uniform(-1.5, 1.5, (3, arm.nq))
            Y = pin.computeJointTorqueRegressor(arm.model, arm.model.createData(), q, v, a)
            np.testing.assert_allclose(arm.regressor(q, v, a), Y @ B, rtol=1e-10, atol=1e-10)


def test_payload_mass_enters_linearly(robot, rng):
    n = robot.nq
    q, v, a = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    t0 = robot.inverse_dynamics(q, v, a, np.array([0.0]))
    t1 = robot.inverse_dynamics(q, v, a, np.array([1.5]))
    np.testing.assert_allclose(t1 - t0, 1.5 * robot.regressor(q, v, a)[:, 0], rtol=1e-10,
                               atol=1e-10)
    M = robot.mass_matrix(q, np.array([1.5]))
    np.testing.assert_allclose(M, M.T, atol=1e-12)
    assert np.linalg.eigvalsh(M)[0] > 0


def test_each_user_has_its_own_model_and_data():
    """Model separate from Data: every component of a built teleoperator holds its own
    instance of the arm (its own Pinocchio model for its θ and its own data); the phantom
    models, which never change, are shared."""
    from teleobs.scenarios import load_scenario
    from teleobs.simulation import build

    system = build(load_scenario("panda/payload"))
    users = [system.plant_m.model, system.plant_s.model, system.observer_m.model,
             system.observer_s.model, system.controller_m.model, system.controller_s.model]
    assert len({id(u) for u in users}) == len(users)
    assert len({id(u.model) for u in users}) == len(users)
    assert len({id(u.data) for u in users}) == len(users)
    phantoms = {id(u._phantoms[0][0]) for u in users}
    assert len(phantoms) == 1 and len({id(u._phantoms[0][1]) for u in users}) == len(users)


def test_instances_keep_their_own_theta(rng):
    """The θ of one user never leaks into another's inertias: an instance at θ = 3 kg leaves
    another's model as it was (by value, not just by the cache key)."""
    import pinocchio as pin

    model, frame = load_robot("panda")
    B, pi0 = payload_parameters(model, frame, (0.0, 0.0, 0.05))
    arm = PinocchioArm(model, frame, (0, 1, 2), B, pi0, (0.0, 0.0, -9.81))
    one, two = arm.instance(), arm.instance()
    q, v, tau = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7), rng.normal(0, 1, 7)
    a_one = one.forward_dynamics(q, v, tau, np.array([0.5]))
    two.forward_dynamics(q, v, tau, np.array([3.0]))
    # one's Pinocchio model still holds θ = 0.5: ABA on it directly agrees
    np.testing.assert_array_equal(pin.aba(one.model, one.data, q, v, tau), a_one)
    assert not np.allclose(pin.aba(one.model, one.data, q, v, tau),
                           pin.aba(two.model, two.data, q, v, tau))
