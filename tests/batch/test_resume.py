"""Sweeps delete only what teleobs wrote and resume honestly: DIR.partial is marked, --force
says what it discards, the size is bounded before anything is enumerated, a changed scenario
is refused at --resume, and an unreadable run file is run again (and said so)."""

import importlib
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_checks import one_error_line

from teleobs import _files
from teleobs._files import LOCK
from teleobs.batch.sweep import partial_dir
from teleobs.cli import main
from teleobs.scenarios import dump_scenario, load_scenario

SWEEP_MODULE = importlib.import_module("teleobs.batch.sweep")
MARKER = ".teleobs-run"  # the documented name of the marker
SEEDS = 4
ARGS = ["sweep", "paper/noise", "--seeds", str(SEEDS), "--set", "duration=0.05", "--jobs", "1"]


def _tree(root: Path) -> dict[str, bytes | None]:
    out = {}
    for dirpath, dirs, files in os.walk(root):
        for name in dirs + files:
            p = Path(dirpath) / name
            out[str(p.relative_to(root))] = None if p.is_dir() else p.read_bytes()
    return out


@pytest.fixture
def no_runs(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("runs started before the sweep was checked")

    monkeypatch.setattr(SWEEP_MODULE, "run_all", refuse)


def _interrupted(monkeypatch, args, out, finished):
    """Run the sweep ``args`` into ``out`` and interrupt it after ``finished`` runs."""
    real = SWEEP_MODULE.run_all

    def run_some(specs, jobs=None, progress=None, on_result=None, cluster=None):
        real(list(specs)[:finished], 1, None, on_result)
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(SWEEP_MODULE, "run_all", run_some)
        assert main([*args, "--out", str(out)]) == 130
    runs = sorted((partial_dir(out) / "runs").glob("*.json"))
    assert len(runs) == finished
    return runs


def _same_tables(a: Path, b: Path) -> None:
    for name in ("runs.csv", "summary.csv", "summary.md"):
        assert (a / name).read_text() == (b / name).read_text(), name


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    """The tables of the uninterrupted sweep."""
    out = tmp_path_factory.mktemp("fresh") / "s"
    assert main([*ARGS, "--out", str(out)]) == 0
    return out


# -- before any run ---------------------------------------------------------------------------


def test_sweep_into_a_file_is_refused_before_any_run(tmp_path, capsys, no_runs):
    f = tmp_path / "results"
    f.write_text("mine")
    assert main([*ARGS, "--out", str(f), "--force"]) == 2
    one_error_line(capsys.readouterr().err, f"--out = {str(f)!r}", "not a directory")
    assert _tree(tmp_path) == {"results": b"mine"}


def test_the_number_of_runs_is_bounded_before_any_run(tmp_path, capsys, no_runs):
    values = [f"--set=environment.stiffness={k}" for k in range(1, 102)]
    seeds = 1000
    args = ["sweep", "paper/noise", "--seeds", str(seeds), *values]
    assert main([*args, "--out", str(tmp_path / "s")]) == 2
    line = one_error_line(capsys.readouterr().err, f"--seeds = {seeds}")
    assert f"{101 * seeds} runs" in line and str(SWEEP_MODULE.MAX_RUNS) in line
    assert list(tmp_path.iterdir()) == []


def test_a_hundred_million_seeds_are_refused_at_once(tmp_path):
    """Refused from the sizes, without a list of 10⁸ runs (under a memory limit, in time)."""
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))

    start = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "teleobs", "sweep", "paper/nominal",
                           "--seeds", "100000000", "--out", str(tmp_path / "s")],
                          capture_output=True, text=True, preexec_fn=limit, timeout=120)
    assert proc.returncode == 2, proc.stderr[-2000:]
    one_error_line(proc.stderr, "--seeds = 100000000", "100000000 runs")
    assert time.monotonic() - start < 30
    assert list(tmp_path.iterdir()) == []


def test_a_grid_value_given_twice_is_one_line(tmp_path, capsys, no_runs):
    assert main([*ARGS, "--set", "environment.stiffness=5", "--set", "environment.stiffness=8",
                 "--set", "environment.stiffness=5", "--out", str(tmp_path / "s")]) == 2
    one_error_line(capsys.readouterr().err, "environment.stiffness", "twice")
    assert list(tmp_path.iterdir()) == []


