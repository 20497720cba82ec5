"""The engines: the golden outputs of the code before the redesign, the engines against each
other (asserting which ran), the registry's choice, and a compiled engine that fails or is
missing."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from shared_runs import preset_run

from teleobs import load_scenario, simulate
from teleobs.observers import DISCRETISATIONS, OBSERVERS
from teleobs.record import NAMES
from teleobs.scenarios import preset_ids
from teleobs.simulation import EngineError, build
from teleobs.simulation import compiled as compiled_loop
from teleobs.simulation.compiled import OBSERVERS as COMPILED

GOLDEN = Path(__file__).parents[1] / "data" / "golden"
PAPER = [pid for pid in preset_ids() if pid.startswith("paper/")]
# paper/params with the EAOB adapts θ̂ through a transient that amplifies round-off: a 1e-14 rad
# change of q0 moves it by 1.1e-9 of a signal's scale within one engine (test below); the new
# code's operation order moves it by 7.3e-10 (measured)
TOLERANCE = {"paper_params_eaob.npz": 5e-9}


def worst_error(traj, reference: dict, every: int = 1) -> tuple[float, str]:
    """The largest deviation of any signal from ``reference`` relative to the signal's scale,
    and the signal's name; inf if the shapes differ."""
    worst, which = 0.0, ""
    for name in NAMES:
        if name not in reference:
            continue
        a, b = getattr(traj, name)[::every], reference[name]
        if a.shape != b.shape:
            return np.inf, name
        err = np.abs(a - b).max(initial=0.0) / max(np.abs(b).max(initial=0.0), 1e-12)
        if err > worst:
            worst, which = err, name
    return worst, which


#: the golden runs the readable engine repeats (10 s each; it is held to the compiled one on
#: every paper preset below): the paper preset with every feature on (noise, faults, θ
#: adapting), and each URDF robot with one observer, the other on the other
REFERENCE_GOLDEN = {"paper_both_eaob", "panda_payload_eaob", "ur5_contact_nicosia"}


def _golden_cases():
    cases = []
    for path in sorted(GOLDEN.glob("*.npz")):
        robot = not path.name.startswith("paper_")
        engines = [] if robot else ["fast"]  # the compiled loop runs the paper's arm only
        if path.stem in REFERENCE_GOLDEN:
            engines.append("reference")
        for engine in engines:
            # the robots' runs are test_robots' too: on its worker, simulated once
            marks = ([pytest.mark.slow] if engine == "reference" else []) + (
                [pytest.mark.xdist_group("robots")] if robot else [])
            cases.append(pytest.param(path, engine, marks=marks, id=f"{path.stem}-{engine}"))
    return cases


def test_the_readable_engines_golden_cases_exist():
    """A misspelt name in `REFERENCE_GOLDEN` would drop its case without a word."""
    assert REFERENCE_GOLDEN <= {p.stem for p in GOLDEN.glob("*.npz")}


@pytest.mark.parametrize("path, engine", _golden_cases())
def test_golden_outputs_are_reproduced(path, engine):
    """Saved from the commit before the redesign (tests/data/make_golden.py, the reference
    engine then): same status, same length, every signal within 1e-9 of its scale."""
    with np.load(path) as data:
        # signals added since (the channel's books) are not in the golden files
        golden = {name: data[name] for name in NAMES if name in data}
        meta = json.loads(str(data["meta"]))
    if path.name.startswith("paper_"):
        traj = simulate(load_scenario(meta["preset"], {"observer": meta["observer"]}),
                        engine=engine)
    else:  # a URDF robot: the readable engine, the run test_robots checks too
        traj = preset_run(meta["preset"], meta["observer"])
    assert traj.engine == engine
    assert (traj.status, traj.n_steps, traj.t_diverged) == (
        meta["status"], meta["n_steps"], meta["t_diverged"])
    worst, which = worst_error(traj, golden, meta["every"])
    assert worst <= TOLERANCE.get(path.name, 1e-9), (which, worst)


#: the first second of each golden run the readable engine does not repeat whole
PREFIX = 1.0


