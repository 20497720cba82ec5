"""The open-loop cases of `teleobs compare`: t50 and overshoot against closed forms, the
exact-model accuracy of each observer, and the measures on signals made by hand."""

import math

import numpy as np
import pytest

from teleobs.compare import openloop as ol
from teleobs.compare import study
from teleobs.observers.eso import T50_TIMES_OMEGA


def _run(t, f_hat, f=None, status="ok"):
    f_hat = np.asarray(f_hat, float)
    return ol.OpenLoopRun(np.asarray(t, float), np.zeros_like(f_hat) if f is None else f,
                          f_hat, status)


def test_t50_is_interpolated_between_samples_and_overshoot_read_along_the_step():
    t = np.arange(0, 0.5, 1e-3)
    # progress along F ramps from 0 at the step to 1 at 0.1037 s after it (half-way between
    # samples, at 51.85 ms), then 1.2
    x = np.clip((t - ol.T_STEP) / 0.1037, 0.0, None)
    x = np.where(x > 1.0, 1.2, x)
    r = _run(t, x[:, None] * ol.F[None, :])
    assert ol.t50(r) == pytest.approx(0.05185, abs=1e-9)
    assert ol.overshoot(r) == pytest.approx(0.2, abs=1e-12)
    # a component across F does not count: (F + F⊥)/2 is half of the step
    perp = np.array([1.5, 2.0])
    assert perp @ ol.F == 0.0
    half = _run(t[:3], np.array([ol.F / 2 + perp] * 3))
    assert ol.progress(half) == pytest.approx([0.5] * 3)


def test_t50_is_nan_when_the_estimate_never_gets_there():
    t = np.arange(0, 1.0, 1e-3)
    assert math.isnan(ol.t50(_run(t, np.tile(0.4 * ol.F, (t.size, 1)))))
    # and five time constants of a t50 that is too long leave no settled window
    assert not ol.settled(_run(t, np.zeros((t.size, 2))), 0.5).any()


def test_the_run_refuses_an_unknown_case():
    with pytest.raises(ValueError, match="case = 'ramp'"):
        ol.run("ramp", "eso")


@pytest.mark.parametrize("observer, overrides, analytic", [
    ("momentum", {"momentum.velocity_source": "difference"}, math.log(2) / 50.0),
    ("momentum", {"momentum.velocity_source": "difference", "momentum.order": 2},
     1.678 / 50.0),
    ("eso", {}, T50_TIMES_OMEGA[1] / 50.0),
    ("sta", {}, 2.674 / 44.0),
])
def test_t50_is_the_analytic_value(observer, overrides, analytic):
    """The held arm, the exact model: the momentum observer is r = ω/(s + ω) τ_ext (first
    order; second order ω²/(s + ω)²), the ESO's step the Gamma(3) law, the super-twisting
    observer's its low-pass once sliding: each t50 within 10% (the issue's bound; measured
    0.1–0.5%)."""
    r = ol.run("step", observer, overrides, duration=0.6)
    assert r.status == "ok"
    assert ol.t50(r) == pytest.approx(analytic, rel=0.1)
    assert ol.t50(r) == pytest.approx(analytic, rel=0.01)


@pytest.mark.parametrize("observer", ["eaob", "eso", "momentum", "sta"])
def test_the_exact_model_is_unbiased_and_finds_no_force_where_there_is_none(observer):
    """As published: the step's bias five time constants after it is below 0.02 N, it does
    not drift, and a swinging arm without force gives |f̂| < 1e-3 N. (nicosia and eaob-ukf
    do not: compare reports it, `test_study`.)"""
    t50 = ol.t50(ol.run("step", observer, duration=8.0))
    step = ol.run("step", observer, duration=study.open_duration(t50))
    m = ol.measure(step, t50)
    assert m["window"]
    assert math.isfinite(m["bias"]) and m["bias"] < 0.02, m["bias"]
    assert m["drift"] < 0.02
    zero = ol.run("zero", observer)
    assert zero.status == "ok"
    assert np.abs(zero.f_hat).max() < 1e-3


