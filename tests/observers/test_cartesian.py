"""The map from joint torques to forces that the torque observers share (`observers.cartesian`),
and the regularisation it reports."""

import numpy as np
import pytest

from teleobs.metrics import cartesian_metrics
from teleobs.observers.cartesian import map_settings
from teleobs.scenarios import load_scenario
from teleobs.simulation import simulate
from teleobs.simulation.build import build_model


def test_exact_is_the_map_without_damping():
    sc = load_scenario("paper/nominal", {"cartesian.map": "exact", "cartesian.damping": 0.2})
    assert map_settings(sc.cartesian) == {"singular_threshold": 0.05, "damping": 0.0}
    assert map_settings(load_scenario("paper/nominal").cartesian)["damping"] == 0.05


@pytest.mark.parametrize("observer", ["nicosia"])
def test_away_from_singularities_both_maps_agree(observer):
    changes = {"observer": observer, "duration": 1.0, "robot.q0": [0.3, 1.2]}
    dls = simulate(load_scenario("paper/nominal", changes))
    exact = simulate(load_scenario("paper/nominal", {**changes, "cartesian.map": "exact"}))
    assert cartesian_metrics(dls)["slave"]["damped_share"] == 0.0
    np.testing.assert_array_equal(dls.f_e_hat, exact.f_e_hat)
    np.testing.assert_array_equal(dls.f_h_hat, exact.f_h_hat)


def _by_numpy(model, q_hat, eps, lam_max):
    """The regularisation again, by numpy's SVD and the damping law written out."""
    sig = np.array([np.linalg.svd(model.jacobian(q), compute_uv=False)[-1] for q in q_hat])
    lam2 = np.where(sig < eps, lam_max ** 2 * (1.0 - (sig / eps) ** 2), 0.0)
    return sig.min(), np.mean(lam2 > 0), np.sqrt(lam2.max())


@pytest.mark.parametrize("backend", ["closed-form", "pinocchio"])
def test_the_reported_regularisation_is_the_damping_law_along_q_hat(backend):
    sc = load_scenario("paper/nominal", {"observer": "nicosia", "duration": 2.0,
                                         "model.backend": backend})
    tr = simulate(sc)
    rep = cartesian_metrics(tr)
    assert (rep["map"], rep["singular_threshold"], rep["damping"]) == ("dls", 0.05, 0.05)
    model = build_model(sc)
    for side, q_hat in (("master", tr.q_m_hat), ("slave", tr.q_s_hat)):
        sig, share, lam = _by_numpy(model, q_hat, 0.05, 0.05)
        assert rep[side]["sigma_min"] == pytest.approx(sig, abs=1e-9)
        assert rep[side]["damped_share"] == pytest.approx(share, abs=1e-12)
        assert rep[side]["max_lambda"] == pytest.approx(lam, abs=1e-9)
        # the singular start is damped, and then the arm leaves it
        assert 0.0 < rep[side]["damped_share"] < 0.2 and rep[side]["max_lambda"] > 0.04


@pytest.mark.parametrize("observer", ["eaob", "eaob-ukf"])
def test_the_observers_that_estimate_f_report_the_native_map(observer):
    tr = simulate(load_scenario("paper/nominal", {"observer": observer, "duration": 0.05}))
    assert cartesian_metrics(tr) == {"map": "native"}