@pytest.mark.parametrize("path", [p for p in sorted(GOLDEN.glob("*.npz"))
                                  if p.stem not in REFERENCE_GOLDEN], ids=lambda p: p.stem)
def test_the_readable_engine_starts_every_other_golden_run(path):
    """The golden runs the readable engine does not repeat whole (the compiled loop does the
    paper's, and the engines agree on every preset below), for their first second: the
    same samples, each within 1e-9 of the signal's scale over that second; one that diverged
    within it, at the same sample."""
    with np.load(path) as data:
        golden = {name: data[name] for name in NAMES if name in data}
        meta = json.loads(str(data["meta"]))
    every = meta["every"]
    sc = load_scenario(meta["preset"], {"observer": meta["observer"], "duration": PREFIX})
    traj = simulate(sc, engine="reference")
    assert traj.engine == "reference"
    if meta["t_diverged"] is not None and meta["t_diverged"] < PREFIX:
        assert (traj.status, traj.n_steps, traj.t_diverged) == (
            meta["status"], meta["n_steps"], meta["t_diverged"])
    else:
        assert traj.status != "diverged" and traj.n_steps == round(PREFIX / sc.dt) + 1
    kept = len(traj.t[::every])
    worst, which = worst_error(traj, {k: v[:kept] for k, v in golden.items()}, every)
    assert worst <= TOLERANCE.get(path.name, 1e-9), (which, worst)


# The "discrete" form on the noise-free presets amplifies round-off (its gains are huge): a
# looser bound and, on paper/nominal, a shorter horizon.
LOOSE = {("paper/nominal", "discrete"): (0.15, 1e-7), ("paper/params", "discrete"): (1.0, 1e-6)}
#: every observer the compiled loop has a kernel for (the others are refused: `test_refusals`)
CASES = [(pid, "eaob", d) for pid in PAPER for d in DISCRETISATIONS] + [
    (pid, obs, "cd-ekf") for pid in PAPER for obs in OBSERVERS
    if obs != "eaob" and obs in COMPILED]


def _agree(fast, ref, tol):
    assert (fast.engine, ref.engine) == ("fast", "reference")
    assert (fast.status, fast.t_diverged, fast.n_steps) == (ref.status, ref.t_diverged,
                                                             ref.n_steps)
    worst, which = worst_error(fast, ref.signals)
    assert worst <= tol, (which, worst)


@pytest.mark.parametrize("pid, observer, disc", CASES)
def test_both_engines_agree(pid, observer, disc):
    """Every discretisation and observer on every paper preset, 1 s: the compiled loop and the
    readable one (same drivers, different orchestration) agree to round-off."""
    duration, tol = LOOSE.get((pid, disc), (1.0, 1e-9))
    sc = load_scenario(pid, {"duration": duration, "observer": observer,
                             "eaob.discretisation": disc})
    _agree(simulate(sc, engine="fast"), simulate(sc, engine="reference"), tol)


def test_a_wall_runs_compiled_and_agrees():
    sc = load_scenario("paper/nominal", {"duration": 1.0, "environment.kind": "wall",
                                         "environment.normal": [1.0, 0.0],
                                         "environment.rest": [1.5, 0.0]})
    fast, ref = simulate(sc, engine="fast"), simulate(sc, engine="reference")
    _agree(fast, ref, 1e-9)
    assert np.abs(fast.f_e).max() > 0.1  # the wall was touched


def test_a_compiled_loop_that_returns_garbage_fails_the_equivalence(monkeypatch):
    """The check above can fail: a loop that records a wrong torque is caught."""
    real = compiled_loop.run

    def wrong(rec, *args):
        out = real(rec, *args)
        rec[:, -3] += 1e-6  # a column of tau_s
        return out

    monkeypatch.setattr(compiled_loop, "run", wrong)
    sc = load_scenario("paper/nominal", {"duration": 0.2})
    with pytest.raises(AssertionError):
        _agree(simulate(sc, engine="fast"), simulate(sc, engine="reference"), 1e-9)


