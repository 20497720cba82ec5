"""`--cluster`: sweeps and reproduce on Dask give the tables of the process pool, bit for bit;
a killed worker's runs are re-run elsewhere; an interrupted cluster sweep resumes; a run that
fails on every try is recorded with its error; a missing Dask is one line naming the extra."""

import http.server
import json
import os
import shutil
import signal
import socket
import socketserver
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import teleobs
from teleobs.batch import cluster as cl
from teleobs.batch import jobs
from teleobs.batch.jobs import RunsFailed, RunSpec, run_all
from teleobs.cli import main
from teleobs.simulation import simulate

TABLES = ("runs.csv", "summary.csv", "summary.md")
# the slow tests share a module-scoped sweep: one worker takes the module
pytestmark = pytest.mark.xdist_group("cluster")
# a 3 × 2 grid × 5 seeds of the noisy preset (the seeds matter)
GRID = ["paper/both", "--seeds", "5", "--set", "environment.stiffness=500",
        "--set", "environment.stiffness=1000", "--set", "environment.stiffness=2000",
        "--set", "observer=eaob", "--set", "observer=nicosia"]


@pytest.fixture(scope="module")
def warm():
    # the compiled engine in the cache: workers load it rather than compile it
    simulate(teleobs.load_scenario("paper/nominal", {"duration": 0.01}))


