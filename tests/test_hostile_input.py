"""Malformed input through the command line: every case exits 2 with one line naming the key
(or the file), no traceback, and no output written."""

import subprocess
import sys

import pytest

from teleobs.cli import main

GOOD = "paper/nominal"


def _file(text):
    return ("file", text)


def _set(*pairs):
    return ("set", pairs)


# (input, what the one-line message must name)
CASES = {
    # TOML syntax errors
    "toml: value missing": (_file("duration = \n"), "not valid TOML"),
    "toml: unclosed list": (_file("[robot]\nq0 = [0.0, 0.0\n"), "not valid TOML"),
    "toml: duplicate key": (_file("dt = 1e-3\ndt = 2e-3\n"), "not valid TOML"),
    "toml: bad table header": (_file("[robot\nq0 = [0.0, 0.0]\n"), "not valid TOML"),
    "toml: not utf-8": (("bytes", b"duration = 1.0 # \xff\xfe\n"), "cannot be read"),
    # wrong types
    "type: dt text": (_set("dt=fast"), "dt = 'fast'"),
    "type: seed float": (_set("seed=1.5"), "seed = 1.5"),
    "type: observer number": (_set("observer=3"), "observer = 3"),
    "type: q0 text": (_set("robot.q0=zero"), "robot.q0"),
    "type: gate text": (_set("eaob.gate=high"), "eaob.gate"),
    "type: dropout bool": (_set("sensor.dropout=true"), "sensor.dropout"),
    "type: section as value": (_file("robot = 3\n"), "robot = 3"),
    "type: value as section": (_file("[duration]\nx = 1\n"), "duration"),
    # wrong lengths
    "length: theta": (_set("robot.theta=[1.0]"), "robot.theta"),
    "length: q0": (_set("robot.q0=[0.0, 0.0, 0.0]"), "robot.q0"),
    "length: Q diagonal": (_set("eaob.master.Q=[1,1,1,1,1,1,1]"), "eaob.master.Q"),
    "length: R diagonal": (_set("eaob.slave.R=[1e-7,1e-7,1e-7]"), "eaob.slave.R"),
    "length: K_sp": (_set("controller.slave.K_sp=[400.0]"), "controller.slave.K_sp"),
    "length: ragged matrix": (_set("eaob.master.R=[[1e-7, 0.0], [0.0]]"), "eaob.master.R"),
    # NaN and inf
    "nan: dt": (_set("dt=nan"), "dt = nan"),
    "inf: duration": (_set("duration=inf"), "duration = inf"),
    "nan: amplitude": (_set("operator.amplitude=[1.0, nan]"), "operator.amplitude"),
    "inf: Q entry": (_set("eaob.slave.Q=[1,1,1,1,inf,1,1,1]"), "eaob.slave.Q"),
    "nan: noise variance": (_set("sensor.noise_variance=nan"), "sensor.noise_variance"),
    "inf: link length": (_set("robot.link_lengths=[1e400, 1.0]"), "robot.link_lengths"),
    # zero or negative periods and variances
    "zero dt": (_set("dt=0"), "dt = 0"),
    "negative dt": (_set("dt=-1e-3"), "dt = -0.001"),
    "zero duration": (_set("duration=0"), "duration = 0"),
    "negative noise variance": (_set("sensor.noise_variance=-1e-5"), "sensor.noise_variance"),
    "zero R": (_set("eaob.master.R=[0.0, 1e-7]"), "eaob.master.R"),
    "negative P0": (_set("eaob.slave.P0=[1,1,1,1,1,1,1,-1]"), "eaob.slave.P0"),
    "negative Q": (_set("eaob.master.Q=[1,1,1,1,-0.3,1,1,1]"), "eaob.master.Q"),
    "zero substeps": (_set("eaob.substeps=0"), "eaob.substeps"),
    # matrices
    "matrix: R not symmetric": (_set("eaob.master.R=[[1.0, 0.5], [0.0, 1.0]]"), "eaob.master.R"),
    "matrix: R indefinite": (_set("eaob.master.R=[[1.0, 2.0], [2.0, 1.0]]"), "eaob.master.R"),
    "matrix: P0 indefinite": (_set("eaob.slave.P0=" + str(
        [[1.0 if i == j else (2.0 if {i, j} == {0, 1} else 0.0) for j in range(8)]
         for i in range(8)])), "eaob.slave.P0"),
    "matrix: Q not square": (_set("eaob.master.Q=[[1.0, 0.0], [0.0, 1.0]]"), "eaob.master.Q"),
    # unknown keys and presets
    "unknown key": (_set("environment.stifness=3"), "environment.stiffness"),
    "unknown top-level key": (_file("seeds = 3\n"), "seeds"),
    "unknown section": (_file("[sensors]\nnoise_variance = 1e-5\n"), "sensors"),
    "unknown preset": (("preset", "paper/nominl"), "paper/nominl"),
    "missing file": (("preset", "no/such/file.toml"), "no/such/file.toml"),
    "malformed --set": (_set("duration"), "duration"),
    # absurd sizes
    "absurd duration": (_set("duration=1e9"), "duration"),
    "absurd substeps": (_set("plant.substeps=1000000000000"), "plant.substeps"),
    "absurd seed": (_set("seed=100000000000000000000"), "seed"),
    # faults, gate and limits
    "dropout of one": (_set("sensor.dropout=1.0"), "sensor.dropout"),
    "negative dropout": (_set("sensor.dropout=-0.1"), "sensor.dropout"),
    "outlier probability above one": (_set("sensor.outlier_probability=2"),
                                      "sensor.outlier_probability"),
    "outliers without noise": (_set("sensor.outlier_probability=0.01"),
                               "sensor.outlier_probability"),
    "negative resolution": (_set("sensor.resolution=-1e-4"), "sensor.resolution"),
    "zero outlier scale": (_set("sensor.outlier_scale=0"), "sensor.outlier_scale"),
    "gate zero": (_set("eaob.gate=0"), "eaob.gate"),
    "gate above one": (_set("eaob.gate=1.5"), "eaob.gate"),
    "zero failed samples": (_set("limits.max_failed_samples=0"), "limits.max_failed_samples"),
    "negative settle tolerance": (_set("limits.settle_tolerance=-1"), "limits.settle_tolerance"),
    "negative damping": (_set("nicosia.damping=-0.05"), "nicosia.damping"),
}


