"""The force-law map (`report.forcelaw`): its draws, its settling rule on trajectories made
here, its counting, and a small study end to end (deterministic, the same with 1 and 2
workers)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from teleobs.report import forcelaw as fl
from teleobs.report import style


def test_setups_are_seeded_inside_the_reach_and_consistent():
    a, b, c = fl.setups(50, 0), fl.setups(50, 0), fl.setups(50, 1)
    assert a == b and a != c
    for s in a:
        target, rest, f_h = (np.array(s[k]) for k in ("target", "rest", "f_h"))
        r = np.linalg.norm(target)
        assert r <= 2.0 and math.isclose(s["margin"], min(2.0 - r, r), abs_tol=1e-12)
        np.testing.assert_allclose(rest + f_h / s["stiffness"], target, atol=1e-12)
        assert fl.STIFFNESS[0] <= s["stiffness"] <= fl.STIFFNESS[1]
        assert fl.FORCE[0] <= np.linalg.norm(f_h) <= fl.FORCE[1]
        assert np.allclose(np.abs(s["delta"]), 1e-9)
    # the draws do cover the boundary band the 99% requirement leaves out
    assert any(s["margin"] < fl.MARGIN for s in fl.setups(200, 0))


def test_overrides_move_q0_by_the_perturbation_only_when_asked():
    s = fl.setups(1, 3)[0]
    plain = fl.overrides(s, "bent", "task", False)
    moved = fl.overrides(s, "bent", "task", True)
    assert plain["robot.q0"] == [0.3, 1.2] and plain["controller.master.q_ref"] == "start"
    np.testing.assert_allclose(np.subtract(moved["robot.q0"], plain["robot.q0"]), s["delta"])
    assert fl.overrides(s, "paper", "joint", False)["controller.master.q_ref"] == []
    known = fl.overrides(s, "paper", "joint", False, "known-theta")
    assert known["eaob.slave.Q"][-2:] == [0.0, 0.0] and known["eaob.slave.P0"][-2:] == [0, 0]
    assert known["eaob.slave.Q"][4] == 5.0  # the force states as the preset's
    boxed = fl.overrides(s, "paper", "task", False, "bounded")
    assert boxed["eaob.theta_min"] == [0.25, 0.5] and boxed["eaob.theta_max"] == [4.0, 8.0]
    assert boxed["eaob.slave.Q"][4:] == [5.0, 5.0, fl.SLAVE_Q_THETA, fl.SLAVE_Q_THETA]
    assert "eaob.master.Q" not in boxed and "eaob.theta_min" not in plain


def _traj(t, f_h, f_e, z_s, status="ok"):
    return SimpleNamespace(t=t, f_h=f_h, f_e=f_e, z_s=z_s, status=status,
                           reason="theta_s_hat = [-1, 2] left" if status == "diverged" else None)


def test_the_settling_rule():
    t = np.arange(0.0, 5.0, 0.01)
    f_h = np.tile([1.0, 1.0], (t.size, 1))
    target = np.array([1.0, 0.5])
    # the force error falls below 2% at t = 2 s and the position error below 2 mm at 3 s
    ferr = np.where(t[:, None] < 2.0, 0.5, 0.01)
    z = target + np.where(t[:, None] < 3.0, 0.1, 0.001)
    m = fl.measure(_traj(t, f_h, f_h + ferr, z), target)
    assert m["settled"] and math.isclose(m["settle_time"], 3.0, abs_tol=0.011)
    assert math.isclose(m["force_error"], 0.01 * math.sqrt(2) / math.sqrt(2), rel_tol=1e-9)
    # one bad sample in the last second: not settled
    z2 = z.copy()
    z2[-20] += 0.01
    assert not fl.measure(_traj(t, f_h, f_h + ferr, z2), target)["settled"]
    # a diverged run never settles, an empty one neither
    diverged = fl.measure(_traj(t, f_h, f_h + ferr, z, "diverged"), target)
    assert not diverged["settled"] and diverged["reason"] == "theta_s_hat left"
    empty = fl.measure(_traj(t[:0], f_h[:0], f_h[:0], z[:0]), target)
    assert not empty["settled"] and math.isnan(empty["settle_time"])


def _row(setup, perturbed, settled, margin=0.5, tuning="paper", start="paper", law="task",
         status="ok", time=1.0):
    return {"setup": setup, "tuning": tuning, "start": start, "law": law,
            "perturbed": perturbed, "settled": settled, "margin": margin, "status": status,
            "settle_time": time if settled else math.nan,
            "reason": "theta_s_hat left the physical range (> 0)" if status == "diverged" else ""}


def test_summarise_counts_shares_and_flips():
    runs = [_row(0, False, True), _row(0, True, True),            # settles both
            _row(1, False, True), _row(1, True, False),           # flips
            _row(2, False, False, status="diverged"), _row(2, True, False),
            _row(3, False, True, margin=0.01, time=3.0), _row(3, True, True)]  # near the edge
    (row,) = fl.summarise(runs)
    assert (row["tuning"], row["start"], row["law"]) == ("paper", "paper", "task")
    assert (row["setups"], row["inside"], row["settled_inside"], row["settled_all"]) == (
        4, 3, 2, 3)
    assert math.isclose(row["share_inside"], 2 / 3) and row["flips"] == 1
    assert row["flips_inside"] == 1 and row["diverged"] == 1
    assert row["settle_time_median"] == 1.0 and row["settle_time_max"] == 3.0
    assert row["causes"] == "theta_s_hat left the physical range (> 0): 1"
    # read back from csv (text) the same
    text = [{k: str(v) for k, v in r.items()} for r in runs]
    assert fl.summarise(text) == [row]


@pytest.mark.slow
def test_a_small_study_is_the_same_with_one_and_two_workers(tmp_path):
    one = fl.study(tmp_path / "a", 1, 2, duration=0.5)
    two = fl.study(tmp_path / "b", 2, 2, duration=0.5)
    assert one == two and len(one) == 12
    key = lambda r: (r["tuning"], r["start"], r["law"], r["setup"], r["perturbed"])  # noqa: E731
    a = sorted(fl.read_runs(tmp_path / "a"), key=key)
    b = sorted(fl.read_runs(tmp_path / "b"), key=key)
    drop = ("seconds",)
    assert [{k: v for k, v in r.items() if k not in drop} for r in a] == \
        [{k: v for k, v in r.items() if k not in drop} for r in b]
    assert len(a) == 2 * 24
    png = fl.figure_map(tmp_path / "a", a)
    assert png.is_file() and [p.suffix for p in (tmp_path / "a").glob("map.*")] == [
        f".{ext}" for ext in style.FORMATS]
    section = fl.section(tmp_path, tmp_path / "a", one, 2, 0.5, 1.0)
    assert section.title == "Beyond the paper: the force law"
    assert "data:image/png;base64," in section.content


def test_a_divergence_is_counted_by_its_cause_without_its_numbers():
    assert fl.cause("theta_s_hat = [-0.0211  2.681 ] left the physical range (> 0)") == \
        "theta_s_hat left the physical range (> 0)"
    assert fl.cause("f_e_hat = 1.2e+04 N beyond limits.max_force") == \
        "f_e_hat N beyond limits.max_force"
    assert fl.cause(None) == "unknown"
