"""The comparison's plan, tables and verdict: the numbers the page states come from the rows,
the tables do not depend on the worker count, and the command line writes every file."""

import csv
import math

import pytest

from teleobs.batch.stats import summarise
from teleobs.cli import main
from teleobs.compare import page, study
from teleobs.report import style
from teleobs.scenarios import load_scenario


def _row(case, observer, rmse, bias=math.nan, tuning_="matched", loop="open", max_abs=0.0):
    return {"case": case, "loop": loop, "observer": observer, "tuning": tuning_, "scale": 1.0,
            "t50_ms": 50.0, "overshoot_pct": 0.0, "bias_N": bias, "drift_N": 0.0,
            "error_N": bias, "scale_master": math.nan, "rmse_N": rmse,
            "rmse_ci_N": 0.1, "noise_std_N": math.nan, "noise_std_ci_N": math.nan,
            "rmse_master_N": math.nan, "rmse_master_ci_N": math.nan, "max_abs_N": max_abs,
            "runs": 3, "engine": "reference", "status": "ok"}


def test_the_verdict_names_the_best_rival_with_the_ratio():
    rows = [_row("step", "eaob", 2.0), _row("step", "eso", 1.0), _row("step", "sta", 4.0),
            _row("step", "eaob", 0.1, tuning_="published"),  # not at matched delay: ignored
            _row("sine", "eaob", 1.0), _row("sine", "eso", 1.15),  # intervals overlap: a tie
            _row("inertia", "eaob", 1.0, bias=0.05), _row("inertia", "eso", 3.0, bias=0.5),
            _row("inertia", "sta", 0.5, bias=0.01),
            _row("paper/both", "eaob", math.nan, loop="closed"),
            _row("paper/both", "nicosia", 2.5, loop="closed"),
            _row("paper/nominal", "eaob", 2.0, loop="closed"),
            _row("paper/nominal", "eso", 1.0, loop="closed")]
    rows[8]["status"] = "diverged 3/10"  # sta's inertia runs: its RMSE is of survivors
    rows[9]["status"] = "diverged 1/1"
    rows[12]["status"] = "diverged 1/1 (from 0.05 s)"
    rows[12]["rmse_N"] = math.nan
    front = [{"observer": "eaob", "t50_ms": 49.0, "noise_std_N": 3.0, "bias_N": 0.0},
             {"observer": "eaob", "t50_ms": 80.0, "noise_std_N": 1.0, "bias_N": 0.0},
             {"observer": "eso", "t50_ms": 51.0, "noise_std_N": 2.0, "bias_N": 1e-8},
             # too far from 50 ms to stand for it: not the rival, however quiet
             {"observer": "sta", "t50_ms": 121.0, "noise_std_N": 0.1, "bias_N": 2.4}]
    v = page.verdict(rows, front)
    assert v["losses"][0] == ("step: RMSE 2 ± 0.1 N against eso's 1 ± 0.1 N, the best of "
                              "the others (2.00×)")
    assert v["ties"] == ["sine: RMSE 1 ± 0.1 N against eso's 1.15 ± 0.1 N, the best of the "
                         "others (0.87×)"]
    assert v["wins"][0] == ("inertia: RMSE 1 ± 0.1 N against eso's 3 ± 0.1 N, the best of "
                            "the others (0.33×); not ranked: sta (diverged 3/10)")
    assert "paper/both: eaob diverged 1/1; best nicosia 2.5 N" in v["losses"]
    assert ("paper/nominal: RMSE 2 N, the only one ranked; not ranked: eso (diverged "
            "1/1 (from 0.05 s))") in v["wins"]
    # the settled error under the wrong inertia: sta's 0.01 N is of a run that diverged
    assert ("noise-free error under a 20% inertia error (settled RMS): 0.05 N against eso's "
            "0.5 N") in v["wins"]
    # the front point nearest 50 ms, not the quietest
    assert v["losses"][-1].startswith("noise at t50 ≈ 49 ms: std 3 N against eso's 2 N")
    assert page.verdict(rows, front, tuning_="published")["wins"] == []


def test_unmatched_rows_are_not_ranked_at_matched_delay_and_drifting_ones_are_shown():
    rows = [_row("step", "eaob", 1.0), _row("step", "eso", 0.5), _row("step", "sta", 3.0)]
    rows[1]["status"] = "ok; slave not matched"
    rows[0]["status"] = "drifting"
    v = page.verdict(rows, [])
    assert v["wins"] == ["step: RMSE 1 ± 0.1 N (drifting) against sta's 3 ± 0.1 N, the best "
                         "of the others (0.33×); not ranked: eso (ok; slave not matched)"]
    # as published nothing is calibrated: eso is ranked
    rows = [{**r, "tuning": "published"} for r in rows]
    assert page.verdict(rows, [], tuning_="published")["losses"][0].startswith(
        "step: RMSE 1 ± 0.1 N (drifting) against eso's 0.5 ± 0.1 N (ok; slave not matched)")


def test_presets_that_share_an_arm_and_tuning_share_a_calibration():
    """Nicosia's gains are the same in the four paper presets and on both sides: one key; the
    EAOB's differ between paper/nominal and paper/noise and between its sides."""
    keys = {study.calibration_key("nicosia", p, side) for p in study.CLOSED[:4]
            for side in ("master", "slave")}
    assert len(keys) == 1
    assert study.calibration_key("nicosia", "panda/payload", "slave") not in keys
    eaob = {study.calibration_key("eaob", p, side) for p in ("paper/nominal", "paper/noise")
            for side in ("master", "slave")}
    assert len(eaob) == 4
    # the momentum observer's velocity source is part of what it reads
    assert study._reads("momentum", load_scenario("paper/noise")) == ("momentum", "eso")


