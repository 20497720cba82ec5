"""``eaob.theta_min``, ``eaob.theta_max``: θ̂ kept in a box by an estimate projection
(`ekf_kernels.project_box`), against a quadratic program solved by scipy, in the EAOB's step
(both forms, both engines) and in a run the bounds rescue."""

import itertools

import numpy as np
import pytest

from teleobs.model import Planar2R
from teleobs.observers import EaobSettings, EaobState, ExtendedActiveObserver, Measurement
from teleobs.observers.ekf_kernels import outside_box, project_box
from teleobs.report import forcelaw
from teleobs.scenarios import ScenarioError, load_scenario
from teleobs.simulation import simulate

NX, I0, P_THETA = 8, 6, 2


INF = np.full(P_THETA, np.inf)


def _project(x, P, lo, hi=INF, i0=I0):
    out, nx = x.copy(), x.size
    work = (np.empty(nx), np.empty((nx, nx)), np.empty(nx), np.empty(nx))
    held = project_box(out, P, lo, hi, i0, nx, *work) if outside_box(out, lo, hi, i0) else 0
    return out, held


def _nearest(x, P, lo, hi, i0):
    """The nearest point of the box in the metric of P⁻¹ by trying every assignment of the
    bounded states (free, on the lower, on the upper bound): a second implementation."""
    W = np.linalg.inv(P)
    best, best_cost = None, np.inf
    for sides in itertools.product((0, -1, 1), repeat=len(lo)):
        A = [i0 + j for j, s in enumerate(sides) if s]
        b = np.array([lo[j] if s < 0 else hi[j] for j, s in enumerate(sides) if s])
        if not np.all(np.isfinite(b)):
            continue
        z = x.copy()
        if A:
            z = x + P[:, A] @ np.linalg.solve(P[np.ix_(A, A)], b - x[A])
            z[A] = b
        if np.all(z[i0:] >= lo - 1e-12) and np.all(z[i0:] <= hi + 1e-12):
            cost = (z - x) @ W @ (z - x)
            if cost < best_cost:
                best, best_cost = z, cost
    return best


@pytest.mark.parametrize("p", [1, 2, 3])
@pytest.mark.parametrize("side", ["lower", "upper", "both"])
def test_the_projection_is_the_nearest_point_of_the_box(p, side, rng):
    """The projection equals the brute-force nearest point in the metric of P⁻¹, on random
    priors and boxes that each bounded state may cross either way, and leaves x alone inside
    the box."""
    nx, i0 = 6 + p, 6
    moved = 0
    for _ in range(200):
        A = rng.normal(size=(nx, nx))
        P = A @ A.T + 0.1 * np.eye(nx)
        x = rng.normal(size=nx)
        lo, hi = np.full(p, -np.inf), np.full(p, np.inf)
        if side in ("lower", "both"):
            lo = x[i0:] + rng.uniform(-1.0, 1.0, p)
        if side in ("upper", "both"):
            hi = np.maximum(x[i0:] + rng.uniform(-1.0, 1.0, p), lo + 0.2)
        z, held = _project(x, P, lo, hi, i0)
        assert np.all(z[i0:] >= lo) and np.all(z[i0:] <= hi)
        inside = np.all(x[i0:] >= lo) and np.all(x[i0:] <= hi)
        if inside:
            np.testing.assert_array_equal(z, x)
            continue
        moved += 1
        np.testing.assert_allclose(z, _nearest(x, P, lo, hi, i0), rtol=0, atol=1e-9)
        assert held == np.count_nonzero((z[i0:] == lo) | (z[i0:] == hi))
    assert moved >= 60


def test_one_bound_moves_the_correlated_states_by_the_gain():
    """One active bound: ``x − P[:, i] (x_i − lo) / P_ii``; the uncorrelated states stay."""
    P = np.eye(NX)
    P[4, 6] = P[6, 4] = 0.5  # the force f_1 correlated with θ_1
    x = np.arange(NX, dtype=float)
    z, held = _project(x, P, np.array([10.0, -np.inf]))
    want = x.copy()
    want[6] = 10.0
    want[4] = x[4] - 0.5 * (x[6] - 10.0)
    assert held == 1
    np.testing.assert_allclose(z, want, rtol=0, atol=1e-14)
    z, held = _project(x, P, -INF, np.array([1.0, np.inf]))
    want = x.copy()
    want[6] = 1.0
    want[4] = x[4] - 0.5 * (x[6] - 1.0)
    assert held == 1
    np.testing.assert_allclose(z, want, rtol=0, atol=1e-14)


