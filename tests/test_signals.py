"""Ctrl-C and SIGTERM are honoured everywhere: inside the compiled loop, in sweeps with one or two
workers, while the worker pool starts, and after the parent is killed outright; exit 130 within
1 s, one line, no traceback, no process left behind."""

import _thread
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import teleobs
from teleobs.simulation import compiled, simulate

TRIES = 12  # per situation and signal
# the first ~0.2 s are the Python interpreter's own start-up (site packages, before any teleobs
# code runs), where a signal has its default effect; the tries start after it


def _moments(seed, lo, hi):
    """``TRIES`` moments in [lo, hi) s, one drawn at random in each of ``TRIES`` equal slices:
    no gap wider than two slices (a sixth of the window), which 20 uniform draws leave on
    average; so 12 tries cover the window as well."""
    edges = np.linspace(lo, hi, TRIES + 1)
    return np.random.default_rng(seed).uniform(edges[:-1], edges[1:])


def _start(args, cwd, **kw):
    # a session of its own: every process it starts carries its PID as the session id
    return subprocess.Popen([sys.executable, "-m", "teleobs", *args], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, **kw)


def _session(sid):
    """PIDs of the live processes of session ``sid`` (zombies excluded)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[3]) == sid and fields[0] != "Z":
            pids.append(int(d.name))
    return pids


def _alive(pid):
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _leftovers(sid, wait=2.0):
    end = time.monotonic() + wait
    while _session(sid) and time.monotonic() < end:
        time.sleep(0.05)
    return _session(sid)


def _interrupt(args, cwd, delay, signum, **kw):
    """Start ``teleobs args``, send ``signum`` after ``delay`` s; ``(returncode, seconds from the
    signal to the exit, stderr, leftover PIDs)``, or None if it finished first."""
    return _signal_after(_start(args, cwd, **kw), delay, signum)


def _signal_after(proc, delay, signum):
    """`_interrupt` of the started ``proc``."""
    time.sleep(delay)
    if proc.poll() is not None:
        proc.communicate()
        return None
    sent = time.monotonic()
    proc.send_signal(signum)
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        pass  # reported below, with what it printed
    took = time.monotonic() - sent
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    _, err = proc.communicate()
    left = _leftovers(proc.pid)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    return proc.returncode, took, err, left


def _check_try(what, res, cwd):
    """A try exited with 130, one line, no process left and nothing written; its seconds."""
    rc, took, err, left = res
    assert rc == 130, f"{what}: exit {rc}, stderr {err!r}"
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, (what, err)
    assert left == [], f"{what}: processes left behind {left}"
    # nothing but an interrupted sweep's DIR.partial
    assert {p.name for p in cwd.iterdir()} <= {"out.partial"}, (what, list(cwd.iterdir()))
    return took


def _check_tries(args, tmp_path, delays, tag):
    """Every try exits as `_check_try` says, within 1 s of the signal (20-60 ms on an idle
    machine). One that took longer is tried once more at the same moment: a machine that
    stalled (a shared VM under two test workers) passes the second time, a slow path of
    teleobs does not; at most two such second tries."""
    tried, slowest, again = 0, 0.0, []
    for i, delay in enumerate(delays):
        for signum in (signal.SIGTERM, signal.SIGINT):
            cwd = tmp_path / f"{tag}-{i}-{int(signum)}"
            cwd.mkdir()
            res = _interrupt(args, cwd, delay, signum)
            if res is None:
                continue
            tried += 1
            what = f"{signum!r} after {delay:.2f} s"
            took = _check_try(what, res, cwd)
            if took >= 1.0:
                retry = tmp_path / f"{tag}-{i}-{int(signum)}-again"
                retry.mkdir()
                second = _interrupt(args, retry, delay, signum)
                again.append(f"{what}: {took:.2f} s, then "
                             + ("finished first" if second is None else f"{second[1]:.2f} s"))
                assert second is not None, again[-1]
                took = _check_try(what + " (again)", second, retry)
            slowest = max(slowest, took)
            assert took < 1.0, f"{what}: took {took:.2f} s to exit ({'; '.join(again)})"
    assert tried >= TRIES * 2 * 0.9  # the delays are chosen to land before the end
    assert len(again) <= 2, f"{len(again)} slow exits: {'; '.join(again)}"
    print(f"{tag}: {tried} tries, slowest exit {slowest:.3f} s after the signal"
          + (f"; tried again: {'; '.join(again)}" if again else ""))


@pytest.fixture(scope="module")
def warm():
    # the compiled engine in the cache, so that a try does not wait for a compile
    simulate(teleobs.load_scenario("paper/nominal", {"duration": 0.01}))


@pytest.mark.slow
def test_signals_inside_a_long_compiled_run(tmp_path, warm):
    delays = _moments(1, 0.4, 3.0)
    _check_tries(["run", "paper/nominal", "--set", "duration=2000", "--out", "out"], tmp_path,
                 delays, "run")


@pytest.mark.slow
@pytest.mark.parametrize("jobs", ["1", "2"])
def test_signals_during_a_sweep(tmp_path, warm, jobs):
    delays = _moments(2, 0.4, 3.0)
    _check_tries(["sweep", "paper/nominal", "--seeds", "8", "--set", "duration=200", "--jobs",
                  jobs, "--out", "out"], tmp_path, delays, f"sweep{jobs}")


@pytest.mark.slow
def test_signals_while_the_pool_starts(tmp_path, warm):
    # the pool starts after the imports, the validation and a short warm-up run (~1 s)
    delays = _moments(3, 0.5, 1.6)
    _check_tries(["sweep", "paper/nominal", "--seeds", "4", "--set", "duration=200", "--jobs",
                  "2", "--out", "out"], tmp_path, delays, "pool")


@pytest.mark.slow
def test_signals_during_a_local_cluster_sweep(tmp_path, warm):
    """Into the LocalCluster's start-up and, once its workers' line is out, into its runs:
    exit 130 within 1 s, the interruption's line (after the workers' line), no Dask
    traceback or leaked-semaphore warning, no process and no Dask scratch left (TMPDIR is
    the try's own). Dask once printed 57-107 lines and took up to 10 s."""
    pytest.importorskip("distributed")
    args = ["-m", "teleobs", "sweep", "paper/nominal", "--seeds", "8", "--set", "duration=200",
            "--cluster", "local", "--jobs", "2", "--out", "out"]
    rng = np.random.default_rng(4)
    tries = [(False, rng.uniform(0.5, 4.0), signal.SIGTERM), (False, rng.uniform(0.5, 4.0),
             signal.SIGINT), (True, rng.uniform(0.0, 2.0), signal.SIGTERM),
             (True, rng.uniform(0.0, 2.0), signal.SIGINT)]
    for i, (running, delay, signum) in enumerate(tries):
        cwd, tmp = tmp_path / f"try-{i}", tmp_path / f"tmp-{i}"
        cwd.mkdir()
        tmp.mkdir()
        proc = subprocess.Popen([sys.executable, *args], cwd=cwd, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, start_new_session=True,
                                env={**os.environ, "TMPDIR": str(tmp)})
        first = proc.stderr.readline() if running else ""  # the workers' line: they run
        what = f"{signum!r} {delay:.2f} s after {'the workers' if running else 'the start'}"
        res = _signal_after(proc, delay, signum)
        assert res is not None, f"{what}: the sweep finished first"
        rc, took, err, left = res
        lines = (first + err).strip().splitlines()
        assert rc == 130 and "Traceback" not in err and "leaked" not in err, (what, err)
        assert lines and "interrupted" in lines[-1] and len(lines) <= 2, (what, lines)
        assert all(x.startswith("teleobs: dask local: ") for x in lines[:-1]), (what, lines)
        assert left == [], f"{what}: processes left behind {left}"
        assert {p.name for p in cwd.iterdir()} <= {"out.partial"}, (what, list(cwd.iterdir()))
        assert list(tmp.iterdir()) == [], (what, list(tmp.rglob("*")))
        assert took < 1.0, f"{what}: took {took:.2f} s to exit"


SLOW_TASKS = """
import os, sys, time
from teleobs import _signals
from teleobs.batch import jobs
from teleobs.report import reproduce

def slow(task):
    time.sleep(60)  # a figure, a chunk of a study's runs: far longer than the exit may take
    return "figure"

reproduce._render = slow
_signals.install()
print("started", file=sys.stderr, flush=True)
try:
    {call}
except KeyboardInterrupt:
    print("teleobs: interrupted; nothing was written", file=sys.stderr, flush=True)
    os._exit(130)  # as `python -m teleobs` leaves: no interpreter teardown to time
"""


@pytest.mark.slow
@pytest.mark.parametrize("call", ["jobs.fork_map(slow, [0] * 4, 2, print)",  # compare, studies
                                  "reproduce._draw_all([(None, 'x', ())] * 4, {}, 2, True)"])
def test_a_signal_does_not_wait_for_the_tasks_of_a_pool(tmp_path, call):
    """`reproduce` and `compare` once took 3-11 s to exit: their pools waited for the tasks
    running (a figure, a chunk of runs). Now the workers are terminated."""
    for signum in (signal.SIGTERM, signal.SIGINT):
        proc = subprocess.Popen([sys.executable, "-c", SLOW_TASKS.format(call=call)],
                                cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, start_new_session=True)
        assert proc.stderr.readline() == "started\n"
        rc, took, err, left = _signal_after(proc, 0.5, signum)  # the tasks are running
        assert rc == 130 and err.strip() == "teleobs: interrupted; nothing was written", err
        assert left == [] and took < 1.0, (signum, took, left)


POOL_START = """
import os, signal, sys
import multiprocessing.process as mp
from teleobs.__main__ import main

real = mp.BaseProcess.start
def start(self):
    real(self)
    print("worker", self.pid, file=sys.stderr, flush=True)
    if self.name.endswith("-1"):  # the pool's first worker has started, the second has not
        os.kill(os.getpid(), signal.{sig})
mp.BaseProcess.start = start
sys.argv = ["teleobs", "sweep", "paper/nominal", "--seeds", "4", "--set", "duration=100",
            "--jobs", "2", "--out", "out"]
sys.exit(main())
"""


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_a_signal_inside_pool_start_up_stops_every_worker(tmp_path, warm, sig):
    proc = subprocess.run([sys.executable, "-c", POOL_START.format(sig=sig)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120, start_new_session=True)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 130, proc.stderr
    # the pool is started whole (the signal waits), then stopped: no worker is left running
    workers = [int(line.split()[1]) for line in lines if line.startswith("worker ")]
    assert len(workers) == 2 and len(lines) == 3 and "interrupted" in lines[-1], lines
    for pid in workers:
        assert not _alive(pid), f"worker {pid} left running"
    assert {p.name for p in tmp_path.iterdir()} <= {"out.partial"}


def test_more_jobs_than_cores_is_refused(tmp_path, capsys):
    from teleobs.batch.jobs import available_cores
    from teleobs.cli import main

    code = main(["sweep", "paper/nominal", "--seeds", "2", "--jobs",
                 str(available_cores() + 1), "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--jobs" in err[0] and "cores" in err[0]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_workers_end_with_a_killed_parent(tmp_path, warm):
    proc = _start(["sweep", "paper/nominal", "--seeds", "6", "--set", "duration=200", "--jobs",
                   "2", "--out", "out"], tmp_path)
    end = time.monotonic() + 60
    while len(_session(proc.pid)) < 3 and time.monotonic() < end:  # parent and two workers
        time.sleep(0.05)
    time.sleep(0.5)
    assert len(_session(proc.pid)) == 3
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    left = _leftovers(proc.pid, wait=3.0)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    _, err = proc.communicate()
    assert left == [] and "Traceback" not in err and "BrokenPipe" not in err


def test_an_interruption_stops_the_compiled_loop_thread(warm):
    sc = teleobs.load_scenario("paper/nominal", {"duration": 3000.0})
    # interrupt_main does nothing unless Python handles SIGINT: make sure it does here (once
    # in a whole-suite run it found SIGINT not handled by Python; the handler is in the message)
    before = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        threading.Timer(0.5, _thread.interrupt_main).start()
        start = time.monotonic()
        with pytest.raises(KeyboardInterrupt):
            simulate(sc)
    finally:
        signal.signal(signal.SIGINT, before)
    assert time.monotonic() - start < 5.0, before  # a whole run takes minutes
    time.sleep(0.2)
    assert not [t for t in threading.enumerate() if t.name == "teleobs-fast"]


class _Loses:
    """An object whose finaliser is interrupted: the interruption is printed and lost there."""

    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)  # the handler runs here, inside __del__


@pytest.mark.parametrize("engine, duration", [("fast", 3000.0), ("reference", 300.0)])
def test_an_interruption_lost_in_a_finaliser_is_raised_again(warm, capfd, engine, duration):
    # the CI once saw a sweep run on for 30 s after its signal: an interruption raised where
    # Python only prints it (a __del__) is raised again by the run's next look at the flag
    from teleobs import _signals

    sc = teleobs.load_scenario("paper/nominal", {"duration": duration})
    restore = _signals.install()
    try:
        _Loses()  # its __del__ runs at once
        start = time.monotonic()
        with pytest.raises(KeyboardInterrupt):
            simulate(sc, engine=engine)
        took = time.monotonic() - start
    finally:
        restore()
    assert took < 5.0  # the whole run takes minutes
    err = capfd.readouterr().err
    assert "Exception ignored" not in err and "KeyboardInterrupt" not in err, err
    assert not _signals._state["raised"]  # restore() forgets it for the next command


def test_a_bug_in_the_compiled_engine_is_not_answered_by_the_readable_one(monkeypatch, warm):
    def broken(*args):
        raise IndexError("a bug")

    monkeypatch.setattr(compiled, "run", broken)
    sc = teleobs.load_scenario("paper/nominal", {"duration": 0.1})
    with pytest.raises(IndexError, match="a bug"):
        simulate(sc, engine="fast")
    assert simulate(sc, engine="reference").status != "diverged"  # the reference is untouched


def test_numerical_trouble_in_the_compiled_loop_is_a_divergence(monkeypatch, warm):
    real = compiled.run

    def blows_up(rec, ctrl, *args):
        k, *_ = real(rec, ctrl, *args)  # a real run fills the record; then sample 37 fails
        ctrl[1] = 37
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(compiled, "run", blows_up)
    sc = teleobs.load_scenario("paper/nominal", {"duration": 0.1})
    traj = simulate(sc, engine="fast")
    assert traj.status == "diverged" and traj.t_diverged == pytest.approx(0.037)
    assert traj.reason == "ZeroDivisionError: division by zero"
    assert traj.t.shape == (37,) and traj.f_e_hat.shape == (37, 2)
    ref = simulate(sc, engine="reference")
    np.testing.assert_allclose(traj.f_e_hat, ref.f_e_hat[:37], rtol=0, atol=1e-9)


def test_the_quantiser_of_both_engines_agrees_on_a_tiny_step(warm):
    # math.floor in the compiled loop overflowed int64: diverged there, ok in the reference
    sc = teleobs.load_scenario("paper/nominal", {"duration": 0.5, "sensor.resolution": 1e-20})
    a, b = simulate(sc, engine="fast"), simulate(sc, engine="reference")
    assert a.status == b.status and a.t.shape == b.t.shape
    np.testing.assert_allclose(a.y_s, b.y_s, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.f_e_hat, b.f_e_hat, rtol=0, atol=1e-8)
    # and both right: a step of 1e-20 rad leaves a noise-free sample as it is (both engines
    # call one quantiser, so their agreement alone cannot see it go wrong)
    for run in (a, b):
        assert run.status != "diverged"
        np.testing.assert_allclose(run.y_s, run.q_s, rtol=1e-12, atol=1e-20)
        np.testing.assert_allclose(run.y_m, run.q_m, rtol=1e-12, atol=1e-20)


def test_an_interruption_python_wraps_at_import_still_exits_130():
    """A signal that lands while a dataclass is made at import reaches `__main__` as the
    RuntimeError Python wraps it in ("Error calling __set_name__"): still exit 130, one line."""
    code = (
        "import sys, types\n"
        "class Cli(types.ModuleType):\n"
        "    def __getattr__(self, name):\n"
        "        try:\n"
        "            raise KeyboardInterrupt\n"
        "        except KeyboardInterrupt as k:\n"
        "            raise RuntimeError('Error calling __set_name__') from k\n"
        "sys.modules['teleobs.cli'] = Cli('teleobs.cli')\n"
        "from teleobs.__main__ import main\n"
        "sys.exit(main())\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip() == "teleobs: interrupted; nothing was written"
    # any other error is still an error
    other = code.replace("raise KeyboardInterrupt", "raise ValueError")
    proc = subprocess.run([sys.executable, "-c", other], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 1 and "ValueError" in proc.stderr