def test_accuracy_flags_what_misses_the_bounds():
    rows = [_row("step", "eso", 1.0, bias=0.001), _row("step", "nicosia", 1.0, bias=0.77),
            _row("zero", "eaob-ukf", 1.0, max_abs=0.5), _row("zero", "eso", 1.0, max_abs=3e-5)]
    text = page.accuracy(rows)
    assert text[0].endswith("below 0.02 N") and "NOT" not in text[0]
    assert "NOT below 0.02 N" in text[1]
    assert "NOT below 0.001 N" in text[2] and "NOT" not in text[3]


def test_seeds_only_where_there_are_random_draws():
    assert not study.random_draws(load_scenario("paper/nominal"))
    assert study.random_draws(load_scenario("paper/noise"))
    assert not study.random_draws(load_scenario("panda/payload"))


def test_the_plan_refuses_bad_requests():
    with pytest.raises(ValueError, match="'kalman' is not an observer"):
        study.plan(observers=["kalman"])
    with pytest.raises(ValueError, match="at least 2"):
        study.plan(seeds=1)
    with pytest.raises(ValueError, match="'eso' is named twice"):
        study.plan(observers=["eso", "momentum", "eso"])


@pytest.mark.slow
def test_the_tables_do_not_depend_on_the_workers_and_hold_the_runs_numbers():
    p = study.Plan(observers=("nicosia",), open_cases=("step",),
                   closed_cases=("paper/noise",), seeds=3, closed_duration=0.5, front=False)
    one, two = study.run(p, jobs=1), study.run(p, jobs=2)
    t1, t2 = study.tables(one), study.tables(two)
    assert repr(t1) == repr(t2)
    rows = t1[0]
    assert [(r["case"], r["tuning"]) for r in rows] == [
        ("step", "published"), ("step", "matched"), ("paper/noise", "published"),
        ("paper/noise", "matched")]
    assert rows[2]["runs"] == 3 and rows[0]["runs"] == 4
    assert abs(rows[1]["t50_ms"] - 50.0) < 0.5
    # a row's mean and interval are those of its runs (nicosia as published completes)
    runs = [r for r in one["closed"] if r["tuning"] == "published"]
    assert len({r["rmse"] for r in runs}) == 3  # three seeds, three runs
    s = summarise([{"x": [r["rmse"]]} for r in runs], "x")
    assert rows[2]["rmse_N"] == s.mean[0] and rows[2]["rmse_ci_N"] == s.half_width[0] > 0
    o = next(r for r in one["open"] if r["tuning"] == "matched")
    assert rows[1]["rmse_N"] == pytest.approx(sum(o["rmse"]) / 3, rel=1e-12)
    # matched closed loop: each side's gains at the calibrated factor of the preset's own
    cal = one["calibrations"][("nicosia", "paper/noise", "slave")]
    sc = load_scenario("paper/noise")
    over = one["overrides"][("nicosia", "paper/noise", "matched")]
    assert over["nicosia.slave.K1"] == pytest.approx([k * cal.scale for k in sc.nicosia.slave.K1])
    assert over["nicosia.slave.K2"] == pytest.approx(
        [k * cal.scale ** 2 for k in sc.nicosia.slave.K2])


@pytest.mark.slow
def test_compare_writes_every_file_and_refuses_to_overwrite(tmp_path, capsys, monkeypatch):
    out = tmp_path / "cmp"
    results = []  # what the study ran, for the --force below
    real = study.run
    monkeypatch.setattr(study, "run", lambda *a, **k: results.append(real(*a, **k)) or
                        results[-1])
    assert main(["compare", "--quick", "--observers", "eso,momentum", "--out", str(out)]) == 0
    assert len(results) == 1
    said = capsys.readouterr().out
    assert "eso       paper/noise    slave  factor" in said and "(matched)" in said
    assert "the EAOB was not among the observers" in said
    for name in ("compare.csv", "compare.md", "compare.html", "calibration.csv", "front.csv",
                 *(f"front.{ext}" for ext in style.FORMATS)):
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
    assert {(c["observer"], c["preset"]) for c in cal} == {
        (o, p) for o in ("eso", "momentum") for p in ("paper/noise", *study.CLOSED)}
    assert all(c["matched"] == "True" and abs(float(c["t50_ms"]) - 50) < 1 for c in cal)
    html = (out / "compare.html").read_text()
    assert "Where the EAOB wins" in html and "noise–delay front" in html
    before = (out / "compare.csv").read_bytes()
    assert main(["compare", "--quick", "--observers", "eso", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert (out / "compare.csv").read_bytes() == before
    # --force replaces a compare's own output: the same command again, its runs taken from
    # the first (that they give the same tables is test_the_tables_do_not_depend_on_the_workers'
    # check), its files written anew
    monkeypatch.setattr(study, "run", lambda *args, **kwargs: results[0])
    (out / "compare.md").write_text("stale")
    assert main(["compare", "--quick", "--observers", "eso,momentum", "--out", str(out),
                 "--force"]) == 0
    assert (out / "compare.csv").read_bytes() == before
    assert (out / "compare.md").read_text() != "stale"


@pytest.mark.parametrize("args, message", [
    (["--observers", "eso,kalman"], "--observers: 'kalman' is not an observer"),
    (["--observers", ","], "names no observer"),
    (["--seeds", "1"], "--seeds = 1: at least 2"),
    (["--observers", "eso,eso"], "'eso' is named twice"),
])
def test_bad_requests_are_one_line_errors(tmp_path, capsys, args, message):
    out = tmp_path / "x"
    assert main(["compare", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