def _argv(case, tmp_path):
    kind, payload = case
    out = tmp_path / "out"
    if kind == "set":
        sets = [a for pair in payload for a in ("--set", pair)]
        return ["run", GOOD, *sets, "--out", str(out)], out
    if kind == "preset":
        return ["run", payload, "--out", str(out)], out
    path = tmp_path / "bad.toml"
    if kind == "bytes":
        path.write_bytes(payload)
    else:
        path.write_text(payload)
    return ["run", str(path), "--out", str(out)], out


def test_the_battery_is_at_least_forty_cases():
    assert len(CASES) >= 40


@pytest.mark.parametrize("name", list(CASES))
def test_malformed_input_is_rejected_cleanly(name, tmp_path, capsys):
    case, named = CASES[name]
    argv, out = _argv(case, tmp_path)
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("teleobs: error: ")
    assert named in lines[0]
    assert "Traceback" not in captured.err and captured.out == ""
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name != "bad.toml"] == []


@pytest.mark.parametrize("name", ["toml: duplicate key", "nan: dt", "matrix: R indefinite"])
def test_malformed_input_in_a_real_process(name, tmp_path):
    argv, out = _argv(CASES[name][0], tmp_path)
    proc = subprocess.run([sys.executable, "-m", "teleobs.cli", *argv], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
    assert not out.exists()
