"""The square-root EAOB (``eaob.form = "sqrt"``): its kernels against the standard form's, and
the whole filter against the standard one."""

import numpy as np
import pytest

from teleobs._linalg import lower_triangularise
from teleobs.observers.ekf_kernels import (
    factor_add_noise,
    factor_derivative,
    joseph_correct,
    nis,
    sqrt_commit,
    sqrt_innovation,
)
from teleobs.scenarios import ScenarioError, load_scenario
from teleobs.simulation import simulate
from teleobs.simulation.engines import EngineError

N, NX = 2, 8
#: the observers' estimates, and the slave arm they steer
SIGNALS = ("f_h_hat", "f_e_hat", "theta_m_hat", "theta_s_hat", "q_m_hat", "v_s_hat", "q_s")


def _spd(rng, k, cond=1e6):
    """A random symmetric positive definite matrix with condition number ``cond``."""
    V = np.linalg.qr(rng.standard_normal((k, k)))[0]
    return (V * np.geomspace(1.0, 1.0 / cond, k)) @ V.T


def test_triangularising_keeps_a_aT_and_gives_a_positive_lower_factor():
    rng = np.random.default_rng(1)
    A = rng.standard_normal((6, 9))
    B = A.copy()
    lower_triangularise(B, 6, 9, 6, np.empty(9))
    np.testing.assert_allclose(B @ B.T, A @ A.T, rtol=1e-13, atol=1e-13)
    assert np.all(np.triu(B[:, :6], 1) == 0.0) and np.all(B[:, 6:] == 0.0)
    assert np.all(np.diag(B) > 0.0)
    np.testing.assert_allclose(B[:, :6], np.linalg.cholesky(A @ A.T), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_the_array_update_is_the_joseph_update(seed):
    """Kaminski's array algorithm and the Joseph form are the same update (round-off apart)."""
    rng = np.random.default_rng(seed)
    P, R = _spd(rng, NX), _spd(rng, N, 10.0) * 1e-3
    x, y = rng.standard_normal(NX), rng.standard_normal(N)
    S = np.linalg.cholesky(P)
    pre, r = np.empty((N + NX, 2 * N)), np.empty(N)
    z2 = sqrt_innovation(x, S, y, np.linalg.cholesky(R), pre, np.empty(2 * N), r, N, NX)
    assert z2 == pytest.approx(nis(x, P, y, R, np.empty((N, N)), np.empty(N), N), rel=1e-12)
    xs = x.copy()
    sqrt_commit(xs, S, pre, r, N, NX)
    xj, Pj = x.copy(), P.copy()
    joseph_correct(xj, Pj, y, R, np.empty((NX, 2 * N)), np.empty((N, N)), np.empty((NX, NX)),
                   np.empty(N), N, NX)
    np.testing.assert_allclose(xs, xj, rtol=1e-12, atol=1e-12 * np.abs(xj).max())
    np.testing.assert_allclose(S @ S.T, Pj, rtol=0, atol=1e-12 * np.abs(Pj).max())
    assert np.all(np.triu(S, 1) == 0.0) and np.all(np.diag(S) > 0.0)


def test_the_factors_derivative_gives_pdot_and_stays_lower_triangular():
    rng = np.random.default_rng(2)
    S = np.linalg.cholesky(_spd(rng, NX, 1e4))
    M = rng.standard_normal((NX, NX))
    Pdot = M + M.T
    out = np.empty((NX, NX))
    factor_derivative(S, Pdot.copy(), np.empty((NX, NX)), np.empty((NX, NX)), out, NX)
    np.testing.assert_allclose(out @ S.T + S @ out.T, Pdot, rtol=0, atol=1e-10)
    assert np.all(np.triu(out, 1) == 0.0)


def test_adding_noise_to_the_factor_adds_its_covariance():
    rng = np.random.default_rng(3)
    S = np.linalg.cholesky(_spd(rng, NX, 1e3))
    B = rng.standard_normal((NX, NX)) * 0.1
    S2 = S.copy()
    factor_add_noise(S2, B, np.empty((NX, 2 * NX)), np.empty(2 * NX), NX, NX)
    np.testing.assert_allclose(S2 @ S2.T, S @ S.T + B @ B.T, rtol=0, atol=1e-13)
    assert np.all(np.triu(S2, 1) == 0.0)


def _worst(a, b):
    """The largest difference over `SIGNALS`, relative to each signal's peak."""
    assert a.status == b.status != "diverged"
    return max(np.abs(a.signals[k] - b.signals[k]).max() / np.abs(a.signals[k]).max()
               for k in SIGNALS)


def _pair(pid, changes):
    sc = {f: load_scenario(pid, {**changes, "eaob.form": f}) for f in ("standard", "sqrt")}
    return simulate(sc["standard"], engine="reference"), simulate(sc["sqrt"], engine="reference")


@pytest.mark.parametrize("disc", ["cd-ekf", "kalman-bucy"])
def test_the_square_root_form_is_the_standard_filter(disc):
    """Both forms integrate the same ODEs, the standard on ``P``, the square root on its factor:
    with the RK4 step fine enough that the integration error is below 1e-9 they agree to it;
    at coarser steps they differ by the factor ODE's integration error, which falls as h⁴."""
    fine = _worst(*_pair("paper/both", {"duration": 0.5, "eaob.discretisation": disc,
                                        "eaob.substeps": 64}))
    assert fine < 1e-9
    if disc == "cd-ekf":
        coarse = [_worst(*_pair("paper/both", {"duration": 0.5, "eaob.substeps": h}))
                  for h in (8, 16)]
        # not the same numbers: RK4 on S is a different scheme; its error is fourth order
        assert coarse[1] > 1e-3 * coarse[0] > 0.0
        assert 8.0 < coarse[0] / coarse[1] < 32.0


def test_the_discrete_square_root_form_converges_to_the_standard():
    """Under "discrete" the per-sample Q (5 N² on f) makes P far more anisotropic and the
    factor's ODE stiffer: 2e-2 at 16 substeps, 5e-5 at 64, 2e-7 at 256, fourth order (on
    `paper/params`: the discrete form diverges on the noisy presets, in either form)."""
    worst = [_worst(*_pair("paper/params", {"duration": 0.5, "eaob.discretisation": "discrete",
                                            "eaob.substeps": h})) for h in (64, 256)]
    assert worst[1] < 1e-6
    assert 100.0 < worst[0] / worst[1] < 400.0


@pytest.mark.slow
def test_the_square_root_form_equals_the_standard_over_paper_both():
    """The issue's cross-check: the whole of `paper/both` (10 s), within 1e-9 of the peak of
    every compared signal (measured 9e-10 on v̂_s, 4e-10 on f̂_e at 64 RK4 substeps; 3e-4 at
    the default 2)."""
    assert _worst(*_pair("paper/both", {"eaob.substeps": 64})) < 1e-9


def test_the_square_root_form_runs_through_pinocchio_as_the_closed_form():
    changes = {"duration": 0.3, "eaob.form": "sqrt"}
    closed = simulate(load_scenario("paper/nominal", changes), engine="reference")
    pin = simulate(load_scenario("paper/nominal", {**changes, "model.backend": "pinocchio"}),
                   engine="reference")
    assert _worst(closed, pin) < 1e-9


def test_a_state_given_as_p_alone_is_factored():
    """The form is the observer's: a state without S is factored, never read as S."""
    sc = load_scenario("paper/noise", {"eaob.form": "sqrt"})
    from teleobs.observers import EaobState, Measurement
    from teleobs.simulation import build

    obs = build(sc).observer_s
    st = obs.init(np.array([0.3, 0.9]), np.zeros(2))
    meas = Measurement(1e-3, np.array([0.3001, 0.8999]), np.array([0.2, -0.1]))
    a, _ = obs.step(st, meas)
    b, _ = obs.step(EaobState(st.t, st.x, st.P), meas)
    np.testing.assert_allclose(b.P, a.P, rtol=0, atol=1e-15)
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-15)


def test_the_compiled_loop_refuses_it_and_auto_runs_the_reference_engine():
    sc = load_scenario("paper/nominal", {"duration": 0.05, "eaob.form": "sqrt"})
    with pytest.raises(EngineError, match=r"eaob.form = 'sqrt' runs in the reference engine"):
        simulate(sc, engine="fast")
    assert simulate(sc).engine == "reference"
    # the standard form still runs compiled
    assert simulate(load_scenario("paper/nominal", {"duration": 0.05})).engine == "fast"


def test_a_singular_prior_is_refused_by_the_square_root_form():
    P0 = [1e-4, 1e-4, 1e-4, 1e-4, 5.0, 5.0, 0.0, 0.0]
    with pytest.raises(ScenarioError, match=r"eaob.slave.P0 = .*eaob.form = 'sqrt' needs it "
                                            "positive definite"):
        load_scenario("paper/nominal", {"eaob.form": "sqrt", "eaob.slave.P0": P0})
    # the standard form takes it (a frozen θ)
    load_scenario("paper/nominal", {"eaob.slave.P0": P0})
