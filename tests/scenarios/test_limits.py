"""Resource limits checked before a run starts: the memory estimate against the real record and
the real peak, `limits.max_samples`, and the machine's memory."""

import re
import resource
import subprocess
import sys
import time

import numpy as np
import pytest

from teleobs.scenarios import ScenarioError, estimate_run, load_scenario
from teleobs.scenarios import io as scenario_io
from teleobs.simulation import simulate
from teleobs.simulation.trajectory import SIGNALS

SHORT = {"duration": 0.05}
CASES = [("paper/nominal", {}, "fast"), ("paper/both", {"sensor.dropout": 0.1}, "fast"),
         ("paper/noise", {"observer": "nicosia"}, "reference"),
         ("panda/payload", {}, "reference")]


@pytest.mark.parametrize("pid, changes, engine", CASES, ids=[c[0] for c in CASES])
def test_the_record_width_is_the_real_records(pid, changes, engine):
    sc = load_scenario(pid, {**SHORT, **changes})
    traj = simulate(sc, engine=engine)
    per_sample = sum(getattr(traj, name).size for name in SIGNALS) / traj.n_steps
    assert per_sample == estimate_run(sc).record_width
    assert traj.n_steps == estimate_run(sc).samples


@pytest.mark.parametrize("changes", [{}, {"sensor.noise_variance": 1e-5},
                                     {"sensor.noise_variance": 1e-5, "sensor.dropout": 0.1}])
def test_the_compiled_engine_is_counted_with_its_draws(changes):
    """The compiled loop's peak: its record and the trajectory's copy; its noise and fault
    draws, the network's schedule and the packets it keeps are freed before the copy is made,
    and are smaller than the record."""
    from teleobs.channel.coupling import backward_width, forward_width
    from teleobs.simulation.engines import ENGINES, n_steps

    sc = load_scenario("paper/nominal", {**SHORT, **changes})
    _, draws, net, _, layout = ENGINES["fast"].params(sc)
    steps = n_steps(sc)
    per_sample = (sum(a.size for a in (*draws, *net) if a.shape[-1] == steps or
                      a.shape[0] == steps) / steps + forward_width(2) + backward_width(2, 2))
    est = estimate_run(sc)
    assert est.record_width == layout.width
    assert est.floats == 2 * est.record_width > est.record_width + per_sample
    assert est.memory_bytes == scenario_io.BASE_BYTES + est.samples * est.floats * 8


def _limit_memory():
    """In the child: at most 6 GB of address space, so that a run the check let through fails
    at once instead of taking the machine's memory."""
    resource.setrlimit(resource.RLIMIT_AS, (6 << 30, 6 << 30))


def test_a_run_of_1e5_s_is_refused_before_it_starts_with_the_memory_it_needs(tmp_path):
    out = tmp_path / "out"
    start = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "teleobs.cli", "run", "paper/nominal", "--set",
                           "duration=1e5", "--out", str(out)], capture_output=True, text=True,
                          timeout=120, preexec_fn=_limit_memory)
    assert time.monotonic() - start < 30  # the run itself would take 15 minutes
    assert proc.returncode == 2 and proc.stdout == "", proc.stderr
    err = proc.stderr.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    match = re.fullmatch(r"teleobs: error: duration = 100000: 1e\+08 samples at dt = 0\.001 s "
                         r"need about (\d+) GB of memory \(limits\.max_samples = 5000000 allows "
                         r"about (\d+\.\d) GB\)", err)
    assert match, err
    need = estimate_run(load_scenario("paper/nominal", {"duration": 100.0})).floats * 8 * 1e8
    assert abs(float(match[1]) * 1e9 - need) < 1e9  # the estimate's figure, in GB
    assert 3.5 < float(match[2]) < 4.5
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_limits_max_samples_can_be_raised():
    with pytest.raises(ScenarioError, match=r"^duration = 6000: 6e\+06 samples .*limits\."
                                            r"max_samples = 5000000 allows"):
        load_scenario("paper/nominal", {"duration": 6000.0})
    sc = load_scenario("paper/nominal", {"duration": 6000.0, "limits.max_samples": 10_000_000})
    assert sc.limits.max_samples == 10_000_000


def test_a_run_needing_more_memory_than_the_machine_has_is_refused(monkeypatch):
    monkeypatch.setattr(scenario_io, "_physical_memory", lambda: 8e9)
    changes = {"duration": 2e4, "limits.max_samples": 10**9}
    with pytest.raises(ScenarioError, match=r"^duration = 20000: 2e\+07 samples .* need about "
                                            r"17 GB of memory, more than this machine's 8 GB$"):
        load_scenario("paper/nominal", changes)
    monkeypatch.setattr(scenario_io, "_physical_memory", lambda: 64e9)
    assert load_scenario("paper/nominal", changes).duration == 2e4


# VmHWM, the peak of this process's own memory: getrusage's ru_maxrss would also count the
# parent's before exec (subprocess uses vfork), i.e. the whole test session's
MAXRSS = ("import re, sys; from teleobs.cli import main; rc = main(sys.argv[1:]); "
          "hwm = re.search(r'VmHWM:\\s+(\\d+) kB', open('/proc/self/status').read()).group(1); "
          "print('maxrss', hwm); sys.exit(rc)")


def _peak(tmp_path, duration):
    """Peak RSS (bytes) of `teleobs run paper/both` with dropout, and its trajectory's size."""
    out = tmp_path / f"run-{duration}"
    proc = subprocess.run([sys.executable, "-c", MAXRSS, "run", "paper/both", "--set",
                           f"duration={duration}", "--set", "sensor.dropout=0.1", "--out",
                           str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    kib = int(proc.stdout.split("maxrss")[-1])
    return kib * 1024, (out / "trajectory.npz").stat().st_size


@pytest.mark.slow
def test_the_estimate_is_the_measured_peak(tmp_path):
    """Two runs 200,000 samples apart: their peaks differ by the estimate's bytes a sample
    (within 10%: 14 MB of 138), the estimate is not below either peak, and the output is
    within its bound."""
    # a first compile of the engine (fresh clone) peaks above a short run: have it cached first
    _peak(tmp_path, 0.01)
    small, large = 50.0, 250.0
    (peak_s, _), (peak_l, size_l) = _peak(tmp_path, small), _peak(tmp_path, large)
    sc = load_scenario("paper/both", {"duration": large, "sensor.dropout": 0.1})
    est_l = estimate_run(sc)
    est_s = estimate_run(sc, samples=small / sc.dt + 1)
    per_sample = (peak_l - peak_s) / (est_l.samples - est_s.samples)
    assert per_sample == pytest.approx(est_l.floats * 8, rel=0.1)
    assert est_l.memory_bytes >= peak_l and est_s.memory_bytes >= peak_s
    assert est_l.memory_bytes < 1.25 * peak_l
    assert size_l <= est_l.output_bytes


def test_an_excitation_window_beyond_the_run_costs_no_more_than_the_run():
    """The window's ring is capped at the run's samples, where it never wraps: the same result
    (uncapped, a window of 1e9 s would be a ring of 1e12 samples)."""
    from teleobs.simulation.excitation import excitation

    columns = np.random.default_rng(0).normal(size=(50, 2, 2))
    np.testing.assert_array_equal(excitation(columns, 1e-3, 1e9),
                                  excitation(columns, 1e-3, 0.05))
    # a sum that overflowed has no smallest eigenvalue: nan, not numpy's LinAlgError
    assert np.isnan(excitation(columns * 1e200, 1e-3, 0.05)).all()
