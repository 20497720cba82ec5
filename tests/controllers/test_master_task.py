"""The task-space master law (`controllers.master_task`): its kernel against the equations
written here in numpy, its guard at a singular configuration, and the scenario keys
(``controller.master.law``, ``controller.master.q_ref = "start"``) end to end, on both engines
and on a Pinocchio arm."""

import numpy as np
import pytest

from teleobs import load_scenario, simulate
from teleobs.channel import SlaveToMaster
from teleobs.controllers import MasterTaskController, TaskGains
from teleobs.model import Planar2R
from teleobs.observers import ForceEstimate
from teleobs.report import forcelaw
from teleobs.simulation.build import build_model

#: the issue's three set-ups (k, rest, amplitude), from q = 0
NAMED = [(8.0, [1.0, 0.9], [1.5, 1.0]), (5.0, [0.5, 0.8], [2.0, 2.0]),
         (10.0, [1.0, 1.0], [2.0, 2.0])]
PERTURBATIONS = [(0.0, 0.0), (1e-9, 0.0), (0.0, 1e-9), (-1e-9, 0.0), (0.0, -1e-9)]


def _models():
    return [Planar2R(link_lengths=(0.8, 1.2), gravity_vector=(0.0, -9.81)),
            build_model(load_scenario("panda/payload"))]


def _tau_id(model, q, v, a, theta):
    return model.mass_matrix(q, theta) @ a + model.coriolis_matrix(q, v, theta) @ v \
        + model.gravity(q, theta)


