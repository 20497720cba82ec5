"""Summaries over seeds and the claim logic, on synthetic metrics with known answers."""

import numpy as np
import pytest
from scipy import stats

from teleobs.batch.stats import summarise
from teleobs.report.claims import evaluate


def test_mean_and_student_t_interval():
    runs = [{"x": {"w": [1.0, 10.0]}}, {"x": {"w": [2.0, 20.0]}}, {"x": {"w": [3.0, 30.0]}}]
    s = summarise(runs, "x.w")
    assert s.mean == [2.0, 20.0] and s.n == 3 and s.missing == 0
    half = stats.t.ppf(0.975, 2) * 1.0 / np.sqrt(3)
    np.testing.assert_allclose(s.half_width, [half, 10 * half])
    assert "±" in s.text("N")


def test_missing_values_are_counted_not_averaged():
    runs = [{"x": {"w": [1.0, 1.0]}}, {"x": {"w": [None, None]}}, {"x": None}]
    s = summarise(runs, "x.w")
    assert s.mean == [1.0, 1.0] and s.n == 1 and s.missing == 2
    assert "2 of 3 runs diverged" in s.text()
    assert summarise([{"x": None}], "x.w").text() == "–"


def _metrics(ft=0.01, pos=1e-4, est=0.01, theta=(1.0, 2.0), status="ok", theta0=(1.0, 2.0)):
    pair = lambda v: {"whole": [v, v], "second_half": [v, v]}  # noqa: E731
    return {"status": status, "t_diverged": 0.04 if status == "diverged" else None,
            "force_tracking_rms": pair(ft), "position_tracking_rms": pair(pos),
            "f_h_estimation_rms": pair(est), "f_e_estimation_rms": pair(est),
            "final_theta_m_hat": list(theta), "final_theta_s_hat": list(theta),
            "initial_theta_m_hat": list(theta0), "initial_theta_s_hat": list(theta0)}


def _diverged(theta=(1.2, 2.4)):
    m = _metrics(status="diverged", theta=theta)
    for k in ("force_tracking_rms", "position_tracking_rms", "f_h_estimation_rms",
              "f_e_estimation_rms"):
        m[k] = {"whole": [None, None], "second_half": [None, None]}
    return m


def _world(over=None):
    base = {
        ("paper/nominal", "eaob"): [_metrics()],
        ("paper/nominal", "nicosia"): [_metrics(est=0.05, pos=2e-3)],
        ("paper/params", "eaob"): [_metrics(ft=0.1, est=0.05)],
        ("paper/params", "nicosia"): [_diverged()],
        ("paper/noise", "eaob"): [_metrics(ft=0.1, est=0.3, pos=2e-3)] * 3,
        ("paper/noise", "nicosia"): [_metrics(est=3.0)] * 3,
        ("paper/both", "eaob"): [_metrics(ft=0.1, est=0.3, pos=2e-3)] * 3,
        ("paper/both", "nicosia"): [_diverged()] * 3,
    }
    base.update(over or {})
    return lambda pid, obs: base[(pid, obs)]


def _verdicts(group, long=None):
    long = long or _metrics(theta=(1.01, 1.98), theta0=(1.2, 2.4))
    return {c.id: c.passed for c in evaluate(group, long, 20.0)}


def test_all_claims_pass_in_a_world_where_the_paper_is_right():
    assert all(_verdicts(_world()).values())


@pytest.mark.parametrize("change, failing", [
    ({("paper/nominal", "eaob"): [_metrics(ft=0.2)]}, {"C1"}),
    ({("paper/nominal", "eaob"): [_metrics(pos=2e-3)]}, {"C1"}),
    ({("paper/nominal", "eaob"): [_metrics(theta=(1.0, 2.2))]}, {"C1"}),
    ({("paper/noise", "eaob"): [_metrics(ft=0.35)] * 3}, {"C3"}),
    ({("paper/both", "eaob"): [_metrics(pos=6e-3)] * 3}, {"C4", "C8"}),
    ({("paper/nominal", "nicosia"): [_metrics(pos=6e-3)]}, {"C5"}),
    ({("paper/params", "nicosia"): [_metrics(est=0.01, theta=(1.2, 2.4))]}, {"C6"}),
    ({("paper/noise", "nicosia"): [_metrics(est=0.1)] * 3}, {"C7"}),
    ({("paper/params", "eaob"): [_diverged(theta=(1.0, 2.0))]}, {"C2", "C8"}),
])
def test_each_claim_fails_when_its_figure_is_out_of_bounds(change, failing):
    verdicts = _verdicts(_world(change))
    assert {k for k, ok in verdicts.items() if not ok} == failing


def test_c2_needs_the_start_and_the_end():
    assert not _verdicts(_world(), _metrics(theta=(1.0, 2.0)))["C2"]  # did not start at 1.2θ
    assert not _verdicts(_world(), _metrics(theta=(1.1, 2.0), theta0=(1.2, 2.4)))["C2"]
