"""Matched delay: every observer's tuning factor is a valid scenario change that makes its step
faster, and the bisection finds 50 ms or says why not."""

import math

import numpy as np
import pytest

from teleobs.compare import openloop, tuning
from teleobs.observers import OBSERVERS
from teleobs.observers.eaob import scaled_force_noise
from teleobs.scenarios import load_scenario


@pytest.mark.parametrize("observer", list(OBSERVERS))
def test_every_observer_has_a_speed_factor_that_speeds_its_step(observer):
    """``speed(sc, s)`` gives scenario keys that load, ``s = 1`` changes nothing, and doubling
    ``s`` shortens the noise-free step's t50."""
    base = openloop.base_scenario(observer)
    same = load_scenario("paper/nominal", {"observer": observer, "robot.q0": list(openloop.Q0),
                                           **OBSERVERS[observer].speed(base, 1.0)})
    assert same == base
    slow, fast = tuning.step_t50(observer, 1.0, 2.0), tuning.step_t50(observer, 2.0, 2.0)
    assert math.isfinite(fast) and (not math.isfinite(slow) or fast < 0.95 * slow)


def test_the_force_noise_factor_scales_the_force_block_only():
    sc = load_scenario("paper/nominal")
    diag = sc.eaob.slave.Q
    out = np.array(scaled_force_noise(diag, sc, 4.0))
    assert np.array_equal(out[4:6], 4.0 * np.array(diag[4:6]))
    assert np.array_equal(out[[0, 1, 2, 3, 6, 7]], np.array(diag)[[0, 1, 2, 3, 6, 7]])
    full = np.diag(np.array(diag, float))
    full[4, 6] = full[6, 4] = 0.5  # a force–θ covariance: scaled by √s
    got = np.array(scaled_force_noise([list(r) for r in full], sc, 4.0))
    assert got[4, 4] == 4.0 * full[4, 4] and got[4, 6] == 2.0 * 0.5 and got[6, 6] == full[6, 6]
    assert np.all(np.linalg.eigvalsh(got) >= -1e-12)


def test_the_eso_is_matched_to_50_ms_and_the_result_repeats():
    cal = tuning.calibrate("eso")
    assert cal.matched and cal.reason == ""
    assert abs(cal.t50 - tuning.TARGET) < tuning.TOLERANCE
    # ω ∝ 1/t50 for the ESO: the factor is its published t50 over 50 ms
    assert cal.scale == pytest.approx(53.4856e-3 / 0.05, rel=0.01)
    assert tuning.step_t50("eso", cal.scale) == cal.t50


def test_a_factor_that_cannot_reach_the_target_is_reported(monkeypatch):
    """A t50 that saturates at 80 ms, and one that jumps over 50 ms: no match, a reason."""
    monkeypatch.setattr(tuning, "step_t50", lambda o, s, d=None: 0.08 + 0.1 / s)
    cal = tuning.calibrate("eso")
    assert not cal.matched and cal.reason.startswith("t50 still 80.0 ms")
    monkeypatch.setattr(tuning, "step_t50", lambda o, s, d=None: 0.2 if s < 3.0 else 0.02)
    cal = tuning.calibrate("eso")
    assert not cal.matched and "jumps" in cal.reason
    monkeypatch.setattr(tuning, "step_t50", lambda o, s, d=None: math.nan)
    cal = tuning.calibrate("eso")
    assert not cal.matched and "never reaches half the step" in cal.reason