def test_a_frozen_state_is_put_on_its_bound_alone():
    P = np.eye(NX)
    P[6, :] = P[:, 6] = 0.0
    x = np.zeros(NX)
    z, _ = _project(x, P, np.array([1.0, -np.inf]))
    want = x.copy()
    want[6] = 1.0
    np.testing.assert_array_equal(z, want)


def _settings(theta_min, theta_max=None, form="standard", disc="cd-ekf", order=1):
    return EaobSettings(Q=np.diag([1e-10] * 4 + [5.0, 5.0, 3.0, 3.0]), R=np.diag([1e-7, 1e-7]),
                        P0=np.diag([1e-4] * 4 + [5.0] * 4), theta0=np.array([1.0, 2.0]),
                        f0=np.zeros(2), theta_min=theta_min, theta_max=theta_max, form=form,
                        discretisation=disc, order=order)


@pytest.mark.parametrize(("form", "disc", "order"), [
    ("standard", "cd-ekf", 1), ("sqrt", "cd-ekf", 1), ("standard", "kalman-bucy", 1),
    ("standard", "discrete", 1), ("sqrt", "discrete", 1), ("standard", "cd-ekf", 2)])
@pytest.mark.parametrize("bound", ["lower", "upper"])
def test_the_step_keeps_theta_in_its_box(form, disc, order, bound):
    """Samples of an arm that accelerates faster (slower) than the model says take the
    unbounded θ̂ down (up) and out of the box; bounded, θ̂ stops on the bound, and the box changes
    nothing while θ̂ stays inside."""
    lo, hi = (np.array([0.5, 1.5]), INF) if bound == "lower" else (-INF, np.array([1.5, 2.1]))
    gain = 3.0 if bound == "lower" else 0.3
    free = ExtendedActiveObserver(Planar2R(), _settings(None, None, form, disc, order), -1.0)
    kept = ExtendedActiveObserver(Planar2R(), _settings(lo, hi, form, disc, order), -1.0)
    th = slice(6, 8)  # θ in [q, v, f, θ, ḟ …]
    q0, tau = np.array([0.3, 1.2]), np.array([4.0, 2.0])
    state = free.init(q0, np.zeros(2))
    hit = 0
    for k in range(1, 120):
        t = k * 1e-3
        meas = Measurement(t, q0 + 0.5 * gain * t * t, tau)
        new_free, _ = free.step(state, meas)
        if np.any(new_free.x[th] <= 0.1):
            break  # the unbounded arm's mass matrix near singular: nothing more to compare
        new_kept, est_kept = kept.step(state, meas)
        assert np.all(new_kept.x[th] >= lo) and np.all(new_kept.x[th] <= hi)
        if np.all(new_free.x[th] >= lo) and np.all(new_free.x[th] <= hi):
            np.testing.assert_array_equal(new_kept.x, new_free.x)
        else:
            hit += 1
            assert np.any((new_kept.x[th] == lo) | (new_kept.x[th] == hi))
            assert not np.array_equal(new_kept.x[4:6], new_free.x[4:6])  # f̂ moved with θ̂
            np.testing.assert_array_equal(new_kept.P, new_free.P)  # the covariance is kept
            np.testing.assert_array_equal(est_kept.theta, new_kept.x[th])
        state = EaobState(new_free.t, new_free.x, new_free.P, new_free.S)
    assert hit >= 3, "the unbounded step never left the box: the test tests nothing"


def test_settings_refuse_a_box_without_the_initial_estimate():
    with pytest.raises(ValueError, match="theta_min"):
        ExtendedActiveObserver(Planar2R(), _settings(np.array([1.5, 0.1])), 1.0)
    with pytest.raises(ValueError, match="theta_max"):
        ExtendedActiveObserver(Planar2R(), _settings(None, np.array([5.0, 1.5])), 1.0)
    with pytest.raises(ValueError, match="theta_min"):
        ExtendedActiveObserver(Planar2R(), _settings(np.array([0.1])), 1.0)


