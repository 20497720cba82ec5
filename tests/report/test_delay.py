"""The delay study of `teleobs reproduce` (report.delay) on a small grid of short runs."""

import csv
import math
import re

import pytest

from teleobs.report import delay, style


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    d = tmp_path_factory.mktemp("delay")
    summary = delay.study(d, jobs=2, seeds=2, delays=(0, 50), losses=(0,),
                          duration=1.5)
    return d, summary


def test_cells_and_overrides():
    assert len(delay.cells()) == 7 * 4 * 3
    assert delay.cells((0, 5), (1,), ("wave",)) == [(0.0, 1.0, "wave"), (5.0, 1.0, "wave")]
    ov = delay.overrides(25, 5, "wave")
    assert ov["channel.delay"] == 0.025 and ov["channel.loss"] == 0.05
    assert ov["channel.profile"] == "ideal" and ov["channel.loss_model"] == "bernoulli"
    assert ov["channel.wave_impedance"] == [0.05, 0.05] and ov["channel.missing"] == "zero"
    assert "channel.wave_impedance" not in delay.overrides(25, 5, "tdpa")


def test_csv_columns(small):
    d, summary = small
    with (d / "runs.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == delay.RUN_COLUMNS
    assert len(rows) == 2 * 1 * 3 * 2
    assert {r["method"] for r in rows} == set(delay.METHODS)
    assert {int(r["seed"]) for r in rows} == {0, 1}
    for r in rows:
        assert r["status"] in ("ok", "unsettled", "diverged")
        assert r["stable"] in ("True", "False")
        assert float(r["sim_time"]) > 0
    with (d / "summary.csv").open() as f:
        cells = list(csv.DictReader(f))
    assert tuple(cells[0]) == delay.SUMMARY_COLUMNS
    assert len(cells) == len(summary) == 6
    runs = delay.read_runs(d)
    # the summary is the aggregation of the runs
    again = delay.summarise(runs)
    assert len(again) == len(summary)
    for a, b in zip(again, summary, strict=True):
        assert a.keys() == b.keys()
        for key in a:
            if isinstance(b[key], float):
                assert a[key] == pytest.approx(b[key], nan_ok=True), key
            else:
                assert a[key] == b[key], key


def _run(status="ok", stable=True, **kw):
    row = {"delay_ms": 5.0, "loss_pct": 0.0, "method": "tdpa", "seed": 0, "status": status,
           "stable": stable, "force_error": 1.0, "drift": 0.01, "e_channel_min": -0.5,
           "sim_time": 12.0, "seconds": 0.3}
    return {**row, **kw}


def test_share_stable_follows_the_runs():
    runs = [_run(seed=s) for s in range(4)]
    (cell,) = delay.summarise(runs)
    assert cell["share_stable"] == 1.0 and cell["stable_runs"] == 4 and cell["runs"] == 4
    runs[1] = _run(seed=1, status="diverged", stable=False, e_channel_min=-2.0)
    runs[2] = _run(seed=2, status="unsettled", stable=False, force_error=3.0)
    (cell,) = delay.summarise(runs)
    assert cell["share_stable"] == 0.5 and cell["diverged_runs"] == 1
    assert cell["force_error_mean"] == pytest.approx(1.5)
    assert cell["e_channel_min"] == -2.0
    # a "stable" flag on a diverged run does not count
    runs[3] = _run(seed=3, status="diverged", stable=True)
    assert delay.summarise(runs)[0]["share_stable"] == 0.25
    # NaNs (a run with no samples) are left out of the means
    runs[0] = _run(seed=0, force_error=math.nan)
    assert math.isfinite(delay.summarise(runs)[0]["force_error_mean"])


def test_figures_and_section(small):
    d, summary = small
    pngs = delay.figures(d, summary, delay.read_runs(d))
    for p in pngs:
        assert p.is_file() and p.stat().st_size > 1000
        assert all(p.with_suffix(f".{ext}").is_file() for ext in style.FORMATS)
    sec = delay.section(d.parent, d, summary, 2, 1.5)
    assert sec.id == "delay" and sec.title == "Beyond the paper: delay"
    text = sec.content
    assert "check_oscillation" in text and "1%" in text
    for m in delay.METHODS:
        f = delay.method_facts(summary, m)
        assert f"<b>{m}</b>: stable in {f['stable_cells']} of {f['cells']} cells" in text
        assert f"{f['stable_runs']} of {f['runs']} runs" in text
    total = sum(r["stable_runs"] for r in summary)
    assert f"Overall {total} of 12 runs are stable" in text
    assert text.count("data:image/png;base64,") == 2
    assert re.search(r'<table id="delay-table">', text)


def test_section_text_follows_the_numbers():
    runs = [_run(method=m, seed=s, delay_ms=dl, drift=0.2 if m == "wave" else 0.01)
            for m in ("none", "wave") for dl in (0.0, 50.0) for s in range(2)]
    runs[0] = _run(method="none", seed=0, delay_ms=0.0, drift=0.01, status="diverged",
                   stable=False)
    summary = delay.summarise(runs)
    text = delay._paragraph(summary)
    assert "<b>none</b>: stable in 1 of 2 cells" in text
    assert "<b>wave</b>: stable in 2 of 2 cells" in text
    assert "contact is lost" in text and "stable cells of wave:" in text
    assert "stable cells of none" not in text
