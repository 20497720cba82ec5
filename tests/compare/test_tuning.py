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
    assert openloop.base_scenario(observer, OBSERVERS[observer].speed(base, 1.0)) == base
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
    monkeypatch.setattr(tuning, "step_t50", lambda o, s, d=None, **kw: 0.08 + 0.1 / s)
    cal = tuning.calibrate("eso")
    assert not cal.matched and cal.reason.startswith("t50 still 80.0 ms")
    assert cal.first_t50 == pytest.approx(0.18)
    monkeypatch.setattr(tuning, "step_t50", lambda o, s, d=None, **kw: 0.2 if s < 3.0 else 0.02)
    cal = tuning.calibrate("eso")
    assert not cal.matched and "jumps" in cal.reason
    monkeypatch.setattr(tuning, "step_t50", lambda o, s, d=None, **kw: math.nan)
    cal = tuning.calibrate("eso")
    assert not cal.matched and "never reaches half its height" in cal.reason


def test_a_run_that_diverges_counts_as_too_fast(monkeypatch):
    """t50 = 0.4/s, and the run diverges above s = 10: the bracket stops there and the
    bisection finds s = 8."""
    monkeypatch.setattr(tuning, "step_t50", lambda o, s, d=None, **kw:
                        0.4 / s if s <= 10 else tuning.DIVERGED)
    cal = tuning.calibrate("eso")
    assert cal.matched and cal.scale == pytest.approx(8.0, rel=0.02)


def test_each_side_is_matched_where_the_sides_are_tuned_apart():
    """The EAOB's master and slave have their own Q: `matched` takes each side's keys at its
    own factor; the ESO's one key serves both."""
    assert tuning.sides("eaob", "paper/nominal") == ("master", "slave")
    assert tuning.sides("eso", "paper/nominal") == ("slave",)
    cals = {"master": tuning.Calibration("eaob", 4.0, 0.05, 1, side="master"),
            "slave": tuning.Calibration("eaob", 9.0, 0.05, 1)}
    got = tuning.matched("eaob", "paper/nominal", cals)
    sc = load_scenario("paper/nominal")
    assert got["eaob.master.Q"][4] == pytest.approx(4.0 * sc.eaob.master.Q[4])
    assert got["eaob.slave.Q"][4] == pytest.approx(9.0 * sc.eaob.slave.Q[4])
