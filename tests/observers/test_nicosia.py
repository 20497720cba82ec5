"""The Nicosia observer and its handling of J⁻ᵀ at singular configurations."""

import numpy as np

from teleobs.model import Planar2R
from teleobs.observers import Measurement, NicosiaObserver, NicosiaSettings
from teleobs.observers.cartesian import damped_inverse_transpose
from teleobs.plant import JointState, RobotPlant


def _dit(jac, b, threshold, damping):
    """`damped_inverse_transpose` into a new array."""
    out = np.empty(jac.shape[0])
    damped_inverse_transpose(np.asarray(jac, dtype=float), np.asarray(b, dtype=float),
                             float(threshold), float(damping), out)
    return out


def _settings(**kw):
    base = dict(K1=20 * np.eye(2), K2=200 * np.eye(2), theta=np.array([1.0, 2.0]), dt=1e-3,
                substeps=2, singular_threshold=0.05, damping=0.05)
    base.update(kw)
    return NicosiaSettings(**base)


def test_damped_inverse_is_exact_away_from_singularity(rng):
    m = Planar2R()
    for _ in range(20):
        q = np.array([rng.uniform(-3, 3), rng.uniform(0.5, 2.5)])
        J, b = m.jacobian(q), rng.normal(size=2)
        np.testing.assert_allclose(_dit(J, b, 0.05, 0.05),
                                   np.linalg.solve(J.T, b), rtol=1e-12)


def test_damped_inverse_is_finite_and_bounded_at_the_singularity():
    J = Planar2R().jacobian(np.zeros(2))  # stretched arm: rank 1
    f = _dit(J, np.array([1.0, 0.5]), 0.05, 0.05)
    assert np.all(np.isfinite(f))
    # the least-squares force reproduces the torque in the range of Jᵀ
    np.testing.assert_allclose(J.T @ f, [1.0, 0.5], atol=1e-3)


def test_exact_inverse_at_the_singularity_is_non_finite():
    J = Planar2R().jacobian(np.zeros(2))
    assert not np.all(np.isfinite(_dit(J, np.ones(2), 0.05, 0.0)))


def test_damping_is_continuous_at_the_threshold():
    m = Planar2R()
    # find q2 where σ_min(J) crosses 0.05 and compare both sides
    qs = np.linspace(0.001, 0.2, 4000)
    sig = np.array([np.linalg.svd(m.jacobian(np.array([0.3, q])), compute_uv=False)[-1]
                    for q in qs])
    i = int(np.argmax(sig > 0.05))
    b = np.array([0.3, -0.2])
    lo = _dit(m.jacobian(np.array([0.3, qs[i - 1]])), b, 0.05, 0.05)
    hi = _dit(m.jacobian(np.array([0.3, qs[i]])), b, 0.05, 0.05)
    assert np.linalg.norm(lo - hi) < 0.05 * np.linalg.norm(hi)


def _hold_against(f_true, steps=5000):
    model = Planar2R()

    class Constant:
        def force(self, t, z, zdot):
            return f_true

    plant = RobotPlant(model, np.array([1.0, 2.0]), Constant(), +1.0, 2)
    obs = NicosiaObserver(model, _settings(), +1.0)
    x = JointState(np.array([0.5, 1.0]), np.zeros(2))
    st = obs.init(x.q, x.v)
    tau = np.zeros(2)
    for k in range(steps):
        t = k * 1e-3
        st, est = obs.step(st, Measurement(t, x.q.copy(), tau))
        # hold the arm still against the force with a stiff PD
        tau = 300 * (np.array([0.5, 1.0]) - x.q) - 40 * x.v
        x = plant.step(x, tau, t, 1e-3)
    return model, x, est, tau


def test_steady_state_is_the_fixed_point_of_eq_20():
    """At rest (20) settles where v̂ = −K1 e and K2 e = −T + C(q̂, v̂) v̂: the phantom velocity
    −K1 e leaves a Coriolis bias in f̂ that grows with the square of the force."""
    f_true = np.array([1.0, -2.0])
    model, x, est, tau = _hold_against(f_true)
    e = x.q - est.q
    np.testing.assert_allclose(est.v, -20 * e, rtol=1e-3, atol=1e-6)
    cvv = model.coriolis_matrix(est.q, est.v, np.array([1.0, 2.0])) @ est.v
    # still creeping towards the fixed point after 5 s: 1% agreement
    np.testing.assert_allclose(200 * e, -tau + cvv, rtol=1e-2)
    np.testing.assert_allclose(est.f, np.linalg.solve(model.jacobian(est.q).T, 200 * e),
                               rtol=1e-6)  # x has moved on by one sample


def test_small_constant_force_recovered():
    f_true = np.array([0.1, -0.2])
    _, _, est, _ = _hold_against(f_true)
    np.testing.assert_allclose(est.f, f_true, rtol=0.03)
