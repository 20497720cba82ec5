"""The metrics table of `teleobs reproduce` from real (short) runs: a row per preset ×
observer whose numbers are the mean over the seeds of each run's own metrics, with the 95%
interval, and "–" for a θ̂ the observer does not estimate (the fast lane's check of
`report/tables.py`; the whole study is `test_reproduce.py`'s)."""

import numpy as np
import pytest
from scipy import stats

from teleobs import load_scenario, simulate
from teleobs.metrics import ERRORS, compute_metrics
from teleobs.report.tables import metrics_markdown, metrics_rows, study_markdown

SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def groups():
    out = {}
    for pid, seeds in (("paper/noise", SEEDS), ("paper/nominal", (0,))):
        for obs in ("eaob", "nicosia"):
            out[pid, obs] = [compute_metrics(simulate(load_scenario(
                pid, {"observer": obs, "duration": 0.3, "seed": seed}))) for seed in seeds]
    return out


def test_a_row_is_the_mean_over_seeds_of_each_runs_metrics(groups):
    rows = {(r["preset"], r["observer"]): r for r in metrics_rows(groups)}
    assert set(rows) == set(groups)
    for key, runs in groups.items():
        row = rows[key]
        assert row["seeds"] == len(runs)
        for name in ERRORS:
            for window in ("whole", "second_half"):
                values = np.array([m[name][window] for m in runs])
                for i in (1, 2):
                    got = row[f"{name}.{window}.{i}"]
                    assert got == pytest.approx(values[:, i - 1].mean(), rel=1e-12)
                    if window == "whole":
                        continue
                    half = row[f"{name}.{window}.{i}.ci95"]
                    if len(runs) > 1:  # Student-t, n − 1 degrees of freedom
                        want = (stats.t.ppf(0.975, len(runs) - 1)
                                * values[:, i - 1].std(ddof=1) / np.sqrt(len(runs)))
                        assert half == pytest.approx(want, rel=1e-12) and half > 0
                    else:
                        assert half == 0.0
        for side in ("m", "s"):
            theta = [row[f"final_theta_{side}_hat.{i}"] for i in (1, 2)]
            if key[1] == "eaob":
                want = np.mean([m[f"final_theta_{side}_hat"] for m in runs], axis=0)
                assert theta == pytest.approx(want.tolist(), rel=1e-12)
            else:
                assert theta == [None, None]  # Nicosia's θ is the nominal one, not an estimate


def _cell(row, name, scale=1.0, ci=True):
    """What the table should say of ``name``'s two axes (written here from the row)."""
    parts = []
    for i in (1, 2):
        v = row[f"{name}.{i}"]
        if v is None:
            parts.append("–")
            continue
        h = row.get(f"{name}.{i}.ci95") if ci else None
        parts.append(f"{v * scale:.3g}" + (f" ± {h * scale:.2g}" if h and row["seeds"] > 1
                                           else ""))
    return ", ".join(parts)


def test_the_markdown_states_the_rows_numbers(groups):
    rows = metrics_rows(groups)
    md = metrics_markdown(rows).splitlines()
    assert len(md) == 2 + len(rows)
    for line, row in zip(md[2:], rows, strict=True):
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells == [
            row["preset"], row["observer"], str(row["seeds"]), row["status"],
            _cell(row, "force_tracking_rms.second_half"),
            _cell(row, "f_h_estimation_rms.second_half"),
            _cell(row, "f_e_estimation_rms.second_half"),
            _cell(row, "position_tracking_rms.second_half", 1e3),  # mm
            _cell(row, "final_theta_m_hat", ci=False), _cell(row, "final_theta_s_hat", ci=False)]
        if row["seeds"] > 1:
            assert " ± " in cells[4]
        assert (cells[-1] == "–, –") is (row["observer"] == "nicosia")


def test_the_study_table_takes_the_worse_axis(groups):
    m = groups["paper/nominal", "eaob"][0]
    line = study_markdown([("paper/nominal", "eaob", "cd-ekf", 1e-3, m)]).splitlines()[-1]
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[3] == "1" and cells[4] == m["status"]
    assert cells[5] == f"{max(m['force_tracking_rms']['second_half']):.3g}"
