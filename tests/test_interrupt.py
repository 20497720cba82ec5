"""Outputs are complete or absent, also under SIGTERM; an interrupted sweep resumes."""

import os
import signal
import subprocess
import sys
import time

import pytest

from teleobs.batch.sweep import partial_dir
from teleobs.cli import main


def _start(args, tmp_path):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([sys.executable, "-m", "teleobs.cli", *args], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(predicate, timeout=120.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def _leftovers(tmp_path, name):
    return [p.name for p in tmp_path.iterdir() if p.name.startswith(f".{name}.")]


@pytest.mark.slow
def test_sigterm_during_a_run_leaves_nothing(tmp_path):
    out = tmp_path / "run"
    proc = _start(["run", "paper/both", "--engine", "reference", "--set", "duration=60",
                   "--out", str(out)], tmp_path)
    time.sleep(4.0)  # imported and simulating
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert err.strip().splitlines() == ["teleobs: interrupted; nothing was written"]
    assert not out.exists() and _leftovers(tmp_path, "run") == []


@pytest.mark.slow
def test_sigterm_during_reproduce_leaves_nothing(tmp_path):
    out = tmp_path / "rep"
    proc = _start(["reproduce", "--out", str(out), "--seeds", "2", "--duration", "2",
                   "--engine", "reference"], tmp_path)
    time.sleep(5.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err
    assert not out.exists() and _leftovers(tmp_path, "rep") == []


SWEEP = ["sweep", "paper/both", "--seeds", "12", "--set", "duration=0.5", "--jobs", "2",
         "--engine", "reference"]


@pytest.mark.slow
def test_interrupted_sweep_resumes_to_the_same_tables(tmp_path, capsys):
    out = tmp_path / "s"
    staging = partial_dir(out)
    proc = _start([*SWEEP, "--out", str(out)], tmp_path)
    assert _wait_for(lambda: len(list((staging / "runs").glob("*.json"))) >= 2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "--resume" in err and "Traceback" not in err
    assert not out.exists()
    kept = len(list((staging / "runs").glob("*.json")))
    assert 2 <= kept < 12

    # without --resume the kept runs are not silently thrown away
    assert main([*SWEEP, "--out", str(out)]) == 2
    assert "--resume" in capsys.readouterr().err
    # a different sweep cannot resume these runs
    assert main([*SWEEP[:3], "13", *SWEEP[4:], "--out", str(out), "--resume"]) == 2
    assert "different sweep" in capsys.readouterr().err

    assert main([*SWEEP, "--out", str(out), "--resume"]) == 0
    assert f"{kept} kept from the interrupted sweep" in capsys.readouterr().out
    assert not staging.exists()
    fresh = tmp_path / "fresh"
    assert main([*SWEEP, "--out", str(fresh)]) == 0
    assert (out / "runs.csv").read_text() == (fresh / "runs.csv").read_text()
    assert (out / "summary.csv").read_text() == (fresh / "summary.csv").read_text()


def test_force_discards_an_interrupted_sweep(tmp_path, capsys):
    from teleobs._files import write_marker

    out = tmp_path / "s"
    staging = partial_dir(out)
    (staging / "runs").mkdir(parents=True)
    (staging / "definition.json").write_text("{}")
    write_marker(staging, "sweep-partial", "teleobs sweep ...")  # teleobs's, so --force may
    args = ["sweep", "paper/nominal", "--seeds", "2", "--set", "duration=0.05", "--jobs", "1",
            "--out", str(out)]
    assert main(args) == 2
    assert main([*args, "--force"]) == 0
    assert (out / "runs.csv").exists() and not staging.exists()


def _interrupted_import(*_):
    """What a C extension's import raises when a signal lands in its initialisation."""
    try:
        raise KeyboardInterrupt
    except KeyboardInterrupt as exc:
        raise ImportError("initialization failed") from exc


def test_an_interruption_inside_an_import_is_an_interruption(monkeypatch, capsys):
    """A signal during a C extension's import surfaces as ImportError caused by the
    KeyboardInterrupt: still exit 130 and one line, not a traceback."""
    import teleobs.cli as cli

    monkeypatch.setattr(cli, "_command", _interrupted_import)
    assert cli.main(["list"]) == 130
    assert capsys.readouterr().err == "teleobs: interrupted; nothing was written\n"

    def broken_import(args):
        raise ImportError("no module named 'nothing'")

    monkeypatch.setattr(cli, "_command", broken_import)
    import pytest

    with pytest.raises(ImportError):  # a real import error is not hidden
        cli.main(["list"])


def test_an_interruption_inside_an_import_while_parsing(monkeypatch, capsys):
    """The same while the arguments are parsed (`--jobs` imports the batch module)."""
    import teleobs.cli as cli

    monkeypatch.setattr(cli, "_jobs", _interrupted_import)
    assert cli.main(["sweep", "paper/nominal", "--seeds", "1", "--jobs", "1", "--out",
                     "never-made"]) == 130
    assert capsys.readouterr().err == "teleobs: interrupted; nothing was written\n"


def test_an_interruption_wrapped_by_the_compiler_is_an_interruption(monkeypatch, capsys):
    """numba's compiler turns what it catches into its own error: one caused by the
    KeyboardInterrupt still exits 130 with one line; any other error still raises."""
    import pytest

    import teleobs.cli as cli

    def compiling(*_):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise RuntimeError("Failed in nopython mode pipeline") from exc

    monkeypatch.setattr(cli, "_command", compiling)
    assert cli.main(["list"]) == 130
    assert capsys.readouterr().err == "teleobs: interrupted; nothing was written\n"

    def bug(*_):
        raise RuntimeError("a bug")

    monkeypatch.setattr(cli, "_command", bug)
    with pytest.raises(RuntimeError, match="a bug"):
        cli.main(["list"])


def test_a_swallowed_interruption_moves_nothing_into_place(tmp_path, monkeypatch, capsys):
    """A signal whose KeyboardInterrupt Python printed and dropped (it landed in a __del__)
    leaves only the handler's flag: the run's output is not moved into place, exit 130."""
    import teleobs.cli as cli
    from teleobs import _signals

    real = cli.simulate

    def swallowed(*args, **kwargs):
        traj = real(*args, **kwargs)
        _signals._state["raised"] = True  # the handler ran; its raise was lost
        return traj

    monkeypatch.setattr(cli, "simulate", swallowed)
    out = tmp_path / "r"
    assert cli.main(["run", "paper/nominal", "--set", "duration=0.05", "--out", str(out)]) == 130
    assert "teleobs: interrupted; nothing was written" in capsys.readouterr().err
    assert not out.exists() and _leftovers(tmp_path, "r") == []
    # the flag is forgotten after the command: the next one runs
    monkeypatch.setattr(cli, "simulate", real)
    assert cli.main(["run", "paper/nominal", "--set", "duration=0.05", "--out",
                     str(tmp_path / "r2")]) == 0
