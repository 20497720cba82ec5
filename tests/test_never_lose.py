"""Never lose, round two (issue 29): --force replaces only what teleobs wrote (its manifest),
an owner is judged by boot, namespace, PID and start time, and the paths, streams and
trajectories a hostile user hands teleobs are one line each."""

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from cli_checks import one_error_line

import teleobs.cli
import teleobs.simulation.trajectory as trajectory
from teleobs import _files as files
from teleobs.cli import main
from teleobs.scenarios import load_scenario
from teleobs.simulation import simulate

SHORT = ["--engine", "reference", "--set", "duration=0.05"]
RUN = ["run", "paper/nominal", *SHORT]


def _tree(root: Path) -> dict[str, bytes | None]:
    return {str(p.relative_to(root)): None if p.is_dir() else p.read_bytes()
            for p in sorted(root.rglob("*"))}


@pytest.fixture
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture
def no_simulation(monkeypatch):
    monkeypatch.setattr(teleobs.cli, "simulate", None)  # the refusal comes before it


# -- --force: only what teleobs wrote -------------------------------------------------------


def test_force_keeps_the_users_files_and_a_nested_run(work, capsys):
    assert main([*RUN, "--out", "r1"]) == 0
    assert main([*RUN, "--out", "r1/inner"]) == 0
    (work / "r1" / "notes.txt").write_text("notes")
    (work / "r1" / "mydata").mkdir()
    capsys.readouterr()
    for foreign in ("inner", "mydata", "notes.txt"):
        before = _tree(work)
        assert main([*RUN, "--out", "r1", "--force"]) == 2
        one_error_line(capsys.readouterr().err, "--out = 'r1'", f"holds {foreign!r}",
                       "which teleobs did not write")
        assert _tree(work) == before
        os.rename(work / "r1" / foreign, work / foreign)  # moved out: the next is named
    assert main([*RUN, "--out", "r1", "--force", "--seed", "3"]) == 0
    assert sorted(p.name for p in work.iterdir()) == ["inner", "mydata", "notes.txt", "r1"]


def test_force_never_deletes_the_urdf_the_run_reads(work, capsys, monkeypatch):
    from test_hostile_input import chain_urdf, urdf_scenario

    assert main([*RUN, "--out", "r1"]) == 0
    urdf = work / "r1" / "arm.urdf"
    urdf.write_text(chain_urdf(["revolute", "revolute"]))
    (work / "arm.toml").write_text(urdf_scenario(urdf, 2))
    monkeypatch.setattr(teleobs.cli, "simulate", None)  # refused before it runs
    capsys.readouterr()
    assert main(["run", "arm.toml", "--out", "r1", "--force"]) == 2
    one_error_line(capsys.readouterr().err, "holds 'arm.urdf', which teleobs did not write")
    assert urdf.read_text() == chain_urdf(["revolute", "revolute"])


def test_force_replaces_a_run_with_the_plots_teleobs_drew_into_it(work, capsys):
    assert main([*RUN, "--out", "r1"]) == 0
    with files.atomic_dir(work / "r1" / "plots", kind="plot") as tmp:  # as `teleobs plot`
        (tmp / "forces.png").write_bytes(b"png")
    assert main([*RUN, "--out", "r1", "--force"]) == 0
    assert not (work / "r1" / "plots").exists()


def test_force_replaces_a_run_whose_plots_were_drawn_again(work):
    with files.atomic_dir(work / "r1", kind="run") as tmp:  # as `teleobs run --plot`
        (tmp / "plots").mkdir()
        (tmp / "plots" / "a.png").write_bytes(b"png")
        files.write_marker(tmp / "plots", "plot", "teleobs plot r1", manifest=True)
    with files.atomic_dir(work / "r1" / "plots", force=True, kind="plot") as tmp:
        (tmp / "b.png").write_bytes(b"png")  # `teleobs plot r1 --force`, another figure
    with files.atomic_dir(work / "r1", force=True, kind="run") as tmp:
        (tmp / "c.txt").write_text("new")
    assert sorted(p.name for p in (work / "r1").iterdir()) == [files.MARKER, "c.txt"]


def test_force_refuses_a_marker_without_a_manifest(work, capsys, no_simulation):
    (work / "old").mkdir()
    (work / "old" / files.MARKER).write_text(json.dumps({"kind": "run"}))
    assert main([*RUN, "--out", "old", "--force"]) == 2
    one_error_line(capsys.readouterr().err, "--out = 'old'", "lists no files")
    assert (work / "old" / files.MARKER).exists()


