"""Progress while runs go on: `simulate` reports the simulated time on both engines (changing
nothing of the run), `run_all` ticks its bar with the share of the simulated time done while
it waits (one job and two), and ``teleobs run`` shows a line on a terminal only.

Nothing here asserts wall-clock speed: the tick intervals are made small, so that even a fast
run ticks, and a slow machine only ticks more."""

import io
import re
import sys

import numpy as np
import pytest

from teleobs import _progress as progress_module
from teleobs.batch.jobs import ProgressBar, RunProgress, RunSpec, available_cores, run_all
from teleobs.cli import main
from teleobs.scenarios import load_scenario
from teleobs.simulation import engines, simulate


class FakeTTY(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self):
        return True


class RecordingBar(ProgressBar):
    """A bar on a fake terminal that keeps every tick."""

    def __init__(self):
        super().__init__("test", FakeTTY())
        self.ticks = []

    def tick(self, done, total, fraction, workers, what=""):
        self.ticks.append((done, total, fraction, workers))
        super().tick(done, total, fraction, workers, what)


@pytest.fixture
def fast_ticks(monkeypatch):
    monkeypatch.setattr(engines, "PROGRESS_EVERY", 0.01)


# -- simulate --------------------------------------------------------------------------------

# long enough that each engine's run spans many ticks of 0.01 s on any machine
CASES = {"fast": 40.0, "reference": 1.0}


@pytest.mark.parametrize("engine", list(CASES))
def test_simulate_reports_increasing_times_and_changes_nothing(engine, fast_ticks):
    sc = load_scenario("paper/both", {"duration": CASES[engine]})
    seen = []
    with_cb = simulate(sc, engine=engine, progress=seen.append)
    without = simulate(sc, engine=engine)
    assert with_cb.engine == without.engine == engine
    for name, values in without.signals.items():
        assert np.array_equal(with_cb.signals[name], values, equal_nan=True), name
    assert with_cb.status == without.status
    last = float(without.signals["t"][-1])
    assert seen, "the callback was never called"
    assert all(b >= a for a, b in zip(seen, seen[1:], strict=False)), "went back in time"
    assert seen[-1] == last
    # ticks while the run went on, not only the final one
    assert any(0.0 < t < last for t in seen), seen


# -- run_all ---------------------------------------------------------------------------------


def _check_ticks(bar, total):
    ticks = bar.ticks
    fractions = [f for _, _, f, _ in ticks]
    assert all(b >= a for a, b in zip(fractions, fractions[1:], strict=False)), fractions
    # a redraw while no run had finished yet, part of the way through
    assert any(done == 0 and 0.0 < f < 1.0 for done, _, f, _ in ticks), ticks
    assert ticks[-1][:3] == (total, total, 1.0)
    out = bar.stream.getvalue()
    assert "% simulated" in out and "worker" in out and out.endswith("\n")


@pytest.mark.parametrize("jobs", [1, 2])
def test_run_all_ticks_the_bar_while_runs_go_on(jobs, fast_ticks):
    if jobs > available_cores():
        pytest.skip("needs two cores")
    # the reference engine (a URDF robot): no compile, seconds of wall time
    specs = [RunSpec("panda/payload", "eaob", seed, (("duration", 1.0),))
             for seed in range(jobs)]
    bar = RecordingBar()
    results = run_all(specs, jobs=jobs, progress=bar, tick=0.01)
    assert sorted(results) == sorted(s.key for s in specs)
    _check_ticks(bar, len(specs))
    assert {w for *_, w in bar.ticks} == {jobs}


def test_a_plain_progress_callable_still_sees_runs_done(fast_ticks):
    specs = [RunSpec("paper/nominal", "eaob", seed, (("duration", 0.02),), engine="reference")
             for seed in range(2)]
    calls = []
    run_all(specs, jobs=1, progress=lambda done, total, what: calls.append((done, total, what)))
    assert [c[:2] for c in calls] == [(1, 2), (2, 2)]
    assert {c[2] for c in calls} == {s.key for s in specs}


def test_the_bar_filled_by_count_is_unchanged():
    bar = ProgressBar("figures", FakeTTY())
    bar(1, 2, "one")
    bar(2, 2, "two")
    out = bar.stream.getvalue()
    assert "% simulated" not in out and "worker" not in out
    assert "[###############...............] 1/2" in out and out.endswith("\n")
    quiet = ProgressBar("figures", io.StringIO())
    quiet.tick(0, 1, 0.5, 2)
    quiet(1, 1, "x")
    assert quiet.stream.getvalue() == ""


# -- teleobs run -----------------------------------------------------------------------------

RUN = ["run", "paper/nominal", "--engine", "reference", "--set", "duration=1.0"]


def test_run_shows_a_ticking_line_on_a_terminal(tmp_path, monkeypatch, fast_ticks):
    monkeypatch.setattr(progress_module, "RUN_LINE_AFTER", 0.0)
    tty = FakeTTY()
    monkeypatch.setattr(sys, "stderr", tty)
    monkeypatch.setattr(sys, "stdout", tty)  # one stream: the order of the two is kept
    assert main([*RUN, "--out", str(tmp_path / "r")]) == 0
    out = tty.getvalue()
    lines = out.count("\rteleobs: simulated ")
    assert lines >= 2, out  # redrawn while the run went on
    assert "teleobs: simulated 1.00 of 1 s (100%)" in out
    # cleared (blanked over its widest) before the summary
    summary = out.index("paper/nominal with eaob")
    cleared = re.search(r"\r( +)\r$", out[:summary])
    assert cleared, repr(out[:summary][-120:])
    drawn = [part for part in out[:summary].split("\r") if part.startswith("teleobs: sim")]
    assert len(cleared.group(1)) >= max(len(d) for d in drawn)


def test_a_short_run_shows_no_line(tmp_path, monkeypatch, fast_ticks):
    tty = FakeTTY()
    monkeypatch.setattr(sys, "stderr", tty)
    # "short" whatever this machine's load: the line would appear after an hour
    monkeypatch.setattr(progress_module, "RUN_LINE_AFTER", 3600.0)
    assert main([*RUN, "--out", str(tmp_path / "r")]) == 0
    assert tty.getvalue() == "teleobs: engine reference\n"


def test_run_shows_no_line_when_stderr_is_not_a_terminal(tmp_path, monkeypatch, capsys,
                                                         fast_ticks):
    monkeypatch.setattr(progress_module, "RUN_LINE_AFTER", 0.0)
    assert main([*RUN, "--out", str(tmp_path / "r")]) == 0
    assert capsys.readouterr().err == "teleobs: engine reference\n"


def test_run_progress_line_is_cleared():
    line = RunProgress(10.0, FakeTTY(), after=0.0)
    line(2.5)
    line(5.0)
    line.finish()
    out = line.stream.getvalue()
    assert "simulated 5.00 of 10 s (50%)" in out
    width = len(out.split("\r")[2])
    assert out.endswith("\r" + " " * width + "\r")
    silent = RunProgress(10.0, FakeTTY(), after=3600.0)
    silent(5.0)
    silent.finish()
    assert silent.stream.getvalue() == ""