# -- --force and DIR.partial -------------------------------------------------------------------


def test_force_says_how_many_finished_runs_it_discards(tmp_path, capsys, monkeypatch, fresh):
    out = tmp_path / "s"
    _interrupted(monkeypatch, ARGS, out, 2)
    assert json.loads((partial_dir(out) / MARKER).read_text())["kind"] == "sweep-partial"
    capsys.readouterr()
    assert main([*ARGS, "--out", str(out), "--force"]) == 0
    err = capsys.readouterr().err
    assert "discarded 2 finished runs" in err and str(partial_dir(out)) in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s"]
    _same_tables(out, fresh)


def test_force_keeps_a_partial_directory_teleobs_did_not_write(tmp_path, capsys, no_runs):
    out = tmp_path / "s"
    partial_dir(out).mkdir()
    (partial_dir(out) / "notes.txt").write_text("mine")
    for extra in (["--force"], ["--resume"], []):
        assert main([*ARGS, "--out", str(out), *extra]) == 2
        one_error_line(capsys.readouterr().err, f"--out = {str(out)!r}", f"no {MARKER}")
    assert _tree(tmp_path) == {"s.partial": None, "s.partial/notes.txt": b"mine"}


@pytest.mark.parametrize("owner", ["running", "another boot", "another container"])
def test_the_partial_directory_of_a_running_sweep_is_left_alone(tmp_path, capsys,
                                                                  monkeypatch, owner):
    """A lock whose owner cannot be proven to have ended is never taken over."""
    out = tmp_path / "s"
    _interrupted(monkeypatch, ARGS, out, 1)
    lock = partial_dir(out) / LOCK
    change = {"running": {}, "another boot": {"boot_id": "0" * 8 + "-other-boot"},
              "another container": {"pid_ns": "pid:[1]"}}[owner]
    lock.write_text(json.dumps({**_files.owner(os.getppid()), **change}))
    before = _tree(tmp_path)
    capsys.readouterr()
    with monkeypatch.context() as m:
        m.setattr(SWEEP_MODULE, "run_all", None)  # nothing may run
        for extra in (["--force"], ["--resume"]):
            assert main([*ARGS, "--out", str(out), *extra]) == 2
            one_error_line(capsys.readouterr().err, "still running", str(os.getppid()),
                           f"delete {str(lock)!r}")
    assert _tree(tmp_path) == before


def test_a_lock_whose_pid_was_reused_is_taken_over(tmp_path, capsys, monkeypatch):
    """A live PID with another start time is another process: the sweep's owner ended."""
    out = tmp_path / "s"
    _interrupted(monkeypatch, ARGS, out, 1)
    assert not (partial_dir(out) / LOCK).exists()  # an interruption releases the lock
    stale = {**_files.owner(os.getppid())}
    stale["pid_start"] += 1
    (partial_dir(out) / LOCK).write_text(json.dumps(stale))
    assert main([*ARGS, "--out", str(out), "--resume"]) == 0
    assert (out / "runs.csv").exists() and not partial_dir(out).exists()


def test_a_directory_created_at_out_during_the_sweep_is_not_replaced(tmp_path, capsys,
                                                                       monkeypatch):
    out = tmp_path / "s"
    real = SWEEP_MODULE.run_all

    def and_meanwhile(*args, **kwargs):
        out.mkdir()
        (out / "theirs.txt").write_text("theirs")
        return real(*args, **kwargs)

    monkeypatch.setattr(SWEEP_MODULE, "run_all", and_meanwhile)
    assert main([*ARGS, "--out", str(out)]) == 2
    line = one_error_line(capsys.readouterr().err, "appeared")
    kept = Path(line.rsplit("kept in ", 1)[1].strip("'"))
    assert (kept / "runs.csv").exists() and _tree(out) == {"theirs.txt": b"theirs"}
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["s", kept.name])


# -- honest resume -----------------------------------------------------------------------------


def _run_key(path: Path) -> str:
    return json.loads(path.read_text())["key"]


