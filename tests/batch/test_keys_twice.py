"""A key takes one value one way; sweeps take lists, normalised values and their overrides
from the start; every command's seeds and parallel memory are bounded; a pasted command
re-runs its run and nothing else; a resume sees an edited URDF (issue 29: 3-6, 9, 10, 18,
21, 22)."""

import csv
import hashlib
import importlib
import json
import shlex
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from cli_checks import one_error_line
from test_hostile_input import chain_urdf, urdf_scenario
from test_resume import _interrupted

from teleobs.batch.sweep import partial_dir
from teleobs.cli import main
from teleobs.scenarios import ScenarioError, load_scenario

JOBS = importlib.import_module("teleobs.batch.jobs")
SCENARIO_IO = importlib.import_module("teleobs.scenarios.io")
QUICK = ["--set", "duration=0.05", "--engine", "reference"]
SWEEP_ARGS = ["sweep", "paper/nominal", "--seeds", "1", "--jobs", "1", *QUICK]


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _refused(tmp_path, capsys, argv, *named):
    out = tmp_path / "out"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    one_error_line(err, *named)
    assert list(tmp_path.iterdir()) == []  # no output, no DIR.partial, no temporary


# -- item 5: one key, one value --------------------------------------------------------------


@pytest.mark.parametrize("given, named", [
    (["--observer", "nicosia", "--set", "observer=eaob"], ["observer", "'eaob'", "'nicosia'"]),
    (["--seed", "3", "--set", "seed=4"], ["seed = 4", "3"]),
    (["--set", "environment.stiffness=5", "--set", "environment.stiffness=8"],
     ["environment.stiffness = 8", "5"]),
    (["--set", "robot.q0=[0.1,0.2]", "--set", "robot={q0=[0.3,0.4]}"], ["robot.q0", "robot"]),
])
def test_run_refuses_a_key_given_twice_with_two_values(tmp_path, capsys, given, named):
    _refused(tmp_path, capsys, ["run", "paper/nominal", *QUICK, *given], *named)


def test_run_takes_a_key_given_twice_with_one_value(tmp_path):
    out = tmp_path / "r"
    assert main(["run", "paper/nominal", *QUICK, "--seed", "3", "--set", "seed=3",
                 "--out", str(out)]) == 0
    assert load_scenario(str(out / "scenario.toml")).seed == 3


@pytest.mark.parametrize("given, named", [
    # item 5: not one row with "grid": {}
    (["--observer", "nicosia", "--set", "observer=eaob", "--set", "observer=sta"],
     ["--observer nicosia", "--set observer"]),
    (["--observer", "nicosia", "--set", "observer=eaob"], ["observer", "'eaob'"]),
    (["--set", "seed=5"], ["--set seed = 5", "--seeds"]),  # item 6: not silently seeds 0 … N-1
    (["--set", "seed=5", "--set", "seed=6"], ["--set seed = 5, 6", "--seeds"]),  # item 10
    (["--set", "environment.stiffness=5", "--set", "environment.stiffness=5.0"],
     ["environment.stiffness = 5.0", "twice"]),
])
def test_sweep_refuses_a_key_given_two_ways_before_anything(tmp_path, capsys, given, named):
    _refused(tmp_path, capsys, [*SWEEP_ARGS, *given], *named)


# -- items 9, 18, 22: lists, overrides from the start, "1 process" ---------------------------


def test_a_sweep_takes_list_values(tmp_path):
    out = tmp_path / "s"
    assert main([*SWEEP_ARGS, "--set", "operator.amplitude=[1,1]", "--set",
                 "operator.amplitude=[2,1]", "--out", str(out)]) == 0
    assert [r["operator.amplitude"] for r in _rows(out / "runs.csv")] == ["[1.0, 1.0]",
                                                                         "[2.0, 1.0]"]
    record = json.loads((out / "sweep.json").read_text())
    assert record["grid"] == {"operator.amplitude": [[1.0, 1.0], [2.0, 1.0]]}
    assert record["workers"] == "1 process"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s"]


def _urdf_files(where: Path, urdf: str) -> Path:
    (where / "arm.urdf").write_text(chain_urdf(["revolute", "revolute"]))
    scenario = where / "arm.toml"
    scenario.write_text(urdf_scenario(urdf, 2))
    return scenario


