"""teleobs deletes only what it wrote: output paths are checked before any work, --force
replaces only a directory teleobs made, a directory that appears during a run is not replaced,
concurrent writers lose nothing, leftovers are cleaned, and every failure is one line."""

import importlib
import json
import os
import resource
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from cli_checks import one_error_line

import teleobs._files
import teleobs.bench
import teleobs.cli
from teleobs.cli import main
from teleobs.scenarios import load_scenario
from teleobs.simulation import Trajectory, simulate

MARKER = ".teleobs-run"  # the documented name of the marker
SHORT = ["--set", "duration=0.05"]
RUN = ["run", "paper/nominal", *SHORT]


def _tree(root: Path) -> dict[str, bytes | None]:
    """Every path under ``root`` with its bytes (None for a directory or a link)."""
    out = {}
    for dirpath, dirs, files in os.walk(root):
        for name in dirs + files:
            p = Path(dirpath) / name
            rel = str(p.relative_to(root))
            out[rel] = None if p.is_dir() or p.is_symlink() else p.read_bytes()
    return out


@pytest.fixture
def work(tmp_path, monkeypatch):
    """A working directory three levels down holding a user's file, and one beside it."""
    home = tmp_path / "home" / "user"
    work = home / "work"
    (work / "mydata").mkdir(parents=True)
    (work / "mydata" / "thesis.txt").write_text("precious")
    (home / "other.txt").write_text("mine too")
    monkeypatch.chdir(work)
    return work


@pytest.fixture
def no_simulation(monkeypatch):
    """The simulation must not start: the bad location is found before it."""
    def refuse(*args, **kwargs):
        raise AssertionError("the simulation started before the output was checked")

    monkeypatch.setattr(teleobs.cli, "simulate", refuse)


# -- paths that would delete the user's files -------------------------------------------------


@pytest.mark.parametrize("out", ["newdir/..", "x/../..", ".", "", "..", "mydata/..", "./"])
@pytest.mark.parametrize("force", [False, True])
def test_the_users_files_survive_dot_and_dotdot(work, capsys, no_simulation, out, force):
    before = _tree(work.parents[1])
    code = main([*RUN, "--out", out, *(["--force"] if force else [])])
    assert code == 2
    one_error_line(capsys.readouterr().err, f"--out = {out!r}")
    assert _tree(work.parents[1]) == before


def test_the_working_directory_and_its_parents_are_refused(work, capsys, no_simulation):
    before = _tree(work.parents[1])
    for out, why in [(str(work), "is the working directory"),
                     (str(work.parent), "contains the working directory"),
                     ("/", "root")]:
        assert main([*RUN, "--out", out, "--force"]) == 2
        one_error_line(capsys.readouterr().err, f"--out = {out!r}", why)
    assert _tree(work.parents[1]) == before


@pytest.mark.parametrize("out, why", [
    ("/proc/teleobs-out", "system directory /proc"),
    ("/sys/teleobs-out", "system directory /sys"),
    ("/dev/full", "system directory /dev"),
    ("/dev/full/x", "system directory /dev"),
    ("/etc/teleobs-out", "system directory /etc"),
    ("/usr/teleobs-out", "system directory /usr"),
    ("mydata/thesis.txt", "exists and is not a directory"),
    ("mydata/thesis.txt/out", "is not a directory"),
    ("mydata/thesis.txt/a/b", "is not a directory"),
])
@pytest.mark.parametrize("force", [False, True])
def test_unusable_places_are_refused_before_the_run(work, capsys, no_simulation, out, why,
                                                    force):
    before = _tree(work.parents[1])
    assert main([*RUN, "--out", out, *(["--force"] if force else [])]) == 2
    one_error_line(capsys.readouterr().err, f"--out = {out!r}", why)
    assert _tree(work.parents[1]) == before