def _map_run(tuning, duration=forcelaw.DURATION):
    """Set-up 1 of the force-law map from the bent start, task law: the paper's EAOB loses
    θ̂_s (≤ 0) within the first second; the map's bounded EAOB settles."""
    setup = forcelaw.setups(2)[1]
    sc = load_scenario(forcelaw.PRESET, forcelaw.overrides(setup, "bent", "task", False,
                                                           tuning, duration))
    return setup, sc


def test_the_bounded_eaob_rescues_a_run_the_paper_eaob_loses():
    setup, sc = _map_run("bounded")
    lost = simulate(_map_run("paper")[1], seed=0, engine="fast")
    assert lost.status == "diverged" and "theta_s_hat" in lost.reason
    kept = simulate(sc, seed=0, engine="fast")
    out = forcelaw.measure(kept, setup["target"])
    assert out["settled"], out
    theta = np.asarray(kept.theta_s_hat)
    assert np.any(theta == np.array(sc.eaob.theta_min))  # the bound did act
    assert np.all(theta >= np.array(sc.eaob.theta_min))
    assert np.all(theta <= np.array(sc.eaob.theta_max))


def test_the_engines_agree_with_the_bound_active():
    _, sc = _map_run("bounded", duration=1.5)
    fast = simulate(sc, seed=0, engine="fast")
    ref = simulate(sc, seed=0, engine="reference")
    assert fast.engine == "fast" and ref.engine == "reference"
    assert np.any(np.asarray(ref.theta_s_hat) == np.array(sc.eaob.theta_min))
    for name in ("q_s", "f_e_hat", "theta_s_hat", "f_h_hat", "tau_s"):
        a, b = np.asarray(getattr(fast, name)), np.asarray(getattr(ref, name))
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * max(1.0, np.abs(b).max()))


def test_a_box_the_paper_presets_stay_in_changes_nothing():
    """The README's claim: on paper/nominal a box of ¼–4 × θ never acts (bit for bit)."""
    box = {"eaob.theta_min": [0.25, 0.5], "eaob.theta_max": [4.0, 8.0]}
    plain = simulate(load_scenario("paper/nominal"), engine="fast")
    boxed = simulate(load_scenario("paper/nominal", box), engine="fast")
    for name in ("f_e_hat", "f_h_hat", "theta_s_hat", "theta_m_hat", "q_s"):
        np.testing.assert_array_equal(getattr(plain, name), getattr(boxed, name))


@pytest.mark.parametrize(("value", "words"), [
    ([0.1], "expected 2 numbers"),
    ([0.0, 0.2], "must be > 0"),
    ([0.1, float("nan")], "must be finite"),
    ([0.1, 2.5], "above the initial θ̂"),
    ("0.1", "expected a list"),
])
def test_scenario_errors_name_the_key(value, words):
    with pytest.raises(ScenarioError, match=r"eaob\.theta_min") as err:
        load_scenario("paper/nominal", {"eaob.theta_min": value})
    assert words in str(err.value)


def test_upper_bound_errors_name_the_key():
    with pytest.raises(ScenarioError, match=r"eaob\.theta_max = \[5.0, 1.0\]: below the initial"):
        load_scenario("paper/nominal", {"eaob.theta_max": [5.0, 1.0]})
    with pytest.raises(ScenarioError, match=r"eaob\.theta_max = \[5.0, 0.0\]: .*must be > 0"):
        load_scenario("paper/nominal", {"eaob.theta_max": [5.0, 0.0]})


def test_the_unscented_eaob_refuses_a_bound():
    with pytest.raises(ScenarioError, match=r"eaob\.theta_min.*'eaob-ukf' keeps no bounds"):
        load_scenario("paper/nominal", {"eaob.theta_min": [0.1, 0.2], "observer": "eaob-ukf"})
    with pytest.raises(ScenarioError, match=r"eaob\.theta_max.*'eaob-ukf' keeps no bounds"):
        load_scenario("paper/nominal", {"eaob.theta_max": [9.0, 9.0], "observer": "eaob-ukf"})


def test_a_payload_bound_may_be_zero():
    sc = load_scenario("panda/payload", {"eaob.theta_min": [0.0]})
    assert sc.eaob.theta_min == (0.0,)
