"""The compiled twin (`teleobs.fast`) against the readable reference, run by run."""

import numpy as np
import pytest

from teleobs import load_scenario, simulate
from teleobs.observers import DISCRETISATIONS, OBSERVERS
from teleobs.scenarios import preset_ids
from teleobs.simulation import SIGNALS

# the compiled engine covers the paper's arm (URDF robots always run the reference loop)
PAPER = [pid for pid in preset_ids() if pid.startswith("paper/")]
CASES = [(pid, "eaob", d) for pid in PAPER for d in DISCRETISATIONS] + [
    (pid, obs, "cd-ekf") for pid in PAPER for obs in OBSERVERS if obs != "eaob"]


# The "discrete" form on the noise-free presets amplifies round-off (its gains are huge, see
# test_discrete_nominal_is_sensitive_to_round_off): a looser bound and, on paper/nominal, a
# shorter horizon.
LOOSE = {("paper/nominal", "discrete"): (0.15, 1e-7), ("paper/params", "discrete"): (1.0, 1e-6)}


@pytest.mark.parametrize("pid, observer, disc", CASES)
def test_fast_engine_equals_reference(pid, observer, disc):
    """Same status, same divergence time, every signal within 1e-9 of its scale for 1 s.

    The two differ only in the order of floating-point operations (loops over the structure
    of F and H instead of dense products), so they agree to round-off.
    """
    duration, tol = LOOSE.get((pid, disc), (1.0, 1e-9))
    sc = load_scenario(pid, {"duration": duration, "observer": observer,
                             "eaob.discretisation": disc})
    fast, ref = simulate(sc, engine="fast"), simulate(sc, engine="reference")
    assert fast.status == ref.status
    assert fast.t_diverged == ref.t_diverged
    assert fast.n_steps == ref.n_steps
    for name in SIGNALS:
        a, b = getattr(fast, name), getattr(ref, name)
        scale = 1.0 + np.abs(b).max(initial=0.0)
        assert np.abs(a - b).max(initial=0.0) <= tol * scale, name


def test_discrete_nominal_is_sensitive_to_round_off():
    """The "discrete" EAOB on paper/nominal amplifies a 1e-15 rad change of q0 beyond 1e-7 of
    the torque scale within 0.5 s in the reference itself: the engines can only agree on it
    over a shorter horizon."""
    base = {"duration": 0.5, "eaob.discretisation": "discrete", "observer": "eaob"}
    a = simulate(load_scenario("paper/nominal", base), engine="reference")
    b = simulate(load_scenario("paper/nominal", {**base, "robot.q0": [1e-15, 0.0]}),
                 engine="reference")
    assert np.abs(a.tau_s - b.tau_s).max() > 1e-7 * (1 + np.abs(a.tau_s).max())


def test_fast_engine_same_seed_same_run():
    sc = load_scenario("paper/both", {"duration": 0.3, "seed": 5})
    a, b = simulate(sc), simulate(sc)
    for name in SIGNALS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_unknown_engine_is_rejected():
    with pytest.raises(ValueError, match="engine"):
        simulate(load_scenario("paper/nominal", {"duration": 0.01}), engine="gpu")


def _whole_run(args):
    pid, observer = args
    sc = load_scenario(pid, {"observer": observer})
    fast, ref = simulate(sc, engine="fast"), simulate(sc, engine="reference")
    worst = max(np.abs(getattr(fast, n) - getattr(ref, n)).max(initial=0.0)
                / (1.0 + np.abs(getattr(ref, n)).max(initial=0.0)) for n in SIGNALS)
    return fast.status, ref.status, fast.t_diverged, ref.t_diverged, worst


# paper/params with the EAOB adapts θ̂ through a fast transient that amplifies round-off: it
# reaches 1.3e-9 (measured), above the 1e-9 the other seven runs keep; a 1e-15 rad change of q0
# moves the run by 5.5e-10 within one engine (test below), so 1e-9 is at the problem's own
# conditioning and only bit-identical arithmetic would meet it.
WHOLE_RUN_TOL = {("paper/params", "eaob"): 5e-9}


def test_params_eaob_amplifies_round_off():
    """A 1e-15 rad change of q0 moves paper/params (EAOB, 10 s) by more than 2e-10 of the
    torque scale: the same order as the engines' 1.3e-9."""
    a = simulate(load_scenario("paper/params", {"observer": "eaob"}))
    b = simulate(load_scenario("paper/params", {"observer": "eaob", "robot.q0": [1e-15, 0.0]}))
    assert np.abs(a.tau_s - b.tau_s).max() > 2e-10 * (1 + np.abs(a.tau_s).max())


@pytest.mark.slow
def test_whole_preset_runs_agree_to_1e_9():
    """Every preset with both observers, the full 10 s, as the presets define them."""
    from concurrent.futures import ProcessPoolExecutor

    cases = [(pid, obs) for pid in PAPER for obs in sorted(OBSERVERS)]
    with ProcessPoolExecutor(2) as pool:
        for case, (fs, rs, ft, rt, worst) in zip(cases, pool.map(_whole_run, cases),
                                                 strict=True):
            assert fs == rs and ft == rt, case
            assert worst < WHOLE_RUN_TOL.get(case, 1e-9), (case, worst)