def test_a_sweep_validates_its_file_with_the_overrides(tmp_path, capsys):
    """A file that `run` accepts only with its --set: the sweep accepts it too (the compiled
    engine's warm-up used to load the file without them, after DIR.partial was made)."""
    scenario = _urdf_files(tmp_path, "")  # robot.urdf comes from --set
    with pytest.raises(ScenarioError, match="exactly one of robot.name"):
        load_scenario(str(scenario))
    over = ["--set", f"robot.urdf={tmp_path / 'arm.urdf'}", "--set", "duration=0.05"]
    assert main(["run", str(scenario), *over, "--out", str(tmp_path / "r")]) == 0
    out = tmp_path / "s"
    assert main(["sweep", str(scenario), "--seeds", "1", "--jobs", "1", *over,
                 "--out", str(out)]) == 0, capsys.readouterr().err
    assert (out / "runs.csv").is_file() and not partial_dir(out).exists()


def test_resume_takes_2_and_2_0_as_the_same_value(tmp_path, monkeypatch, capsys):
    out = tmp_path / "s"
    args = ["sweep", "paper/nominal", "--seeds", "2", "--jobs", "1", *QUICK]
    _interrupted(monkeypatch, [*args, "--set", "environment.stiffness=5"], out, 1)
    capsys.readouterr()
    assert main([*args, "--set", "environment.stiffness=5.0", "--resume", "--out",
                 str(out)]) == 0, capsys.readouterr().err
    assert "1 kept from the interrupted sweep" in capsys.readouterr().out


# -- item 4: the URDF by content and by absolute path ------------------------------------------


def test_resume_after_the_urdf_changed_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    scenario = _urdf_files(tmp_path, "arm.urdf")  # relative to the working directory
    out = tmp_path / "s"
    args = ["sweep", str(scenario), "--seeds", "2", "--jobs", "1"]
    _interrupted(monkeypatch, args, out, 1)
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(urdf.read_text().replace('<mass value="1"/>', '<mass value="2"/>'))
    capsys.readouterr()
    assert main([*args, "--resume", "--out", str(out)]) == 2
    one_error_line(capsys.readouterr().err, f"robot.urdf = {str(urdf)!r} changed")
    assert len(list((partial_dir(out) / "runs").glob("*.json"))) == 1  # kept as it was


def test_scenario_toml_of_a_relative_urdf_reruns_from_elsewhere(tmp_path, monkeypatch):
    (tmp_path / "a").mkdir()
    monkeypatch.chdir(tmp_path / "a")
    scenario = _urdf_files(tmp_path / "a", "arm.urdf")
    assert main(["run", str(scenario), "--out", str(tmp_path / "r")]) == 0
    monkeypatch.chdir(tmp_path)
    again = load_scenario(str(tmp_path / "r" / "scenario.toml"))
    assert again.robot.urdf == str(tmp_path / "a" / "arm.urdf")


