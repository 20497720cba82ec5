"""The command line as a user runs it (in-process through `main`, and once as a subprocess)."""

import json
import subprocess
import sys

import numpy as np

from teleobs.cli import main
from teleobs.simulation import SIGNALS, Trajectory

SHORT = ["--set", "duration=0.05"]


def test_list_prints_one_line_per_preset(capsys):
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split()[0] for line in lines] == ["panda/payload", "paper/both", "paper/noise",
                                                   "paper/nominal", "paper/params",
                                                   "ur5/contact"]


def test_keys_prints_every_key(capsys):
    assert main(["keys"]) == 0
    out = capsys.readouterr().out
    for key in ("`duration`", "`environment.stiffness`", "`eaob.slave.Q`", "`model.theta_scale`"):
        assert key in out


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