@pytest.fixture
def links(work, tmp_path):
    """``work/dangling`` (to nothing) and ``work/link`` (to a directory elsewhere)."""
    elsewhere = tmp_path / "elsewhere" / "deep"
    elsewhere.mkdir(parents=True)
    (elsewhere / "kept.txt").write_text("kept")
    os.symlink(tmp_path / "nowhere", work / "dangling")
    os.symlink(elsewhere, work / "link")
    return elsewhere


def test_symbolic_links_are_refused(links, tmp_path, capsys, no_simulation):
    before = _tree(tmp_path)
    for out, why in [("dangling", "symbolic link"), ("link", "symbolic link"),
                     ("link/", "symbolic link"), ("link/../x", "'..' after a symbolic link")]:
        assert main([*RUN, "--out", out, "--force"]) == 2
        one_error_line(capsys.readouterr().err, f"--out = {out!r}", why)
    assert _tree(tmp_path) == before


def test_a_link_among_the_parents_is_an_ordinary_place(links):
    assert main([*RUN, "--out", "link/new"]) == 0
    assert (links / "new" / "trajectory.npz").exists()


# -- --force --------------------------------------------------------------------------------


def test_force_replaces_only_what_teleobs_wrote(work, capsys):
    mine = work / "mydata"
    assert main([*RUN, "--out", "mydata", "--force"]) == 2
    one_error_line(capsys.readouterr().err, "--out = 'mydata'", f"no {MARKER}")
    assert (mine / "thesis.txt").read_text() == "precious"

    assert main([*RUN, "--out", "r"]) == 0
    marker = json.loads((work / "r" / MARKER).read_text())
    assert marker["kind"] == "run" and "--out r" in marker["command"] and marker["teleobs"]
    assert main([*RUN, "--out", "r", "--force", "--seed", "3"]) == 0
    assert Trajectory.load(work / "r" / "trajectory.npz").seed == 3
    assert sorted(p.name for p in work.iterdir()) == ["mydata", "r"]  # nothing left beside


# -- a directory that appears during the run; concurrent writers ------------------------------


@pytest.mark.parametrize("content", ["a file", "empty"])
def test_a_directory_created_during_the_run_is_not_replaced(work, capsys, monkeypatch,
                                                            content):
    real = simulate

    def and_meanwhile(*args, **kwargs):
        (work / "out").mkdir()
        if content == "a file":
            (work / "out" / "theirs.txt").write_text("theirs")
        return real(*args, **kwargs)

    monkeypatch.setattr(teleobs.cli, "simulate", and_meanwhile)
    for force in ([], ["--force"]):
        assert main([*RUN, "--out", "out", *force]) == 2
        line = one_error_line(capsys.readouterr().err, "--out = 'out'", "appeared")
        kept = Path(line.rsplit("kept in ", 1)[1].strip("'"))
        assert kept.parent == work and not kept.name.startswith(".")
        assert (kept / "trajectory.npz").exists() and (kept / MARKER).exists()
        if content == "a file":
            assert (work / "out" / "theirs.txt").read_text() == "theirs"
        assert sorted(os.listdir(work / "out")) == (["theirs.txt"] if content == "a file"
                                                     else [])
        for p in (work / "out", kept):
            for f in p.iterdir():
                f.unlink()
            p.rmdir()
    assert sorted(p.name for p in work.iterdir()) == ["mydata"]


_RACER = """
import sys, time
from pathlib import Path
import teleobs.cli as cli
real, me, other = cli.simulate, Path(sys.argv[1]), Path(sys.argv[2])
def simulate(*args, **kwargs):
    me.touch()  # both have checked the output and made their temporary directory
    end = time.monotonic() + 60
    while not other.exists() and time.monotonic() < end:
        time.sleep(0.01)
    return real(*args, **kwargs)
cli.simulate = simulate
sys.exit(cli.main(sys.argv[3:]))
"""