def test_a_file_added_during_a_forced_run_is_kept(work, capsys, monkeypatch):
    assert main([*RUN, "--out", "r"]) == 0
    real = simulate

    def and_meanwhile(*args, **kwargs):
        (work / "r" / "theirs.txt").write_text("theirs")
        return real(*args, **kwargs)

    monkeypatch.setattr(teleobs.cli, "simulate", and_meanwhile)
    capsys.readouterr()
    assert main([*RUN, "--out", "r", "--force"]) == 2
    line = one_error_line(capsys.readouterr().err, "'theirs.txt'", "kept in")
    assert (work / "r" / "theirs.txt").read_text() == "theirs"
    assert (Path(line.rsplit("kept in ", 1)[1].strip("'")) / "trajectory.npz").exists()


# -- owners: boot id, PID namespace, host, PID and start time --------------------------------


def _dead_pid() -> int:
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def test_owner_state():
    parent = files.owner(os.getppid())
    assert files.owner_state(files.owner()) == "self"
    assert files.owner_state(parent) == "running"
    assert files.owner_state({**parent, "pid_start": parent["pid_start"] + 1}) == "ended"
    assert files.owner_state({**parent, "pid": _dead_pid()}) == "ended"
    for other in ({"boot_id": "another-boot"}, {"host": "elsewhere"}, {"pid_ns": "pid:[1]"},
                  {"pid_start": None}, {"pid": "12"}):
        assert files.owner_state({**parent, **other}) == "unknown", other
    assert files.owner_state({"pid": _dead_pid()}) == "unknown"  # an old marker: no machine


def test_only_provably_ended_temporaries_are_cleaned(tmp_path, capsys):
    tag, parent = files._machine_tag(), files.owner(os.getppid())

    def temporary(name, pid, start, machine=tag):
        d = tmp_path / f".{name}.teleobs-tmp-{pid}-{start}-{machine}-abc"
        d.mkdir()
        (d / files.MARKER).write_text(json.dumps({"kind": "run"}))
        return d

    reused = temporary("reused", os.getppid(), parent["pid_start"] + 1)
    dead = temporary("dead", _dead_pid(), 5)
    alive = temporary("alive", os.getppid(), parent["pid_start"])
    elsewhere = temporary("elsewhere", _dead_pid(), 5, "0123abcd")  # another machine's
    old = tmp_path / f".old.teleobs-tmp-{_dead_pid()}-abc"  # an older teleobs's: no owner
    old.mkdir()
    assert sorted(files.clean_stale(tmp_path)) == sorted([reused, dead])
    assert alive.exists() and elsewhere.exists() and old.exists()
    assert capsys.readouterr().err.count("which ended without finishing") == 2


# -- paths and streams ---------------------------------------------------------------------


@pytest.mark.parametrize(("out", "named"), [
    ("n" * 256, "256 bytes"), ("é" * 128, "256 bytes"), ("/".join(["d" * 200] * 21), "bytes"),
    ("a\nb", "U+000A"), ("run\x1b[2J", "U+001B"), ("x\u2028y", "U+2028"), ("x\x85", "U+0085")])
def test_unusable_out_names_are_one_line(work, capsys, no_simulation, out, named):
    assert main([*RUN, "--out", out]) == 2
    one_error_line(capsys.readouterr().err, "--out = ", named)
    assert list(work.iterdir()) == []


def test_a_closed_stdout_is_one_line(monkeypatch, capsys):
    monkeypatch.setattr(sys, "stdout", None)
    assert main(["list"]) == 2
    one_error_line(capsys.readouterr().err, "standard output is closed")