def test_scenario_toml_names_the_urdfs_content_and_refuses_an_edited_file(tmp_path, capsys):
    urdf = tmp_path / "arm.urdf"
    scenario = _urdf_files(tmp_path, str(urdf))
    assert main(["run", str(scenario), "--out", str(tmp_path / "r")]) == 0
    written = tomllib.loads((tmp_path / "r" / "scenario.toml").read_text())
    assert written["robot"]["urdf_sha256"] == hashlib.sha256(urdf.read_bytes()).hexdigest()
    # the same file again: the recorded scenario re-runs
    assert load_scenario(str(tmp_path / "r" / "scenario.toml")).robot.urdf == str(urdf)
    urdf.write_text(urdf.read_text().replace('<mass value="1"/>', '<mass value="2"/>', 1))
    capsys.readouterr()
    assert main(["run", str(tmp_path / "r" / "scenario.toml"), "--out",
                 str(tmp_path / "r2")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("teleobs: error: robot.urdf_sha256 = '"), err
    assert "the file changed since the scenario was written" in err[0]
    assert not (tmp_path / "r2").exists()


@pytest.mark.parametrize("changes, why", [
    ({"robot.urdf_sha256": "0" * 64}, "only with robot.urdf"),
    ({"robot.kind": "urdf", "robot.name": "ur5", "robot.urdf_sha256": "0" * 64},
     "only with robot.urdf"),
])
def test_a_urdf_hash_without_a_urdf_is_refused(changes, why):
    with pytest.raises(ScenarioError, match=why):
        load_scenario("paper/nominal" if "robot.kind" not in changes else "ur5/contact",
                      changes)


def test_a_urdf_hash_that_is_not_one_is_refused(tmp_path):
    scenario = _urdf_files(tmp_path, str(tmp_path / "arm.urdf"))
    with pytest.raises(ScenarioError, match=r"robot.urdf_sha256 = 'abc': not a SHA-256"):
        load_scenario(str(scenario), {"robot.urdf_sha256": "abc"})


# -- item 21: seeds of every command, memory × jobs ---------------------------------------------


@pytest.mark.parametrize("command", [["compare"], ["reproduce"]])
def test_every_commands_seeds_are_capped(tmp_path, capsys, command):
    _refused(tmp_path, capsys, [*command, "--seeds", "100000000"], "--seeds = 100000000",
             "100000")


def test_reproduce_counts_the_trajectories_it_keeps(tmp_path, capsys, monkeypatch):
    from teleobs.report import reproduce

    specs = reproduce.plan(10, 0.2)
    estimates = [SCENARIO_IO.estimate_run(load_scenario(
        s.preset, {**dict(s.changes), "observer": s.observer})) for s in specs]
    at_once = sum(sorted((e.memory_bytes for e in estimates), reverse=True)[:2])
    held = sum(e.output_bytes for s, e in zip(specs, estimates, strict=True)
               if s.keep_trajectory)
    # two runs at a time fit; with the kept trajectories they do not
    monkeypatch.setattr(SCENARIO_IO, "_physical_memory", lambda: at_once + held / 2)
    _refused(tmp_path, capsys, ["reproduce", "--seeds", "10", "--duration", "0.2", "--jobs",
                                "2"], "--seeds: the ", "trajectories, kept for the figures")


def test_memory_is_checked_for_the_runs_at_once(tmp_path, capsys, monkeypatch):
    one = SCENARIO_IO.estimate_run(load_scenario("paper/nominal", {"duration": 0.05}))
    # each run fits, two at once do not
    monkeypatch.setattr(SCENARIO_IO, "_physical_memory", lambda: 1.5 * one.memory_bytes)
    monkeypatch.setattr(JOBS, "available_cores", lambda: 4)
    _refused(tmp_path, capsys, ["sweep", "paper/nominal", "--seeds", "2", "--jobs", "2",
                                *QUICK], "--jobs 2: 2 runs at a time", "more than this machine")
    JOBS.check_memory([one.memory_bytes] * 2, 1)  # one at a time fits


def test_reproduce_names_the_duration_typed(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(SCENARIO_IO, "_physical_memory", lambda: 1e15)
    # 4000 s fits limits.max_samples; C2's run of twice that does not
    _refused(tmp_path, capsys, ["reproduce", "--duration", "4000"], "--duration = 4000",
             "paper/params", "2 ×")


# -- item 3: a pasted command ------------------------------------------------------------------


def test_a_pasted_command_reruns_its_run_and_nothing_else(tmp_path):
    name = "y;rm -rf x;echo $(touch pwned) it's `touch pwned2` & a b"
    out = tmp_path / "s"
    assert main([*SWEEP_ARGS, "--set", f"name={name}", "--out", str(out)]) == 0
    row = _rows(out / "runs.csv")[0]
    where = tmp_path / "paste"
    (where / "x").mkdir(parents=True)
    (where / "x" / "keep").write_text("decoy")
    shim = f"teleobs() {{ {shlex.quote(sys.executable)} -m teleobs \"$@\"; }}"
    proc = subprocess.run(["bash", "-c", f"{shim}\n{row['command']}"], cwd=where,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in where.iterdir()) == ["DIR", "x"]
    assert (where / "x" / "keep").read_text() == "decoy"
    assert load_scenario(str(where / "DIR" / "scenario.toml")).name == name
    metrics = json.loads((where / "DIR" / "metrics.json").read_text())
    assert metrics["status"] == row["status"]
    assert metrics["force_tracking_rms"]["second_half"][0] == float(
        row["force_tracking_rms.second_half.1"])