def test_nicosia_is_biased_at_rest_as_its_fixed_point_says():
    """(20) as printed settles with a phantom velocity whose Coriolis term biases f̂
    (observers/nicosia.py): far more than 0.02 N on the step, as compare reports."""
    step = ol.run("step", "nicosia", duration=6.0)
    m = ol.measure(step, ol.t50(step))
    assert m["bias"] > 0.1


def test_noise_std_is_measured_against_the_noise_free_run_and_seeds_repeat():
    clean = ol.run("step", "eso")
    a, b = (ol.run("step", "eso", seed=3) for _ in range(2))
    assert np.array_equal(a.f_hat, b.f_hat)  # the same seed, bit for bit
    other = ol.run("step", "eso", seed=4)
    assert not np.array_equal(a.f_hat, other.f_hat)
    m = ol.measure(clean, ol.t50(clean), [a, other])
    assert len(m["noise_std"]) == 2 and all(v > 0 for v in m["noise_std"])
    w = ol.settled(clean, ol.t50(clean))
    expected = np.sqrt(np.mean((a.f_hat - clean.f_hat)[w].std(axis=0) ** 2))
    assert m["noise_std"][0] == pytest.approx(expected, rel=1e-12)
    assert m["rmse"][0] == pytest.approx(np.sqrt(np.mean((a.f_hat - a.f) ** 2)), rel=1e-12)


def test_a_wrong_inertia_misleads_the_fixed_model_observers_and_not_the_eaob():
    """The inertia case: the step on an arm swinging ±0.5 rad, clear of the singularity, every
    model's θ̂ 20% high. With the exact model the ESO's settled error is small; with the wrong
    one it is large, and the EAOB's (which estimates θ) stays small."""
    def error(observer, scale):
        t50 = ol.t50(ol.run("step", observer, duration=8.0))
        r = ol.run("inertia", observer, {"model.theta_scale": scale},
                   duration=study.open_duration(t50))
        assert np.abs(np.sin(r.q[:, 1])).min() > 0.5  # q2 stays away from 0 and π
        return ol.measure(r, t50, periodic=True)["error"]

    assert error("eso", 1.0) < 0.05
    wrong = error("eso", 1.2)
    assert wrong > 0.2
    assert error("eaob", 1.2) < 0.25 * wrong


def test_an_observer_that_gives_up_counts_as_diverged(monkeypatch):
    """An observer that raises (as the EAOB does when its covariance stops being positive
    definite) stops the run before that sample, with the reason."""
    from teleobs.observers import OBSERVERS
    cls = OBSERVERS["eso"]
    step = cls.step

    def failing(self, state, meas):
        if meas.t > 0.1 + 1e-9:
            raise ValueError("covariance lost")
        return step(self, state, meas)

    monkeypatch.setattr(cls, "step", failing)
    r = ol.run("step", "eso", duration=0.3)
    assert r.status == "diverged" and "covariance lost" in r.reason
    assert r.t[-1] == pytest.approx(0.1)


def test_the_master_side_sees_the_same_step_with_its_own_sign():
    """The master's arm feels +Jᵀ f (15a) and its observer estimates f_h: the same step
    response as the slave's (the ESO's t50 is the closed form on both)."""
    slave = ol.run("step", "eso", duration=0.6)
    master = ol.run("step", "eso", duration=0.6, side="master")
    # not bit-equal: the Coriolis terms of the estimate's transient velocity see the sign
    assert ol.t50(master) == pytest.approx(ol.t50(slave), rel=1e-3)
    assert np.abs(master.f_hat[-1] - ol.F).max() < 1e-3
    with pytest.raises(ValueError, match="side = 'left'"):
        ol.run("step", "eso", side="left")


def test_the_step_also_runs_on_a_urdf_arm_held_still():
    """panda/payload's arm at its own q0, gravity held with the true θ (the payload left out:
    the exact model), the step on its two task axes."""
    r = ol.run("step", "eso", preset="panda/payload", duration=0.5)
    assert r.status == "ok" and r.f.shape[1] == 2
    assert np.abs(r.q - r.q[0]).max() < 1e-9
    assert ol.t50(r) == pytest.approx(T50_TIMES_OMEGA[1] / 50.0, rel=0.02)
    with pytest.raises(ValueError, match="swings the 2-DOF arm"):
        ol.run("zero", "eso", preset="panda/payload")
