"""The command line as a user runs it (in-process through `main`, and once as a subprocess)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from teleobs.cli import main
from teleobs.simulation import SIGNALS, Trajectory

SHORT = ["--set", "duration=0.05"]


def test_list_prints_one_line_per_preset(capsys):
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    delay = [f"delay/{c}" for c in ("geo-none", "geo-tdpa", "geo-wave", "intercontinental-none",
                                    "intercontinental-tdpa", "intercontinental-wave",
                                    "rs2009-max-tdpa")]
    assert [line.split()[0] for line in lines] == [*delay, "panda/payload", "paper/both",
                                                   "paper/noise", "paper/nominal",
                                                   "paper/params", "ur5/contact"]


def test_the_summary_shows_no_theta_estimate_for_nicosia(tmp_path, capsys):
    assert main(["run", "paper/nominal", "--observer", "nicosia", "--set", "duration=0.05",
                 "--out", str(tmp_path / "n")]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("final theta"))
    assert line == "final theta^: – (nicosia does not estimate theta; its model uses (1, 2))"


def test_keys_prints_every_key(capsys):
    assert main(["keys", "--markdown"]) == 0
    out = capsys.readouterr().out
    for key in ("`duration`", "`environment.stiffness`", "`eaob.slave.Q`", "`model.theta_scale`"):
        assert key in out


def test_keys_for_a_terminal_fit_100_columns_and_filter(capsys):
    from teleobs.scenarios import scenario_keys

    assert main(["keys"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert max(len(line) for line in lines) <= 100
    heads = [line.split()[0] for line in lines if not line.startswith(" ")]
    assert heads == [key for key, *_ in scenario_keys()]
    assert main(["keys", "stiff"]) == 0
    heads = [ln for ln in capsys.readouterr().out.splitlines() if not ln.startswith(" ")]
    assert heads == ["operator.stiffness  [N/m]  default 200.0",
                     "environment.stiffness  [N/m]  default 5.0"]
    assert main(["keys", "eaob.*.R"]) == 0
    heads = [line.split()[0] for line in capsys.readouterr().out.splitlines()
             if not line.startswith(" ")]
    assert heads == ["eaob.master.R", "eaob.slave.R"]
    assert main(["keys", "nothing-like-it"]) == 2
    assert capsys.readouterr().err.strip() == (
        "teleobs: error: no scenario key matches 'nothing-like-it' (see `teleobs keys`)")


def test_show_prints_a_preset_that_runs_the_same_bit_for_bit(tmp_path, capsys):
    from teleobs.simulation import Trajectory

    assert main(["show", "paper/both"]) == 0
    (tmp_path / "x.toml").write_text(capsys.readouterr().out)
    common = ["--set", "duration=0.3"]
    assert main(["run", str(tmp_path / "x.toml"), *common, "--out", str(tmp_path / "a")]) == 0
    assert main(["run", "paper/both", *common, "--out", str(tmp_path / "b")]) == 0
    a = Trajectory.load(tmp_path / "a" / "trajectory.npz")
    b = Trajectory.load(tmp_path / "b" / "trajectory.npz")
    for name, signal in a.signals.items():
        np.testing.assert_array_equal(signal, b.signals[name])


@pytest.mark.parametrize("setting, hint", [
    ("stiffness=3", "(did you mean 'operator.stiffness', or 'environment.stiffness'?)"),
    ("bandwith=3", "(did you mean 'operator.bandwidth', or 'eso.bandwidth'?)"),
    ("R=[1e-7,1e-7]", "(did you mean 'eaob.master.R', or 'eaob.slave.R'?)"),
])
def test_a_keys_last_part_gets_a_did_you_mean(tmp_path, capsys, setting, hint):
    assert main(["run", "paper/nominal", "--set", setting, "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.strip().endswith(f": unknown key {hint}")


def test_a_misspelt_section_names_the_file(tmp_path, capsys):
    path = tmp_path / "my.toml"
    path.write_text("[enviroment]\nstiffness = 3\n")
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.strip() == (
        f"teleobs: error: {path}: [enviroment]: unknown section (did you mean 'environment'?)")
    assert not (tmp_path / "o").exists()


def test_run_writes_the_three_files(tmp_path, capsys):
    out = tmp_path / "x"
    assert main(["run", "paper/nominal", "--observer", "eaob", "--out", str(out), *SHORT]) == 0
    assert sorted(p.name for p in out.iterdir()) == [".teleobs-run", "metrics.json",
                                                     "scenario.toml", "trajectory.npz"]
    m = json.loads((out / "metrics.json").read_text())
    # 50 ms in, the slave still feels (5, -5) N against an operator force near 0
    assert m["status"] == "unsettled" and "f_h - f_e^" in m["reason"]
    for key in ("force_tracking_rms", "f_h_estimation_rms", "f_e_estimation_rms",
                "position_tracking_rms"):
        assert len(m[key]["whole"]) == 2 and len(m[key]["second_half"]) == 2
    assert len(m["final_theta_m_hat"]) == 2 and len(m["final_theta_s_hat"]) == 2
    tr = Trajectory.load(out / "trajectory.npz")
    for name in SIGNALS:
        assert getattr(tr, name).shape[0] == 51
    assert "paper/nominal with eaob" in capsys.readouterr().out


def test_resolved_scenario_reruns_bit_for_bit(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["run", "paper/both", "--seed", "7", "--observer", "nicosia", "--out", str(a),
                 "--set", "duration=0.05", "--set", "environment.rest=[1.1, 0.9]"]) == 0
    assert main(["run", str(a / "scenario.toml"), "--out", str(b)]) == 0
    ta, tb = Trajectory.load(a / "trajectory.npz"), Trajectory.load(b / "trajectory.npz")
    assert tb.seed == 7 and tb.observer == "nicosia"
    for name in SIGNALS:
        np.testing.assert_array_equal(getattr(ta, name), getattr(tb, name))
    assert (a / "scenario.toml").read_text() == (b / "scenario.toml").read_text()


def test_existing_output_directory_is_not_overwritten(tmp_path, capsys):
    out = tmp_path / "x"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert main(["run", "paper/nominal", "--out", str(out), *SHORT]) == 2
    assert "already exists" in capsys.readouterr().err
    assert (out / "keep.txt").read_text() == "mine"
    assert main(["run", "paper/nominal", "--out", str(out), "--force", *SHORT]) == 2
    assert "not written by teleobs" in capsys.readouterr().err  # --force replaces only teleobs's
    assert (out / "keep.txt").read_text() == "mine"


def test_diverged_run_exits_0_with_status(tmp_path):
    out = tmp_path / "d"
    assert main(["run", "paper/params", "--observer", "nicosia", "--out", str(out),
                 "--set", "duration=0.5"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "diverged" and m["t_diverged"] > 0 and m["reason"]
    tr = Trajectory.load(out / "trajectory.npz")
    for name in SIGNALS:
        assert np.all(np.isfinite(getattr(tr, name)))


def test_console_script_runs_as_a_subprocess(tmp_path):
    """A good run; bad input through the same entry point: test_hostile_input's real-process
    cases."""
    res = subprocess.run([sys.executable, "-m", "teleobs", "run", "paper/noise", "--out",
                          str(tmp_path / "s"), "--set", "duration=0.02"], capture_output=True,
                         text=True)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "s" / "trajectory.npz").exists()


def _entry(monkeypatch, cli_main):
    """`teleobs.__main__.main` in this process, around ``cli_main``; returns what it returned
    (or the code it would have left the process with) and whether the signal handlers went in
    first. The handlers are put back afterwards, as the process would never have to."""
    from teleobs import __main__ as entry
    from teleobs import _signals

    restores, order = [], []
    real_install = _signals.install

    def install():
        order.append("handlers")
        restores.append(real_install())
        return restores[-1]

    def run():
        order.append("cli")
        return cli_main()

    monkeypatch.setattr(_signals, "install", install)
    monkeypatch.setattr("teleobs.cli.main", run)
    monkeypatch.setattr(entry, "_exit_now", lambda code: order.append(f"exit {code}"))
    monkeypatch.setattr(entry, "_hold_signals", lambda: None)  # this process goes on
    try:
        return entry.main(), order
    finally:
        for restore in restores:
            restore()


def test_the_entry_point_installs_the_handlers_then_runs_the_command(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["teleobs", "list"])
    code, order = _entry(monkeypatch, main)
    assert code == 0 and order[:2] == ["handlers", "cli"]  # (cli.main installs them again)
    assert "paper/nominal" in capsys.readouterr().out


def test_the_entry_point_ends_an_interruption_with_130_and_one_line(monkeypatch, capsys):
    def interrupted():
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:  # as a signal inside a dataclass's exec arrives
            raise RuntimeError("error calling __set_name__") from exc

    code, order = _entry(monkeypatch, interrupted)
    assert code == 130 and order == ["handlers", "cli", "exit 130"]
    assert capsys.readouterr().err == "teleobs: interrupted; nothing was written\n"


def test_the_entry_point_lets_any_other_error_through(monkeypatch):
    def broken():
        raise ValueError("a bug")

    with pytest.raises(ValueError, match="a bug"):
        _entry(monkeypatch, broken)