CORRUPTIONS = {
    "a list": lambda p: p.write_text("[1]"),
    "invalid UTF-8": lambda p: p.write_bytes(b'{"key": "\xff\xfe"}'),
    "cut off": lambda p: p.write_text(p.read_text()[: len(p.read_text()) // 2]),
    "a directory": lambda p: (p.unlink(), p.mkdir(), (p / "x").write_text("x")),
    "no metrics": lambda p: p.write_text(json.dumps({"key": _run_key(p), "seconds": 1.0})),
    "no key": lambda p: p.write_text(json.dumps({"metrics": json.loads(p.read_text())[
        "metrics"]})),
    "metrics of another shape": lambda p: p.write_text(json.dumps({
        "key": _run_key(p), "metrics": {"status": "ok", "t_diverged": None,
                                        "force_tracking_rms": [1.0, 2.0]}})),
}


@pytest.mark.parametrize("corruption", list(CORRUPTIONS))
def test_an_unreadable_run_file_is_run_again_and_said_so(tmp_path, capsys, monkeypatch, fresh,
                                                         corruption):
    out = tmp_path / "s"
    runs = _interrupted(monkeypatch, ARGS, out, 3)
    CORRUPTIONS[corruption](runs[0])
    capsys.readouterr()
    assert main([*ARGS, "--out", str(out), "--resume"]) == 0
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in captured.err
    assert "1 run file" in err[0] and "unreadable" in err[0] and "run again" in err[0]
    assert "2 kept from the interrupted sweep" in captured.out
    _same_tables(out, fresh)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s"]


def test_a_deleted_runs_folder_means_every_run_again(tmp_path, capsys, monkeypatch, fresh):
    out = tmp_path / "s"
    _interrupted(monkeypatch, ARGS, out, 2)
    shutil.rmtree(partial_dir(out) / "runs")
    capsys.readouterr()
    assert main([*ARGS, "--out", str(out), "--resume"]) == 0
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "missing" in err[0] and "run again" in err[0]
    assert "kept from the interrupted sweep" not in captured.out
    _same_tables(out, fresh)


def _scenario_file(tmp_path: Path) -> Path:
    path = tmp_path / "my.toml"
    path.write_text(dump_scenario(load_scenario("paper/noise", {"duration": 0.05})))
    return path


def test_an_edited_scenario_file_is_refused_at_resume(tmp_path, capsys, monkeypatch):
    path = _scenario_file(tmp_path)
    args = ["sweep", str(path), "--seeds", "3", "--jobs", "1"]
    out = tmp_path / "s"
    _interrupted(monkeypatch, args, out, 2)
    text = path.read_text()
    assert "stiffness = 5.0" in text
    path.write_text(text.replace("stiffness = 5.0", "stiffness = 8.0"))
    before = _tree(tmp_path)
    capsys.readouterr()
    with monkeypatch.context() as m:
        m.setattr(SWEEP_MODULE, "run_all", None)  # nothing may run
        assert main([*args, "--out", str(out), "--resume"]) == 2
    one_error_line(capsys.readouterr().err, f"--out = {str(out)!r}", "different sweep",
                    "environment.stiffness 5.0 there, 8.0 now", "edited")
    assert _tree(tmp_path) == before


def test_an_edit_that_changes_nothing_resumes(tmp_path, capsys, monkeypatch):
    path = _scenario_file(tmp_path)
    args = ["sweep", str(path), "--seeds", "3", "--jobs", "1"]
    out = tmp_path / "s"
    _interrupted(monkeypatch, args, out, 2)
    path.write_text("# a comment, and the same values\n" + path.read_text())
    capsys.readouterr()
    assert main([*args, "--out", str(out), "--resume"]) == 0
    assert "2 kept from the interrupted sweep" in capsys.readouterr().out


def test_an_interruption_before_any_run_leaves_nothing(tmp_path, capsys, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(SWEEP_MODULE, "run_all", interrupted)
    assert main([*ARGS, "--out", str(tmp_path / "s")]) == 130
    assert capsys.readouterr().err.strip().splitlines() == [
        "teleobs: interrupted; nothing was written"]
    assert list(tmp_path.iterdir()) == []