def test_two_concurrent_writers_lose_nothing(tmp_path):
    out = tmp_path / "same"
    args = ["run", "paper/nominal", "--set", "duration=0.05", "--out", str(out)]
    a, b = tmp_path / "a.ready", tmp_path / "b.ready"
    procs = [subprocess.Popen([sys.executable, "-c", _RACER, str(x), str(y), *args, *seed],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for x, y, seed in [(a, b, ["--seed", "1"]), (b, a, ["--seed", "2"])]]
    outcomes = [(p.wait(timeout=120), *p.communicate()) for p in procs]
    codes = sorted(code for code, _, _ in outcomes)
    assert codes == [0, 2], outcomes
    loser = next(err for code, _, err in outcomes if code == 2)
    line = one_error_line(loser, f"--out = {str(out)!r}", "appeared")
    kept = Path(line.rsplit("kept in ", 1)[1].strip("'"))
    seeds = {Trajectory.load(out / "trajectory.npz").seed,
             Trajectory.load(kept / "trajectory.npz").seed}
    assert seeds == {1, 2}  # both results are there
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["a.ready", "b.ready", "same", kept.name])


def test_concurrent_writers_in_one_process_one_wins(tmp_path, monkeypatch, capsys):
    """The same race without processes: both threads have prepared before either commits."""
    real = simulate
    barrier = threading.Barrier(2, timeout=60)

    def simulate_together(*args, **kwargs):
        barrier.wait()
        return real(*args, **kwargs)

    monkeypatch.setattr(teleobs.cli, "simulate", simulate_together)
    out = tmp_path / "x"
    codes = []
    threads = [threading.Thread(target=lambda s=s: codes.append(
        main([*RUN, "--seed", str(s), "--out", str(out)]))) for s in (1, 2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    assert sorted(codes) == [0, 2]
    kept = [p for p in tmp_path.iterdir() if p.name.startswith("x.kept-")]
    assert len(kept) == 1 and "appeared" in capsys.readouterr().err
    assert {Trajectory.load(p / "trajectory.npz").seed for p in (out, kept[0])} == {1, 2}


# -- leftovers ------------------------------------------------------------------------------


def _dead_pid() -> int:
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def _temporary(parent: Path, name: str, pid: int, start: int | None = None,
               tag: str | None = None) -> Path:
    """The name teleobs gives a temporary of process ``pid`` (started at ``start``)."""
    real = teleobs._files._process(pid)
    start = (real[1] if real else 0) if start is None else start
    return parent / (f".{name}.teleobs-tmp-{pid}-{start}-"
                     f"{tag or teleobs._files._machine_tag()}-x1y2z3")


def test_stale_temporaries_are_removed_and_reported(tmp_path, capsys):
    dead = _dead_pid()
    stale = _temporary(tmp_path, "out", dead)
    stale.mkdir()
    (stale / MARKER).write_text(json.dumps({"kind": "run"}))
    (stale / "trajectory.npz").write_bytes(b"half")
    alive = _temporary(tmp_path, "other", os.getppid())  # a running process's
    alive.mkdir()
    (alive / MARKER).write_text(json.dumps({"kind": "run"}))
    lookalike = _temporary(tmp_path, "notes", dead)  # not teleobs's: no marker
    lookalike.mkdir()
    (lookalike / "notes.txt").write_text("mine")
    assert main([*RUN, "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"teleobs: removed {str(stale)!r}, left by teleobs process {dead}, which "
                   "ended without finishing", "teleobs: engine fast"]
    assert not stale.exists() and alive.exists() and (lookalike / "notes.txt").exists()


def test_a_run_killed_outright_is_cleaned_by_the_next(tmp_path, capsys):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "teleobs", "run", "paper/both",
                             "--engine", "reference", "--set", "duration=60", "--out",
                             str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    end = time.monotonic() + 60
    while not [p for p in tmp_path.iterdir() if ".teleobs-tmp-" in p.name]:
        assert time.monotonic() < end and proc.poll() is None
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    (left,) = [p for p in tmp_path.iterdir() if ".teleobs-tmp-" in p.name]
    assert main([*RUN, "--out", str(out)]) == 0
    assert f"removed {str(left)!r}" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_an_interrupted_run_removes_the_parents_it_created(tmp_path, monkeypatch, capsys):
    def interrupted(self, path):
        raise KeyboardInterrupt

    monkeypatch.setattr(Trajectory, "save", interrupted)
    (tmp_path / "existing").mkdir()
    assert main([*RUN, "--out", str(tmp_path / "existing" / "new" / "deeper" / "out")]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert sorted(_tree(tmp_path)) == ["existing"]


# -- write errors ---------------------------------------------------------------------------


def test_a_file_size_limit_is_one_line_and_leaves_nothing(tmp_path):
    simulate(load_scenario("paper/nominal", {"duration": 0.01}))  # the engine is compiled

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))

    out = tmp_path / "new" / "out"
    proc = subprocess.run([sys.executable, "-m", "teleobs", "run", "paper/nominal", "--set",
                           "duration=2", "--out", str(out)], capture_output=True, text=True,
                          preexec_fn=limit, timeout=120)
    assert proc.returncode == 2, proc.stderr
    one_error_line(proc.stderr, f"--out = {str(out)!r}", "File too large")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args", [["list"], ["keys"], RUN])
def test_stdout_on_a_full_device_is_one_line(tmp_path, args):
    out = tmp_path / "r"
    extra = ["--out", str(out)] if args[0] == "run" else []
    with open("/dev/full", "w") as full:
        proc = subprocess.run([sys.executable, "-m", "teleobs", *args, *extra], stdout=full,
                              stderr=subprocess.PIPE, text=True, timeout=120)
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert lines == ["teleobs: error: standard output: cannot write: No space left on device"]
    if extra:  # the run itself completed and was written
        assert (out / "trajectory.npz").exists()


# -- reproduce and bench --json --------------------------------------------------------------


@pytest.fixture
def no_runs(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("the runs started before the output was checked")

    monkeypatch.setattr(importlib.import_module("teleobs.report.reproduce"), "run_all", refuse)


@pytest.mark.parametrize("out, why", [("/proc/teleobs-rep", "system directory"),
                                      ("mydata/thesis.txt", "not a directory"),
                                      ("mydata", f"no {MARKER}"), ("..", "ends in '..'")])
def test_reproduce_checks_its_output_before_any_run(work, capsys, no_runs, out, why):
    before = _tree(work.parents[1])
    assert main(["reproduce", "--out", out, "--force", "--duration", "0.05"]) == 2
    one_error_line(capsys.readouterr().err, f"--out = {out!r}", why)
    assert _tree(work.parents[1]) == before


@pytest.fixture
def fake_bench(monkeypatch):
    """`bench.run` replaced; it records whether it was reached."""
    calls = []

    def run(quick=False):
        calls.append(quick)
        return {"eaob_step_us": 6.0, "cores": 2}

    monkeypatch.setattr(teleobs.bench, "run", run)
    return calls


@pytest.mark.parametrize("path, why", [
    ("/proc/bench.json", "system directory"), ("/dev/full", "system directory"),
    ("", "is empty"), ("mydata", "not a regular file"),
    ("mydata/thesis.txt/b.json", "is not a directory"),
    ("mydata/thesis.txt", "not an earlier bench result"),
])
def test_bench_json_is_checked_before_the_bench(work, capsys, fake_bench, path, why):
    before = _tree(work.parents[1])
    assert main(["bench", "--quick", "--json", path]) == 2
    one_error_line(capsys.readouterr().err, f"--json = {path!r}", why)
    assert fake_bench == [] and _tree(work.parents[1]) == before


def test_bench_json_is_written_atomically_and_again(work, capsys, fake_bench):
    assert main(["bench", "--quick", "--json", "b/bench.json"]) == 0
    assert json.loads((work / "b" / "bench.json").read_text())["eaob_step_us"] == 6.0
    assert main(["bench", "--quick", "--json", "b/bench.json"]) == 0  # its own file again
    assert os.listdir(work / "b") == ["bench.json"] and len(fake_bench) == 2
