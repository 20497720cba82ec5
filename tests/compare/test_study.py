"""The comparison's plan, tables and verdict: the numbers the page states come from the rows,
the tables do not depend on the worker count, and the command line writes every file."""

import csv
import math

import pytest

from teleobs.cli import main
from teleobs.compare import page, study, tuning
from teleobs.scenarios import load_scenario


def _row(case, observer, rmse, bias=math.nan, tuning_="matched", loop="open", max_abs=0.0):
    return {"case": case, "loop": loop, "observer": observer, "tuning": tuning_, "scale": 1.0,
            "t50_ms": 50.0, "overshoot_pct": 0.0, "bias_N": bias, "rmse_N": rmse,
            "rmse_ci_N": 0.1, "noise_std_N": math.nan, "noise_std_ci_N": math.nan,
            "rmse_master_N": math.nan, "rmse_master_ci_N": math.nan, "max_abs_N": max_abs,
            "runs": 3, "engine": "reference", "status": "ok"}


def test_the_verdict_names_the_best_rival_with_the_ratio():
    rows = [_row("step", "eaob", 2.0), _row("step", "eso", 1.0), _row("step", "sta", 4.0),
            _row("step", "eaob", 0.1, tuning_="published"),  # not at matched delay: ignored
            _row("inertia", "eaob", 1.0, bias=0.05), _row("inertia", "eso", 3.0, bias=0.5),
            _row("paper/both", "eaob", math.nan, loop="closed"),
            _row("paper/both", "nicosia", 2.5, loop="closed")]
    rows[6]["status"] = "diverged 1/1"
    front = [{"observer": "eaob", "t50_ms": 49.0, "noise_std_N": 3.0},
             {"observer": "eaob", "t50_ms": 80.0, "noise_std_N": 1.0},
             {"observer": "eso", "t50_ms": 51.0, "noise_std_N": 2.0}]
    v = page.verdict(rows, front)
    assert v["losses"][0] == ("step: RMSE 2 N against eso's 1 N, the best of the others "
                              "(2.00×)")
    assert v["wins"][0].startswith("inertia: RMSE 1 N against eso's 3 N")
    assert "paper/both: no RMSE (diverged 1/1); best nicosia 2.5 N" in v["losses"]
    assert "bias under a 20% inertia error: 0.05 N against eso's 0.5 N" in v["wins"]
    # the front point nearest 50 ms, not the quietest
    assert v["losses"][-1].startswith("noise at t50 ≈ 49 ms: std 3 N against eso's 2 N")


def test_accuracy_flags_what_misses_the_bounds():
    rows = [_row("step", "eso", 1.0, bias=0.001), _row("step", "nicosia", 1.0, bias=0.77),
            _row("zero", "eaob-ukf", 1.0, max_abs=0.5), _row("zero", "eso", 1.0, max_abs=3e-5)]
    text = page.accuracy(rows)
    assert text[0].endswith("below 0.02 N") and "NOT" not in text[0]
    assert "NOT below 0.02 N" in text[1]
    assert "NOT below 0.001 N" in text[2] and "NOT" not in text[3]


def test_front_factors_aim_at_the_front_t50s_from_the_two_tunings():
    """t50 ∝ s^−γ: with the published t50 at s = 1 and 50 ms at s_m, γ = log(t_p/t_m)/log s_m
    and the factors give t50 = r × 50 ms on that power law."""
    cal = tuning.Calibration("x", 16.0, 0.05, 5)
    scales = study.front_scales(cal, {"t50": 0.2})  # γ = log 4 / log 16 = 1/2
    for r, s in zip(study.FRONT, scales, strict=True):
        assert 0.2 * s ** -0.5 == pytest.approx(r * 0.05, rel=1e-12)
    assert study.front_scales(tuning.Calibration("x", 1.0, 0.05, 1), {"t50": 0.05}) == \
        pytest.approx(list(1.0 / r for r in study.FRONT))


def test_seeds_only_where_there_are_random_draws():
    assert not study.random_draws(load_scenario("paper/nominal"))
    assert study.random_draws(load_scenario("paper/noise"))
    assert not study.random_draws(load_scenario("panda/payload"))


def test_the_plan_refuses_bad_requests():
    with pytest.raises(ValueError, match="'kalman' is not an observer"):
        study.plan(observers=["kalman"])
    with pytest.raises(ValueError, match="at least 2"):
        study.plan(seeds=1)


def test_the_tables_do_not_depend_on_the_workers():
    p = study.Plan(observers=("eso",), open_cases=("step",), closed_cases=("paper/noise",),
                   seeds=2, closed_duration=0.3, front=False)
    one, two = study.run(p, jobs=1), study.run(p, jobs=2)
    t1, t2 = study.tables(one), study.tables(two)
    assert repr(t1) == repr(t2)
    rows = t1[0]
    assert [(r["case"], r["tuning"]) for r in rows] == [
        ("step", "published"), ("step", "matched"), ("paper/noise", "published"),
        ("paper/noise", "matched")]
    assert rows[2]["runs"] == 2 and rows[0]["runs"] == 3
    assert abs(rows[1]["t50_ms"] - 50.0) < 0.5


@pytest.mark.slow
def test_compare_writes_every_file_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--quick", "--observers", "eso,momentum", "--out", str(out)]) == 0
    said = capsys.readouterr().out
    assert "eso       factor" in said and "(matched)" in said
    for name in ("compare.csv", "compare.md", "compare.html", "calibration.csv", "front.csv",
                 "front.png", "front.pdf"):
        assert (out / name).stat().st_size > 0, name
    rows = list(csv.DictReader((out / "compare.csv").open()))
    assert len(rows) == (4 + 5) * 2 * 2
    assert {r["observer"] for r in rows} == {"eso", "momentum"}
    front = list(csv.DictReader((out / "front.csv").open()))
    assert len(front) == 2 * len(study.FRONT)
    for obs in ("eso", "momentum"):
        t50s = [float(r["t50_ms"]) for r in front if r["observer"] == obs]
        assert t50s == sorted(t50s, reverse=True)  # a larger factor is faster
        assert min(t50s) < 30 and max(t50s) > 150
    cal = list(csv.DictReader((out / "calibration.csv").open()))
    assert all(c["matched"] == "True" and abs(float(c["t50_ms"]) - 50) < 1 for c in cal)
    html = (out / "compare.html").read_text()
    assert "Where the EAOB wins" in html and "noise–delay front" in html
    before = (out / "compare.csv").read_bytes()
    assert main(["compare", "--quick", "--observers", "eso", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert (out / "compare.csv").read_bytes() == before


@pytest.mark.parametrize("args, message", [
    (["--observers", "eso,kalman"], "--observers: 'kalman' is not an observer"),
    (["--observers", ","], "names no observer"),
    (["--seeds", "1"], "--seeds = 1: at least 2"),
])
def test_bad_requests_are_one_line_errors(tmp_path, capsys, args, message):
    out = tmp_path / "x"
    assert main(["compare", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
