"""`teleobs sweep` and `teleobs bench` as a user runs them (short runs; nothing is timed)."""

import csv
import json

import numpy as np
import pytest

from teleobs.bench import run as bench_run
from teleobs.cli import main

ARGS = ["sweep", "paper/noise", "--seeds", "3", "--set", "duration=0.1",
        "--set", "environment.stiffness=5", "--set", "environment.stiffness=8"]


def _rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_sweep_writes_one_row_per_run_and_a_summary(tmp_path):
    out = tmp_path / "s"
    assert main([*ARGS, "--jobs", "2", "--out", str(out)]) == 0
    runs = _rows(out / "runs.csv")
    assert len(runs) == 6
    assert sorted({r["seed"] for r in runs}) == ["0", "1", "2"]
    # as the scenario holds them (a float key)
    assert {r["environment.stiffness"] for r in runs} == {"5.0", "8.0"}
    assert all("--seed" in r["command"] and "environment.stiffness" in r["command"]
               for r in runs)
    summary = _rows(out / "summary.csv")
    assert len(summary) == 2
    col = "f_e_estimation_rms.second_half.1"
    for point in summary:
        vals = [float(r[col]) for r in runs if r["point"] == point["point"]]
        assert np.isclose(float(point[col + ".mean"]), np.mean(vals))
        assert float(point[col + ".ci95"]) > 0
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["grid"] == {"environment.stiffness": [5, 8]} and meta["runs"] == 6


def test_sweep_results_do_not_depend_on_jobs(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main([*ARGS, "--jobs", "1", "--out", str(a)]) == 0
    assert main([*ARGS, "--jobs", "2", "--out", str(b)]) == 0
    assert (a / "runs.csv").read_text() == (b / "runs.csv").read_text()
    assert (a / "summary.csv").read_text() == (b / "summary.csv").read_text()


def test_sweep_bad_grid_value_is_rejected_before_any_run(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["sweep", "paper/noise", "--seeds", "2", "--set", "environment.stiffness=5",
                 "--set", "environment.stiffness=-1", "--out", str(out)]) == 2
    assert "environment.stiffness = -1" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.slow
def test_bench_reports_every_figure_by_name():
    results = bench_run(quick=True)
    names = ["eaob_step_us", "filterpy_ekf_step_us", "eaob_vs_filterpy", "closed_loop_step_us",
             "realtime_factor", "observer_step_p50_us", "observer_step_p99_us",
             "observer_step_p999_us", "observer_step_max_us", "sweep_runs_per_s",
             "eaob_step_us_panda", "eaob_step_us_panda_dense", "panda_dense_vs_kernels",
             "closed_loop_step_us_channel", "channel_vs_ideal", "eso_step_us", "eso_vs_eaob",
             "momentum_step_us", "momentum_vs_eaob", "sta_step_us", "sta_vs_eaob"]
    for name in names:
        assert name in results
        value = results[name]
        if name in ("filterpy_ekf_step_us", "eaob_vs_filterpy") and value is None:
            continue  # filterpy is the optional `bench` extra
        assert np.isfinite(value) and value > 0, name
    p = [results[f"observer_step_{q}_us"] for q in ("p50", "p99", "p999", "max")]
    assert p == sorted(p)


def test_bench_json(tmp_path, capsys):
    path = tmp_path / "b.json"
    assert main(["bench", "--quick", "--json", str(path)]) == 0
    assert "eaob_step_us" in capsys.readouterr().out
    assert "closed_loop_step_us" in json.loads(path.read_text())


def test_sweep_tables_show_text_bare_and_count_in_words(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["sweep", "paper/nominal", "--seeds", "1", "--set", "duration=0.05",
                 "--set", "observer=eaob", "--set", "observer=nicosia", "--engine",
                 "reference", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("2 runs (2 grid points × 1 seed) in ")
    rows = (out / "summary.md").read_text().splitlines()[2:]
    assert [row.split(" | ")[1] for row in rows] == ["eaob", "nicosia"]
    assert all("--engine reference" in r["command"] for r in _rows(out / "runs.csv"))