@pytest.mark.parametrize("model", _models(), ids=["planar2r", "panda"])
def test_task_law_is_its_equations_away_from_a_singular_configuration(model, rng):
    n, m = model.nq, model.n_task
    g = TaskGains(0.003, 0.4, 0.05, 1e3, np.diag(rng.uniform(1, 30, n)),
                  np.diag(rng.uniform(10, 300, n)))
    dt = 1e-3
    q_ref = np.full(n, 0.4) + rng.normal(0, 0.05, n)  # bent: far from a singular one
    ctrl = MasterTaskController(model, g, dt, q_ref)
    state = ctrl.init()
    np.testing.assert_array_equal(state.q_r, q_ref)
    integral, q_r = np.zeros(m), q_ref.copy()
    for k in range(3):
        est = ForceEstimate(q=q_ref + rng.normal(0, 0.05, n), v=rng.normal(0, 0.5, n),
                            a=np.zeros(n), f=rng.normal(0, 2, m),
                            theta=np.abs(rng.normal(1.0, 0.2, model.n_theta)))
        f_e = rng.normal(0, 2, m)
        state, tau = ctrl.step(state, k * dt, est, SlaveToMaster(f_e))
        e = est.f - f_e
        integral = integral + dt * e
        x_r = model.forward_kinematics(q_ref) + g.K_tc * e + g.K_tic * integral
        dx = x_r - model.forward_kinematics(q_r)
        assert np.linalg.norm(dx) <= g.max_speed * dt  # the clamp is not what is tested here
        J = model.jacobian(q_r)
        q_r = q_r + J.T @ np.linalg.solve(J @ J.T + g.damping ** 2 * np.eye(m), dx)
        a_m = -g.K_md @ est.v + g.K_mp @ (q_r - est.q)
        want = _tau_id(model, est.q, est.v, a_m, est.theta) - model.jacobian(est.q).T @ est.f
        np.testing.assert_allclose(tau, want, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(state.q_r, q_r, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(state.integral, integral, rtol=1e-12, atol=1e-15)


def _mu(model, q):
    J = model.jacobian(q)
    A = J @ J.T
    return np.linalg.det(A) / np.trace(A) ** (A.shape[0] - 1)


def test_the_reference_moves_at_most_v_max_and_never_into_a_singular_configuration(rng):
    """From a stretched arm, a force error that pulls outward: the end-effector reference
    moves at most v_max dt a sample and the joint reference keeps μ ≥ (λ/2)² once there."""
    model = Planar2R()
    g = TaskGains(0.0, 50.0, 0.05, 0.5, np.eye(2) * 20.0, np.eye(2) * 100.0)
    dt = 1e-3
    ctrl = MasterTaskController(model, g, dt, np.array([0.2, 0.6]))
    state = ctrl.init()
    est = ForceEstimate(q=np.array([0.2, 0.6]), v=np.zeros(2), a=np.zeros(2),
                        f=np.array([3.0, 1.0]), theta=np.array([1.0, 2.0]))
    mus, z_prev = [], model.forward_kinematics(state.q_r)
    for k in range(3000):
        state, _ = ctrl.step(state, k * dt, est, SlaveToMaster(np.zeros(2)))
        z = model.forward_kinematics(state.q_r)
        # to first order: the step is scaled in the task space at q_r
        assert np.linalg.norm(z - z_prev) <= g.max_speed * dt * 1.1
        z_prev = z
        mus.append(_mu(model, state.q_r))
    # it went out as far as the guard lets it, and stayed there
    assert min(mus) >= 0.25 * g.damping ** 2 * (1 - 1e-6)
    assert np.linalg.norm(z) > 1.99
    # the integral was set back against the guard: x_r is at the arm, not wound beyond it
    x_r = model.forward_kinematics(np.array([0.2, 0.6])) + g.K_tic * state.integral
    assert np.linalg.norm(x_r - z) < 0.01


def test_a_folded_arm_goes_round_the_singular_point_not_through_it():
    """Tip near the base, the target on the far side: the projected step swings the arm
    round instead of stopping at the guard."""
    model = Planar2R()
    g = TaskGains(0.0, 1.0, 0.05, 0.5, np.eye(2) * 20.0, np.eye(2) * 100.0)
    q0 = np.array([2.5, -3.0])
    ctrl = MasterTaskController(model, g, 1e-3, q0)
    state = ctrl.init()
    target_dir = -model.forward_kinematics(q0) / np.linalg.norm(model.forward_kinematics(q0))
    est = ForceEstimate(q=q0, v=np.zeros(2), a=np.zeros(2), f=2.0 * target_dir,
                        theta=np.array([1.0, 2.0]))
    for k in range(4000):
        state, _ = ctrl.step(state, k * 1e-3, est, SlaveToMaster(np.zeros(2)))
    z = model.forward_kinematics(state.q_r)
    assert z @ target_dir > 0.5  # it got to the other side


def test_a_coupling_method_is_refused_by_the_task_law():
    model = Planar2R()
    ctrl = MasterTaskController(model, TaskGains(0.02, 0.3, 0.05, 1.0, np.eye(2), np.eye(2)),
                                1e-3)
    est = ForceEstimate(q=np.zeros(2), v=np.zeros(2), a=np.zeros(2), f=np.zeros(2),
                        theta=np.array([1.0, 2.0]))
    with pytest.raises(ValueError, match="channel.method"):
        ctrl.step(ctrl.init(), 0.0, est, SlaveToMaster(np.zeros(2), effort=np.zeros(2)))


def _named(k, rest, amp, dq, law="task", duration=20.0, **extra):
    return load_scenario("paper/nominal", {
        "environment.stiffness": k, "environment.rest": rest, "operator.amplitude": amp,
        "robot.q0": list(dq), "duration": duration, "controller.master.law": law, **extra})


@pytest.mark.parametrize("k, rest, amp", NAMED, ids=["k8", "rest05-08", "k10"])
def test_the_named_setups_settle_with_the_task_law_whatever_the_perturbation(k, rest, amp):
    """The issue's three set-ups from q = 0: after 20 s f_e within 2% of f_h and Z_s within
    2 mm of rest + f_h/k, for q0 unmoved and moved by ±1e-9 rad on either joint."""
    target = np.array(rest) + np.array(amp) / k
    for dq in PERTURBATIONS:
        traj = simulate(_named(k, rest, amp, dq))
        assert traj.status == "ok", dq
        f_e, f_h = traj.f_e[-1], traj.f_h[-1]
        assert np.linalg.norm(f_e - f_h) <= 0.02 * np.linalg.norm(f_h), dq
        assert np.linalg.norm(traj.z_s[-1] - target) <= 0.002, dq
        assert forcelaw.measure(traj, target)["settled"], dq


def test_a_radial_error_at_the_stretched_arm_folds_the_elbow_by_the_rule():
    """q_r = 0 (stretched) and a force error along the arm: the minimum-norm step cannot move
    Z along it; the escape folds the elbow, the same way for q_ref moved by ±1e-9 rad, and
    the reference then reaches in."""
    model = Planar2R()
    g = TaskGains(0.0, 0.3, 0.05, 1.0, np.eye(2) * 200.0, np.eye(2) * 5000.0)
    est = ForceEstimate(q=np.zeros(2), v=np.zeros(2), a=np.zeros(2), f=np.zeros(2),
                        theta=np.array([1.0, 2.0]))
    folds = set()
    for dq in PERTURBATIONS:
        ctrl = MasterTaskController(model, g, 1e-3, np.array(dq))
        state = ctrl.init()
        for k in range(1000):
            # f̂_e = (2, 0): the error pulls the end effector in along the arm
            state, _ = ctrl.step(state, k * 1e-3, est, SlaveToMaster(np.array([2.0, 0.0])))
        z = model.forward_kinematics(state.q_r)
        assert z[0] < 1.8 and abs(z[1]) < 0.05, (dq, z)
        folds.add(float(np.sign(state.q_r[1])))
    assert len(folds) == 1 and 0.0 not in folds


def _agree(fast, ref, tol):
    """As tests/simulation/test_engines.py: same status and length, every signal within
    ``tol`` of its scale."""
    assert (fast.engine, ref.engine) == ("fast", "reference")
    assert (fast.status, fast.n_steps) == (ref.status, ref.n_steps)
    for name in ("q_m", "q_s", "v_m", "v_s", "tau_m", "tau_s", "f_h_hat", "f_e_hat", "z_s"):
        a, b = getattr(fast, name), getattr(ref, name)
        assert np.abs(a - b).max() <= tol * max(np.abs(b).max(), 1e-12), name


@pytest.mark.parametrize("law", ["joint", "task"])
def test_both_engines_agree_on_either_law(law):
    k, rest, amp = NAMED[0]
    sc = _named(k, rest, amp, (0.0, 0.0), law, duration=1.5)
    _agree(simulate(sc, engine="fast"), simulate(sc, engine="reference"), 1e-9)
    bent = _named(k, rest, amp, (0.3, 1.2), law, duration=1.0,
                  **{"controller.master.q_ref": "start"})
    _agree(simulate(bent, engine="fast"), simulate(bent, engine="reference"), 1e-9)


def test_both_engines_agree_where_the_guards_act():
    """A slow reference (the clamp and its back-calculation every sample) and a target
    beyond reach (the singularity guard, its projection): still 1e-9."""
    sc = _named(5.0, [2.5, 0.5], [2.0, 1.0], (0.3, 1.2), duration=2.0,
                **{"controller.master.q_ref": "start", "controller.master.task_speed": 0.5})
    fast, ref = simulate(sc, engine="fast"), simulate(sc, engine="reference")
    _agree(fast, ref, 1e-9)
    # the arm did reach out to the guard: nearly stretched
    assert abs(np.sin(fast.q_m[-1, 1])) < 0.1


def test_the_task_law_runs_on_a_pinocchio_arm_as_on_the_closed_form_one():
    k, rest, amp = NAMED[0]
    # a bent start: from the singular one, round-off between the two models grows
    bent = {"controller.master.q_ref": "start"}
    closed = simulate(_named(k, rest, amp, (0.3, 1.2), duration=0.5, **bent),
                      engine="reference")
    pin = simulate(_named(k, rest, amp, (0.3, 1.2), duration=0.5,
                          **{"model.backend": "pinocchio", **bent}), engine="reference")
    assert pin.status == closed.status
    np.testing.assert_allclose(pin.q_m, closed.q_m, atol=1e-8)
    np.testing.assert_allclose(pin.tau_m, closed.tau_m, atol=1e-6)


def test_the_task_law_on_a_panda_moves_with_the_force_error_only():
    """panda/payload, no operator force: the slave's f̂_e (its payload, while θ̂ adapts)
    moves the master's end effector; with both task gains zero the master is held."""
    m = len(load_scenario("panda/payload").operator.amplitude)
    base = {"duration": 0.3, "controller.master.law": "task",
            "controller.master.q_ref": "start", "operator.amplitude": [0.0] * m}
    moved = simulate(load_scenario("panda/payload", base))
    held = simulate(load_scenario("panda/payload", {**base, "controller.master.K_tc": 0.0,
                                                    "controller.master.K_tic": 0.0}))
    for traj in (moved, held):
        assert traj.status != "diverged" and np.isfinite(traj.tau_m).all()
    assert np.linalg.norm(moved.z_m - moved.z_m[0], axis=1).max() > 0.01
    assert np.abs(held.q_m - held.q_m[0]).max() < 1e-3


@pytest.mark.parametrize("law", ["joint", "task"])
def test_q_ref_start_holds_the_arm_where_it_starts(law):
    """No force anywhere: with q_ref = "start" a bent arm stays put; with the paper's zero
    reference the joint law swings it towards q = 0."""
    base = {"robot.q0": [0.3, 1.2], "operator.amplitude": [0.0, 0.0],
            "environment.stiffness": 0.0, "duration": 1.0, "controller.master.law": law}
    held = simulate(load_scenario("paper/nominal", {**base,
                                                    "controller.master.q_ref": "start"}))
    assert np.abs(held.q_m - [0.3, 1.2]).max() < 1e-6
    assert np.abs(held.q_s - [0.3, 1.2]).max() < 1e-6
    zero = simulate(load_scenario("paper/nominal", base))
    assert np.abs(zero.q_m[-1]).max() < 0.05  # gone to q = 0