@pytest.mark.parametrize("engine", ["fast", "auto"])
def test_a_compiled_loop_that_raises_is_not_answered_by_the_reference(monkeypatch, engine):
    def broken(*args):
        raise IndexError("a bug")

    monkeypatch.setattr(compiled_loop, "run", broken)
    with pytest.raises(IndexError, match="a bug"):
        simulate(load_scenario("paper/nominal", {"duration": 0.1}), engine=engine)


def test_params_eaob_amplifies_round_off():
    """A 1e-14 rad change of q0 moves paper/params (EAOB, 10 s) by more than 5e-10 of a
    signal's scale: the tolerance of its golden case is at the problem's own conditioning."""
    a = simulate(load_scenario("paper/params", {"observer": "eaob"}))
    b = simulate(load_scenario("paper/params", {"observer": "eaob", "robot.q0": [1e-14, 0.0]}))
    assert worst_error(b, a.signals)[0] > 5e-10


def test_auto_takes_the_fastest_engine_that_supports_the_scenario():
    paper = load_scenario("paper/both", {"duration": 0.01})
    assert simulate(paper).engine == "fast"
    pin = load_scenario("paper/both", {"duration": 0.01, "model.backend": "pinocchio"})
    assert simulate(pin).engine == "reference"
    assert simulate(paper, system=build(paper)).engine == "reference"  # custom components


def test_fast_refuses_what_it_does_not_support():
    sc = load_scenario("panda/payload", {"duration": 0.01})
    with pytest.raises(EngineError, match="closed-form planar2r arm only"):
        simulate(sc, engine="fast")
    with pytest.raises(EngineError, match="custom components"):
        paper = load_scenario("paper/both", {"duration": 0.01})
        simulate(paper, system=build(paper), engine="fast")
    with pytest.raises(EngineError, match="unknown engine 'gpu'"):
        simulate(paper, engine="gpu")
    # an observer without a kernel there: the unscented EAOB
    ukf = load_scenario("paper/both", {"duration": 0.01, "observer": "eaob-ukf"})
    with pytest.raises(EngineError, match="observer 'eaob-ukf' has no kernel in the compiled"):
        simulate(ukf, engine="fast")
    assert simulate(ukf).engine == "reference"


WITHOUT_NUMBA = """
import sys
sys.modules["numba"] = None  # `import numba` now raises ImportError
from teleobs.__main__ import main
sys.exit(main())
"""


def _without_numba(*args, cwd):
    return subprocess.run([sys.executable, "-c", WITHOUT_NUMBA, *args], capture_output=True,
                          text=True, timeout=600, cwd=cwd)


@pytest.mark.slow
def test_without_numba_fast_is_refused_and_auto_runs_the_reference(tmp_path):
    """numba's import made to fail: ``--engine fast`` is one line and exit 2, nothing
    written; the default runs the readable engine (its kernels as plain Python), says so, and
    records it; the numbers are those of the compiled kernels."""
    args = ("run", "paper/both", "--set", "duration=0.05")
    bad = _without_numba(*args, "--engine", "fast", "--out", "fast", cwd=tmp_path)
    assert bad.returncode == 2, bad.stderr
    lines = bad.stderr.strip().splitlines()
    assert len(lines) == 1 and "numba cannot be imported" in lines[0], bad.stderr
    assert not (tmp_path / "fast").exists()
    good = _without_numba(*args, "--out", "auto", cwd=tmp_path)
    assert good.returncode == 0, good.stderr
    assert "teleobs: engine reference" in good.stderr
    metrics = json.loads((tmp_path / "auto" / "metrics.json").read_text())
    assert metrics["engine"] == "reference"
    from teleobs.simulation import Trajectory

    python = Trajectory.load(tmp_path / "auto" / "trajectory.npz")
    assert python.engine == "reference"
    compiled = simulate(load_scenario("paper/both", {"duration": 0.05}), engine="reference")
    worst, which = worst_error(python, compiled.signals)
    assert worst <= 1e-12, (which, worst)
    # a Pinocchio arm too (its compiled products run as Python)
    robot = _without_numba("run", "panda/payload", "--set", "duration=0.003", "--out", "panda",
                           cwd=tmp_path)
    assert robot.returncode == 0, robot.stderr
    assert json.loads((tmp_path / "panda" / "metrics.json").read_text())["engine"] == "reference"