def test_a_closed_stdout_of_the_command(tmp_path):
    res = subprocess.run(["sh", "-c", 'exec "$0" -m teleobs list >&-', sys.executable],
                         capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 2
    one_error_line(res.stderr, "standard output is closed")


def test_a_signal_at_interpreter_exit_ends_with_130(tmp_path):
    """SIGTERM sent by an atexit handler, as if it arrived while the interpreter exits."""
    code = ("import atexit, os, signal, sys\n"
            "import teleobs.__main__ as entry, teleobs.cli\n"
            "def kill():\n"
            "    os.kill(os.getpid(), signal.SIGTERM)\n"
            "def done():\n"
            "    atexit.register(kill)\n"
            "    return 0\n"
            "teleobs.cli.main = done\n"
            "sys.exit(entry.main())\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=tmp_path)
    assert res.returncode == 130, res
    assert res.stderr.strip().splitlines() == [
        "teleobs: interrupted while exiting; the command had finished"]


# -- trajectories that are not a run's --------------------------------------------------------


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """The arrays of a short real run."""
    d = tmp_path_factory.mktemp("real")
    simulate(load_scenario("paper/nominal", {"duration": 0.05}), engine="reference").save(
        d / "trajectory.npz")
    with np.load(d / "trajectory.npz") as data:
        return {k: data[k] for k in data.files}


def _write(d: Path, arrays: dict) -> Path:
    d.mkdir()
    np.savez_compressed(d / "trajectory.npz", **arrays)
    return d


@pytest.mark.parametrize(("change", "named"), [
    ({"f_h": lambda a: a[:-1]}, "f_h has shape"),
    ({"q_s": lambda a: a[:, :1]}, "q_s has shape"),
    ({"f_h": lambda a: a[:, :1], "f_e": lambda a: a[:, :1], "f_h_hat": lambda a: a[:, :1],
      "f_e_hat": lambda a: a[:, :1], "z_m": lambda a: a[:, :1], "z_s": lambda a: a[:, :1]},
     "f_h has 1 columns, its scenario 2"),
    ({"f_e": lambda a: a.astype(str)}, "f_e holds"),
    ({"f_h": lambda a: np.full_like(a, np.inf)}, "f_h has no finite value"),
    ({"t": lambda a: a[::-1]}, "t is not"),
    ({"meta": lambda a: np.array(json.dumps({**json.loads(str(a)), "t_diverged": "soon"}))},
     "t_diverged"),
])
def test_a_malformed_trajectory_is_one_line(tmp_path, capsys, saved, change, named):
    arrays = {k: change[k](v) if k in change else v for k, v in saved.items()}
    d = _write(tmp_path / "run", arrays)
    for command in ("plot", "animate"):
        assert main([command, str(d)]) == 2
        one_error_line(capsys.readouterr().err, str(d / "trajectory.npz"), named)
    assert sorted(p.name for p in d.iterdir()) == ["trajectory.npz"]


def test_an_archive_expanding_beyond_the_limit_is_refused_unread(tmp_path, capsys, saved,
                                                                   monkeypatch):
    d = _write(tmp_path / "run", saved)
    with zipfile.ZipFile(d / "trajectory.npz") as zf:
        size = sum(i.file_size for i in zf.infolist())
    monkeypatch.setattr(trajectory, "MAX_LOAD_BYTES", size - 1)
    monkeypatch.setattr(np, "load", None)  # nothing may be decompressed
    assert main(["plot", str(d)]) == 2
    one_error_line(capsys.readouterr().err, "expands to", "a trajectory may take")


def test_a_real_run_at_a_huge_stiffness_animates(tmp_path, capsys):
    """environment.stiffness = 1e300: f_e of 1e300 N at t = 0, then a divergence."""
    d = tmp_path / "run"
    d.mkdir()
    sc = load_scenario("paper/nominal", {"duration": 0.05, "environment.stiffness": 1e300})
    simulate(sc, engine="reference").save(d / "trajectory.npz")
    assert main(["animate", str(d), "--fps", "5"]) == 0  # was: math domain error
    assert "Traceback" not in capsys.readouterr().err


def test_huge_and_missing_values_are_drawn(tmp_path, capsys, saved):
    """Finite beyond any axis (1e308) and NaN (a gap) in what a figure draws."""
    arrays = dict(saved)
    arrays["f_h_hat"] = np.full_like(saved["f_h_hat"], 1e308)
    arrays["f_e"] = np.where(np.arange(len(saved["t"]))[:, None] % 2, np.inf, saved["f_e"])
    arrays["z_s"] = np.where(np.arange(len(saved["t"]))[:, None] % 2, np.nan, saved["z_s"])
    d = _write(tmp_path / "run", arrays)
    assert main(["animate", str(d), "--fps", "5"]) == 0
    assert main(["plot", str(d)]) == 0
    assert "Traceback" not in capsys.readouterr().err


def test_a_run_directory_named_too_long_is_one_line(tmp_path, capsys):
    for command in ("plot", "animate"):
        assert main([command, str(tmp_path / ("r" * 300))]) == 2
        one_error_line(capsys.readouterr().err, "File name too long")