def _teleobs(args, cwd, **kw):
    return subprocess.run([sys.executable, "-m", "teleobs", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600, **kw)


def _tables(d):
    return {name: (Path(d) / name).read_bytes() for name in TABLES}


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _sweep_until(args, cwd, out, kept, **kw):
    """Start ``teleobs sweep args --out out`` and return once ``out.partial`` keeps ``kept``
    runs: the process and the runs directory."""
    proc = subprocess.Popen([sys.executable, "-m", "teleobs", "sweep", *args, "--out", out],
                            cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            **kw)
    runs = cwd / f"{out}.partial" / "runs"
    end = time.monotonic() + 300
    while time.monotonic() < end and (not runs.is_dir() or len(list(runs.glob("*.json")))
                                      < kept):
        time.sleep(0.05)
    return proc, runs


# -- fast checks ----------------------------------------------------------------------------


@pytest.mark.parametrize("text", ["local", "tcp://127.0.0.1:8786", "tcp://node-3.lab:8786",
                                  "tcp://[::1]:8786", "tcp://h:65535"])
def test_an_address_is_local_or_a_schedulers(text):
    assert cl.check_address(text) == text


@pytest.mark.parametrize("text", ["", "Local", "127.0.0.1:8786", "tcp://host", "tcp://:8786",
                                  "http://host:8786", "tcp://host:87x6", "tcp://a b:1",
                                  "tcp://host:0", "tcp://host:99999", "tls://host:8786"])
def test_a_malformed_address_is_one_line_naming_the_flag(tmp_path, capsys, text):
    code = main(["sweep", "paper/nominal", "--seeds", "1", "--cluster", text,
                 "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--cluster" in err[0], err
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(cl.ClusterError, match="--cluster"):
        cl.check_address(text)


def test_without_dask_a_cluster_is_one_line_naming_the_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    for command in (["sweep", "paper/nominal", "--seeds", "1"], ["reproduce"]):
        code = main([*command, "--cluster", "local", "--out", str(tmp_path / "s")])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1, err
        assert '.[cluster]' in err[0] and "Dask" in err[0], err
        assert list(tmp_path.iterdir()) == []  # no output, no DIR.partial


def test_jobs_do_not_apply_to_a_running_scheduler(tmp_path, capsys):
    code = main(["sweep", "paper/nominal", "--seeds", "1", "--jobs", "1",
                 "--cluster", "tcp://127.0.0.1:8786", "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--jobs" in err[0] and "--cluster" in err[0], err
    assert list(tmp_path.iterdir()) == []


def test_task_keys_name_the_task_and_are_stable():
    a = cl.task_key("run", "paper/both eaob seed=3 environment.stiffness=500")
    assert a == cl.task_key("run", "paper/both eaob seed=3 environment.stiffness=500")
    assert a != cl.task_key("run", "paper/both eaob seed=4 environment.stiffness=500")
    assert a.startswith("teleobs-run-")


# -- something that is not a scheduler -------------------------------------------------------


@pytest.fixture
def short_waits(monkeypatch):
    """The cluster's waits cut to fractions of a second (the tests' servers answer at once)."""
    pytest.importorskip("distributed")
    monkeypatch.setattr(cl, "CONNECT_TIMEOUT", 0.5)
    monkeypatch.setattr(cl, "WORKER_TIMEOUT", 1.0)


def _sweep_on(address, tmp_path, capsys):
    """``teleobs sweep`` at ``address``: its exit code and stderr lines; nothing may be left."""
    out = tmp_path / "out"
    out.mkdir()
    code = main(["sweep", "paper/nominal", "--seeds", "1", "--set", "duration=0.2",
                 "--engine", "reference", "--cluster", address, "--out", str(out / "s")])
    assert list(out.iterdir()) == []  # no output, no DIR.partial
    return code, capsys.readouterr().err.strip().splitlines()


class _Garbage(socketserver.BaseRequestHandler):
    """Writes ``reply`` to every connection, then holds it open for a while."""

    reply = b""

    def handle(self):
        self.request.sendall(self.reply)
        time.sleep(0.8)


NOT_DASK = "its first message is not Dask's handshake"


@pytest.mark.parametrize("reply, why", [
    (np.random.default_rng(0).bytes(64), NOT_DASK),  # read by Dask as a length of exabytes
    (struct.pack("Q", 16) + np.random.default_rng(1).bytes(16), NOT_DASK),  # frames of junk
    (b"", "no Dask handshake within 0.5 s"),  # a server that says nothing
], ids=["huge-length", "junk-frames", "silent"])
def test_garbage_on_the_port_is_not_a_scheduler(tmp_path, capsys, short_waits, reply, why):
    handler = type("Handler", (_Garbage,), {"reply": reply})
    with socketserver.ThreadingTCPServer(("127.0.0.1", 0), handler) as server:
        threading.Thread(target=server.serve_forever, daemon=True).start()
        address = f"tcp://127.0.0.1:{server.server_address[1]}"
        code, err = _sweep_on(address, tmp_path, capsys)
        server.shutdown()
    assert code == 2 and len(err) == 1, err
    assert err[0] == f"teleobs: error: --cluster = {address!r}: not a Dask scheduler ({why})"


def test_an_http_server_is_not_a_scheduler(tmp_path, capsys, short_waits):
    with http.server.ThreadingHTTPServer(("127.0.0.1", 0),
                                         http.server.BaseHTTPRequestHandler) as server:
        threading.Thread(target=server.serve_forever, daemon=True).start()
        address = f"tcp://127.0.0.1:{server.server_address[1]}"
        code, err = _sweep_on(address, tmp_path, capsys)
        server.shutdown()
    assert code == 2 and len(err) == 1, err
    assert "not a Dask scheduler (no Dask handshake within 0.5 s)" in err[0], err


def test_a_closed_port_cannot_be_connected_to(tmp_path, capsys, short_waits):
    address = f"tcp://127.0.0.1:{_free_port()}"
    code, err = _sweep_on(address, tmp_path, capsys)
    assert code == 2 and len(err) == 1 and "cannot connect (ConnectionRefusedError" in err[0]


def test_a_workers_port_is_not_a_scheduler(tmp_path, capsys, short_waits):
    scheduler = Scheduler(tmp_path, workers=1)
    try:
        import distributed

        with distributed.Client(scheduler.address, timeout="30s", set_as_default=False) as c:
            (worker,) = c.scheduler_info()["workers"]
        code, err = _sweep_on(worker, tmp_path, capsys)
    finally:
        scheduler.close()
    assert code == 2 and err == [f"teleobs: error: --cluster = {worker!r}: not a Dask "
                                 "scheduler (a Dask Worker; give the scheduler's address)"], err


def test_a_scheduler_without_workers_is_waited_for_then_one_line(tmp_path, capsys,
                                                                 short_waits):
    scheduler = Scheduler(tmp_path, workers=0)
    try:
        code, err = _sweep_on(scheduler.address, tmp_path, capsys)
    finally:
        scheduler.close()
    assert code == 2, err
    assert err == [f"teleobs: dask {scheduler.address}: no worker yet; waiting up to 1 s for one",
                   f"teleobs: error: --cluster = {scheduler.address!r}: no worker joined "
                   "within 1 s"]


# -- failures: recorded, never dropped --------------------------------------------------------


def _failing_execute(real, bad_seed, tries):
    def execute(spec, progress=None):
        if spec.seed == bad_seed:
            tries.append(spec.seed)
            raise ValueError(f"boom in seed {spec.seed}\nsecond line")
        return real(spec, progress)
    return execute


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_a_failing_run_in_the_pool_is_recorded_and_the_others_finish(warm, monkeypatch,
                                                                     n_jobs):
    tries = []
    monkeypatch.setattr(jobs, "execute", _failing_execute(jobs.execute, 1, tries))
    specs = [RunSpec("paper/nominal", "eaob", s, (("duration", 0.2),)) for s in range(3)]
    seen = []
    with pytest.raises(RunsFailed) as info:
        run_all(specs, n_jobs, on_result=lambda r: seen.append(r.spec.seed))
    exc = info.value
    assert list(exc.failures) == [specs[1].key]
    assert exc.failures[specs[1].key] == "ValueError: boom in seed 1 second line"
    assert sorted(exc.results) == sorted([specs[0].key, specs[2].key]) and sorted(seen) == [0, 2]
    assert "1 of 3 runs failed" in str(exc) and "\n" not in str(exc)


@pytest.fixture
def in_process():
    """A Dask cluster whose one worker is a thread of this process (it sees monkeypatches)."""
    distributed = pytest.importorskip("distributed")
    client = distributed.Client(processes=False, n_workers=1, threads_per_worker=1,
                                dashboard_address=":0", set_as_default=False)
    yield cl.Cluster("local", client)
    client.close()


def _failing_run(real, bad_seed, tries):
    # Dask pickles the task's function even for a worker in this process: the tries are
    # counted in a file
    def run(task):
        if task[0].seed == bad_seed:
            with open(tries, "a") as fh:
                fh.write(f"{task[0].seed}\n")
            raise ValueError(f"boom in seed {task[0].seed}\nsecond line")
        return real(task)
    return run


def test_a_run_failing_on_every_try_on_a_cluster_is_recorded_with_its_error(warm,
                                                                           monkeypatch,
                                                                           in_process,
                                                                           tmp_path):
    tries = tmp_path / "tries"
    monkeypatch.setattr(jobs, "run_resolved", _failing_run(jobs.run_resolved, 1, tries))
    cluster = in_process
    specs = [RunSpec("paper/nominal", "eaob", s, (("duration", 0.2),)) for s in range(3)]

    class Bar:
        ticks = []

        def tick(self, done, total, fraction, workers, what=""):
            self.ticks.append((done, total, fraction, workers))

    bar = Bar()
    with pytest.raises(RunsFailed) as info:
        run_all(specs, progress=bar, cluster=cluster, tick=0.05)
    exc = info.value
    assert list(exc.failures) == [specs[1].key] and "boom in seed 1" in exc.failures[specs[1].key]
    assert tries.read_text().split() == ["1"] * (1 + cl.RETRIES)  # tried, retried, recorded
    assert sorted(exc.results) == sorted([specs[0].key, specs[2].key])
    # fed by the futures: every run counted once, the worker count shown, the bar full
    done = [t[0] for t in bar.ticks]
    assert done == sorted(done) and set(done) >= {1, 2, 3}
    assert bar.ticks[-1][:2] == (3, 3) and bar.ticks[-1][2] == 1.0 and bar.ticks[-1][3] == 1


def test_a_failed_study_task_cancels_the_rest_and_leaves_nothing_behind(warm, in_process,
                                                                        capfd):
    def boom(x):
        if x == 1:
            raise RuntimeError("task one breaks")
        time.sleep(0.2)
        return x

    got = []
    with pytest.raises(RunsFailed, match="boom task 1.*task one breaks"):
        jobs.fork_map(boom, list(range(8)), None, got.append, cluster=in_process)
    assert got == [0]  # in order: task 0, then the failure
    time.sleep(0.5)
    assert not any(in_process.client.processing().values())  # the rest were cancelled
    import gc
    gc.collect()
    assert "Exception ignored" not in capfd.readouterr().err


def test_keys_differ_between_connections_and_tasks(in_process):
    other = cl.Cluster("local", in_process.client)
    label = "paper/both eaob seed=3"
    assert in_process.key("run", label) != other.key("run", label)  # never another's result
    assert in_process.key("run", label) == in_process.key("run", label)
    assert in_process.key("run", label) != in_process.key("run", label + "0")


class _Future:
    """A stand-in for a Dask future: its key, status and result."""

    def __init__(self, key, status, result=None):
        self.key, self.status, self._result = key, status, result

    def result(self):
        if self.status != "finished":
            raise RuntimeError(f"no result: {self.status}")
        return self._result

    def exception(self):
        if self.status == "cancelled":  # as Dask's: a cancelled future has no exception
            raise RuntimeError("cancelled")
        return ValueError("bad run")

    def release(self):
        pass


class _Client:
    """A stand-in client whose futures finish in ``order`` (one batch each), with the
    statuses of ``statuses``."""

    loop = None

    def __init__(self, statuses):
        self.statuses, self.cancelled = statuses, []

    def submit(self, call, fn, task, ident, key, retries):
        return _Future(key, self.statuses[task], result=fn(task))

    def cancel(self, futures):
        self.cancelled.extend(f.key for f in futures)


class _AsCompleted:
    def __init__(self, futures, loop=None):
        self.batches = [[f] for f in futures]

    def next_batch(self, block=False):
        # none left: the code under test waits for a future it has already been given
        if not self.batches:
            raise RuntimeError("as_completed has nothing more")
        return self.batches.pop(0)


@pytest.mark.parametrize("where", [0, 2])
def test_a_task_the_scheduler_cancelled_is_a_lost_cluster(monkeypatch, where):
    """A future the scheduler cancelled (it lost the tasks) ends the study as `ClusterLost`,
    not as that run's failure; the tasks before it were given, the rest are cancelled."""
    pytest.importorskip("distributed")  # `map` submits `_dask_worker.call`
    statuses = ["finished"] * 4
    statuses[where] = "cancelled"
    monkeypatch.setattr(cl, "distributed_module",
                        lambda: type("distributed", (), {"as_completed": _AsCompleted}))
    client = _Client(statuses)
    cluster = cl.Cluster("tcp://10.0.0.5:8786", client)
    got = []
    with pytest.raises(cl.ClusterLost, match=r"tcp://10.0.0.5:8786.*lost the scheduler or its "
                                             r"tasks \(cancelled\)"):
        with cluster.map(lambda i: i * 10, [0, 1, 2, 3], ["a", "b", "c", "d"]) as results:
            for item in results:
                got.append(item)
    assert got == [(i, i * 10, None) for i in range(where)]
    assert len(client.cancelled) == 4 - where  # what had not arrived is cancelled


def test_a_task_that_raised_on_a_cluster_is_its_runs_error(monkeypatch):
    """The stand-ins' control: a future in error is that task's one-line error, the others
    are given."""
    pytest.importorskip("distributed")
    monkeypatch.setattr(cl, "distributed_module",
                        lambda: type("distributed", (), {"as_completed": _AsCompleted}))
    cluster = cl.Cluster("local", _Client(["finished", "error", "finished"]))
    with cluster.map(lambda i: i + 1, [0, 1, 2], ["a", "b", "c"]) as results:
        assert list(results) == [(0, 1, None), (1, None, "ValueError: bad run"), (2, 3, None)]


def test_a_worker_with_another_environment_refuses_the_task():
    pytest.importorskip("distributed")
    from teleobs.batch import _dask_worker

    assert _dask_worker.call(abs, -2, cl.identity()) == 2
    theirs = {**cl.identity(), "teleobs sources": "0123456789abcdef"}
    with pytest.raises(cl.ClusterError, match="teleobs sources .* here, 0123456789abcdef there"):
        _dask_worker.call(abs, -2, theirs)


def test_runs_carry_their_scenario_and_engine(tmp_path, warm):
    # a worker reads nothing of its own: the scenario file is resolved here
    from teleobs.scenarios import dump_scenario

    path = tmp_path / "my.toml"
    path.write_text(dump_scenario(teleobs.load_scenario("paper/both", {"duration": 0.3})))
    specs = [RunSpec(str(path), "eaob", s) for s in range(2)]
    tasks = jobs.resolve(specs)
    path.unlink()
    for spec, task in zip(specs, tasks, strict=True):
        assert task[0] == spec and task[2] == "fast" and task[1]["seed"] == spec.seed
        assert jobs.run_resolved(task).metrics == jobs.execute(
            RunSpec("paper/both", "eaob", spec.seed, (("duration", 0.3),))).metrics


def test_a_sweep_with_a_failed_run_keeps_the_rest_and_resumes(tmp_path, warm, monkeypatch,
                                                               capsys):
    args = ["sweep", "paper/nominal", "--seeds", "3", "--set", "duration=0.5", "--jobs", "1"]
    assert main([*args, "--out", str(tmp_path / "clean")]) == 0
    real = jobs.execute
    monkeypatch.setattr(jobs, "execute", _failing_execute(real, 2, []))
    out = tmp_path / "s"
    capsys.readouterr()
    assert main([*args, "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "1 of 3 runs failed" in err[0] and "boom in seed 2" in err[0], err
    assert "--resume" in err[0] and "failed.csv" in err[0]
    assert not out.exists()  # no half-written result
    partial = tmp_path / "s.partial"
    assert len(list((partial / "runs").glob("*.json"))) == 2
    failed = (partial / "failed.csv").read_text().strip().splitlines()
    assert len(failed) == 2 and "seed=2" in failed[1] and "boom in seed 2" in failed[1]
    monkeypatch.setattr(jobs, "execute", real)
    assert main([*args, "--out", str(out), "--resume"]) == 0
    assert _tables(out) == _tables(tmp_path / "clean")
    assert not partial.exists()


# -- a real scheduler and workers on loopback -------------------------------------------------


class Scheduler:
    """``dask scheduler`` and ``dask worker`` processes on 127.0.0.1 (each its own PID)."""

    def __init__(self, tmp_path, workers):
        pytest.importorskip("distributed")
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.logs = tmp_path / "dask-logs"
        self.logs.mkdir()
        self.procs = [self._start("scheduler", "--host", "127.0.0.1", "--port",
                                  str(self.port), "--no-dashboard")]
        self.workers = [self._start("worker", self.address, "--nthreads", "1", "--no-nanny",
                                    "--no-dashboard", "--name", f"w{i}", tag=f"w{i}")
                        for i in range(workers)]
        self.procs += self.workers
        self._wait_for(workers)

    def _start(self, what, *args, tag=None):
        log = open(self.logs / f"{tag or what}.log", "w")  # noqa: SIM115 - closed in close()
        # in a directory of their own: a worker must not need the sweep's files
        return subprocess.Popen([sys.executable, "-m", "dask", what, *args], stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True,
                                cwd=self.logs)

    def _wait_for(self, n):
        import distributed

        with distributed.Client(self.address, timeout="30s", set_as_default=False) as c:
            if n:  # else: the scheduler answers
                c.wait_for_workers(n, timeout=60)

    def close(self):
        # SIGTERM, then SIGKILL after a shared 2 s: a worker whose scheduler goes first waits
        # 10 s for it to come back, which tells a test nothing
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        end = time.monotonic() + 2.0
        for p in self.procs:
            try:
                p.wait(timeout=max(end - time.monotonic(), 0.01))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


#: the sweep the scheduler tests interrupt: runs of about half a second
LONG = [*GRID, "--set", "duration=30"]


@pytest.fixture(scope="module")
def long_pool_tables(tmp_path_factory, warm):
    """`LONG` on the process pool: the tables a cluster sweep of it must give (two tests)."""
    d = tmp_path_factory.mktemp("long-pool")
    pool = _teleobs(["sweep", *LONG, "--jobs", "2", "--out", "pool"], d)
    assert pool.returncode == 0, pool.stderr
    return _tables(d / "pool")


@pytest.fixture
def scheduler(tmp_path, warm):
    s = Scheduler(tmp_path, workers=2)
    yield s
    s.close()


@pytest.mark.slow
def test_a_remote_scheduler_gives_the_tables_of_the_process_pool(tmp_path, scheduler):
    # the scenario a file here, which the workers (elsewhere) never see
    (tmp_path / "my.toml").write_text(_teleobs(["show", "paper/both"], tmp_path).stdout)
    args = ["my.toml", *GRID[1:], "--set", "duration=1"]
    pool = _teleobs(["sweep", *args, "--jobs", "2", "--out", "pool"], tmp_path)
    assert pool.returncode == 0, pool.stderr
    dask = _teleobs(["sweep", *args, "--cluster", scheduler.address, "--out", "dask"],
                    tmp_path)
    assert dask.returncode == 0, dask.stderr
    assert _tables(tmp_path / "dask") == _tables(tmp_path / "pool")
    rows = (tmp_path / "dask" / "runs.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 30
    meta = json.loads((tmp_path / "dask" / "sweep.json").read_text())
    assert meta["workers"] == f"dask {scheduler.address}"
    line = [x for x in dask.stderr.splitlines() if "dask tcp://" in x]
    assert len(line) == 1 and "2 workers" in line[0] and "compiled engine ready" in line[0]
    assert "dashboard" not in line[0]  # the scheduler serves none (--no-dashboard)


@pytest.mark.slow
def test_a_lost_scheduler_is_one_line_and_the_sweep_resumes_on_the_pool(tmp_path, scheduler,
                                                                       long_pool_tables):
    args = LONG
    proc, runs = _sweep_until([*args, "--cluster", scheduler.address], tmp_path, "dask",
                              4)
    os.kill(scheduler.procs[0].pid, signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    lines = err.strip().splitlines()
    assert proc.returncode == 1, err
    assert "Traceback" not in err and len(lines) == 2, lines  # the workers line, then this
    kept = len(list(runs.glob("*.json")))
    assert 4 <= kept < 30 and f"{kept} of 30 runs are kept" in lines[1], lines
    assert "lost" in lines[1] and "--resume" in lines[1]
    resumed = _teleobs(["sweep", *args, "--jobs", "2", "--out", "dask", "--resume"], tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert _tables(tmp_path / "dask") == long_pool_tables


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_has_its_runs_done_elsewhere(tmp_path, scheduler,
                                                              long_pool_tables):
    args = LONG
    proc, runs = _sweep_until([*args, "--cluster", scheduler.address], tmp_path, "dask",
                              6)
    assert len(list(runs.glob("*.json"))) < 30, "the sweep ended before the kill"
    victim = scheduler.workers[0]
    os.kill(victim.pid, signal.SIGKILL)  # mid-run: each worker is always running one
    out, err = proc.communicate(timeout=600)
    assert victim.wait(timeout=10) == -signal.SIGKILL
    assert proc.returncode == 0, err
    assert _tables(tmp_path / "dask") == long_pool_tables


@pytest.mark.slow
def test_an_interrupted_local_cluster_sweep_resumes_to_the_same_tables(tmp_path, warm):
    pytest.importorskip("distributed")
    args = [*GRID, "--set", "duration=20", "--jobs", "2"]
    clean = _teleobs(["sweep", *args, "--out", "clean"], tmp_path)
    assert clean.returncode == 0, clean.stderr
    proc, runs = _sweep_until([*args, "--cluster", "local"], tmp_path, "s",
                              4, start_new_session=True)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the workers get it too
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    kept = len(list(runs.glob("*.json")))
    assert 4 <= kept < 30, kept
    lines = err.strip().splitlines()
    assert "Traceback" not in err and len(lines) == 2, lines
    assert "dask local: 2 workers" in lines[0] and "dashboard http://127.0.0.1:" in lines[0]
    assert f"interrupted: {kept} of 30 runs kept" in lines[1] and "--resume" in lines[1]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clean", "s.partial"]
    resumed = _teleobs(["sweep", *args, "--cluster", "local", "--out", "s", "--resume"],
                       tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert f", {kept} kept from the interrupted sweep" in resumed.stdout
    assert _tables(tmp_path / "s") == _tables(tmp_path / "clean")
    assert not (tmp_path / "s.partial").exists()
    shutil.rmtree(tmp_path / "s")


@pytest.mark.slow
def test_a_killed_local_clusters_scratch_is_removed_by_the_next(tmp_path, warm, monkeypatch,
                                                                capsys):
    """Dask's scratch is a teleobs temporary in TMPDIR: after a SIGKILL (no clean-up) the next
    LocalCluster's `clean_stale` removes it, saying so."""
    pytest.importorskip("distributed")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "teleobs", "sweep", "paper/nominal",
                             "--seeds", "4", "--set", "duration=200", "--cluster", "local",
                             "--jobs", "1", "--out", "s"], cwd=tmp_path,
                            env={**os.environ, "TMPDIR": str(tmp)}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 120
    while not list(tmp.glob(".dask.teleobs-tmp-*/dask-scratch-space/worker-*")):
        assert proc.poll() is None and time.monotonic() < end, proc.communicate()
        time.sleep(0.05)
    proc.kill()
    proc.communicate()
    left = [p.name for p in tmp.iterdir()]
    assert len(left) == 1 and left[0].startswith(f".dask.teleobs-tmp-{proc.pid}-"), left
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    new = cl._scratch()
    assert [p.name for p in tmp.iterdir()] == [new.name]
    assert f"removed '{tmp / left[0]}', left by teleobs process {proc.pid}" in \
        capsys.readouterr().err
    shutil.rmtree(new)


def _without_wall_times(path):
    """A study's csv without its per-run wall-time column (the only number a backend
    changes)."""
    lines = Path(path).read_text().splitlines()
    head = lines[0].split(",")
    keep = [i for i, name in enumerate(head) if name != "seconds"]
    assert len(keep) == len(head) - ("seconds" in head)
    return [[row.split(",")[i] for i in keep] for row in lines]


@pytest.mark.slow
def test_the_studies_of_reproduce_give_the_pools_tables_on_a_local_cluster(tmp_path, warm):
    pytest.importorskip("distributed")
    from teleobs.report import delay, forcelaw

    small = {"delays": (0.0, 50.0), "losses": (0.0,), "methods": ("none", "wave")}
    with cl.connect("local", 2, quiet=True) as cluster:
        assert cluster.workers() == 2 and sorted(cluster.warm) == sorted(
            cluster.client.nthreads())
        for where, workers in (("pool", None), ("dask", cluster)):
            delay.study(tmp_path / where / "delay", 2, 2, **small, duration=1.0,
                        cluster=workers)
            forcelaw.study(tmp_path / where / "forcelaw", 2, 1, duration=1.0, cluster=workers)
    for study in ("delay", "forcelaw"):
        for name in ("runs.csv", "summary.csv"):
            pool, dask = (tmp_path / w / study / name for w in ("pool", "dask"))
            assert _without_wall_times(pool) == _without_wall_times(dask), (study, name)
        assert "dask local" in (tmp_path / "dask" / study / "wall_time.txt").read_text()
    assert len(_without_wall_times(tmp_path / "dask" / "delay" / "runs.csv")) == 1 + 2 * 2 * 2
