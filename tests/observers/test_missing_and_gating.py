"""Missing samples predict only; the chi-square gate rejects outliers and nothing else."""

import math

import numpy as np
import pytest
from scipy.stats import chi2

from teleobs.model import Planar2R
from teleobs.observers import (
    DISCRETISATIONS,
    EaobSettings,
    ExtendedActiveObserver,
    Measurement,
    NicosiaObserver,
    NicosiaSettings,
)
from teleobs.observers.base import MISSING, REJECTED, USED
from teleobs.observers.ekf import nis, propagate
from teleobs.simulation.build import gate_threshold

H = np.hstack((np.eye(2), np.zeros((2, 6))))


def _eaob(disc="cd-ekf", gate=math.inf):
    s = EaobSettings(Q=np.diag([1e-10] * 4 + [5.0, 5.0, 0.1, 0.1]), R=np.diag([1e-5, 1e-5]),
                     P0=np.diag([1e-4] * 4 + [1.0, 1.0, 0.1, 0.1]), theta0=np.array([1.0, 2.0]),
                     f0=np.zeros(2), dt=1e-3, discretisation=disc, substeps=2, gate=gate)
    return ExtendedActiveObserver(Planar2R(), s, -1.0)


def _warm(obs, n=50):
    st = obs.init(np.array([0.4, 0.8]), np.zeros(2))
    for k in range(n):
        st, _ = obs.step(st, Measurement(k * 1e-3, np.array([0.4, 0.8]), np.array([0.1, 0.0])))
    return st


def test_gate_threshold_is_the_chi_square_quantile():
    assert gate_threshold(0.99, 2) == pytest.approx(chi2.ppf(0.99, 2), rel=1e-12)
    assert gate_threshold(0.9999, 7) == pytest.approx(chi2.ppf(0.9999, 7), rel=1e-10)
    assert gate_threshold(1.0, 2) == math.inf


def test_nis_closed_form():
    x, P, R = np.zeros(8), np.eye(8) * 0.5, np.eye(2) * 0.5
    assert nis(x, P, np.array([1.0, 1.0]), H, R) == pytest.approx(2.0)


@pytest.mark.parametrize("disc", DISCRETISATIONS)
def test_a_missing_sample_predicts_only(disc):
    obs = _eaob(disc)
    st = _warm(obs)
    tau = np.array([0.1, 0.0])
    for y in (np.array([np.nan, np.nan]), np.array([0.4, np.inf])):
        new, est = obs.step(st, Measurement(st.t + 1e-3, y, tau))
        assert est.sample == MISSING
        Q = obs.settings.Q if disc != "discrete" else np.zeros((8, 8))
        x, P = propagate(st.x, st.P, lambda xx: obs.drift_and_jacobian(xx, tau), Q, 1e-3, 2)
        if disc == "discrete":
            P = P + obs.settings.Q
        np.testing.assert_allclose(new.x, x, rtol=0, atol=1e-15)
        np.testing.assert_allclose(new.P, P, rtol=1e-13, atol=1e-18)
        assert np.all(np.isfinite(new.x)) and np.all(np.isfinite(new.P))


@pytest.mark.parametrize("disc", DISCRETISATIONS)
def test_gate_rejects_an_outlier_and_keeps_a_good_sample(disc):
    gated, open_ = _eaob(disc, gate_threshold(0.99, 2)), _eaob(disc)
    st = _warm(gated)
    tau = np.array([0.1, 0.0])
    good = Measurement(st.t + 1e-3, np.array([0.4005, 0.7995]), tau)
    bad = Measurement(st.t + 1e-3, np.array([0.4 + 0.5, 0.8]), tau)
    a, ea = gated.step(st, good)
    b, eb = open_.step(st, good)
    assert ea.sample == eb.sample == USED
    np.testing.assert_array_equal(a.x, b.x)  # a sample inside the gate: as with no gate
    r, er = gated.step(st, bad)
    assert er.sample == REJECTED
    missing, _ = gated.step(st, Measurement(st.t + 1e-3, np.array([np.nan, np.nan]), tau))
    np.testing.assert_array_equal(r.x, missing.x)  # rejected: the same as missing
    _, eu = open_.step(st, bad)
    assert eu.sample == USED  # no gate: the outlier is used


def test_rejected_outlier_leaves_the_force_estimate_alone():
    gated, open_ = _eaob(gate=gate_threshold(0.99, 2)), _eaob()
    st = _warm(gated)
    bad = Measurement(st.t + 1e-3, np.array([0.9, 0.8]), np.array([0.1, 0.0]))
    jump_gated = np.abs(gated.step(st, bad)[1].f - st.x[4:6]).max()
    jump_open = np.abs(open_.step(st, bad)[1].f - st.x[4:6]).max()
    assert jump_gated < 1e-3 < jump_open


def test_nicosia_holds_the_last_sample():
    obs = NicosiaObserver(Planar2R(), NicosiaSettings(K1=np.eye(2) * 20, K2=np.eye(2) * 200,
                                                      theta=np.array([1.0, 2.0]), dt=1e-3),
                          -1.0)
    st = obs.init(np.array([0.4, 0.8]), np.zeros(2))
    tau = np.zeros(2)
    st, _ = obs.step(st, Measurement(0.0, np.array([0.41, 0.79]), tau))
    a, ea = obs.step(st, Measurement(1e-3, np.array([np.nan, np.nan]), tau))
    b, eb = obs.step(st, Measurement(1e-3, np.array([0.41, 0.79]), tau))
    assert ea.sample == MISSING and eb.sample == USED
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(ea.f, eb.f)
