"""Values that do not apply, joint values no arm has, windows, and the work a run may take: each
refused by name when the scenario is loaded; every preset and its scenario.toml still load."""

import tomllib
import warnings

import numpy as np
import pytest

from teleobs.cli import main
from teleobs.scenarios import (
    ScenarioError,
    dump_scenario,
    load_scenario,
    preset_ids,
    scenario_from_dict,
)
from teleobs.simulation.runner import check_settled

GOOD = "paper/nominal"

UNUSED = [
    ({"channel.burst_length": 3.0}, "channel.burst_length = 3.0: only for channel.loss_model "
                                    "= 'gilbert-elliott' (it is 'bernoulli')"),
    ({"channel.jitter_model": "normal"}, "channel.jitter_model = 'normal': only for "
                                         "channel.jitter > 0"),
    ({"channel.wave_impedance": [0.5, 0.5]}, "channel.wave_impedance = [0.5, 0.5]: only for "
                                             "channel.method = 'wave' (it is 'none')"),
    ({"channel.method": "wave", "channel.max_damping": 0.1},
     "channel.max_damping = 0.1: only for channel.method = 'tdpa' (it is 'wave')"),
    ({"operator.stiffness": 300.0}, "operator.stiffness = 300.0: only for operator.kind = "
                                    "'impedance' (it is 'force')"),
    ({"operator.path": [[0.0, 1.0, 1.0]]}, "operator.path = [[0.0, 1.0, 1.0]]: only for "
                                           "operator.kind"),
    ({"controller.master.K_tc": 0.1}, "controller.master.K_tc = 0.1: only for "
                                      "controller.master.law = 'task' (it is 'joint')"),
    ({"momentum.velocity_cutoff": 20.0}, "momentum.velocity_cutoff = 20.0: only for "
                                         "momentum.velocity_source = 'difference'"),
]


@pytest.mark.parametrize("changes, words", UNUSED, ids=[next(iter(c)) for c, _ in UNUSED])
def test_a_key_that_does_not_apply_is_refused_by_name(changes, words):
    with pytest.raises(ScenarioError) as err:
        load_scenario(GOOD, changes)
    assert str(err.value).startswith(words) and "\n" not in str(err.value)


@pytest.mark.parametrize("changes", [
    {"channel.loss_model": "gilbert-elliott", "channel.burst_length": 3.0},
    {"channel.jitter": 1e-3, "channel.jitter_model": "normal"},
    {"channel.method": "wave", "channel.wave_impedance": [0.5, 0.5]},
    {"channel.method": "tdpa", "channel.max_damping": 0.1},
    {"operator.kind": "impedance", "operator.stiffness": 300.0},
    {"controller.master.law": "task", "controller.master.K_tc": 0.1},
    {"momentum.velocity_source": "difference", "momentum.velocity_cutoff": 20.0},
    # the value its profile gives is not the user's: bursts of 3 left by a Bernoulli override
    {"channel.profile": "lossy-wifi", "channel.loss_model": "bernoulli"},
    # a key at its default applies anywhere (every key is in scenario.toml)
    {"channel.burst_length": 1.0, "operator.stiffness": 200.0},
])
def test_the_same_keys_where_they_apply_or_at_their_default(changes):
    load_scenario(GOOD, changes)


def test_every_preset_and_its_scenario_toml_load(capsys):
    assert main(["list"]) == 0
    assert capsys.readouterr().out.count("\n") >= len(preset_ids())
    for pid in preset_ids():
        sc = load_scenario(pid)
        assert scenario_from_dict(tomllib.loads(dump_scenario(sc))) == sc, pid


@pytest.mark.parametrize("changes, words", [
    ({"robot.q0": [1e300, 0.0]}, "robot.q0 = [1e+300, 0.0]: beyond ±1000 rad"),
    ({"controller.master.q_ref": [0.0, -2e3]}, "controller.master.q_ref = [0.0, -2000.0]: "
                                               "beyond ±1000 rad"),
    ({"robot.v0": [0.0, 1e4]}, "robot.v0 = [0.0, 10000.0]: faster than limits.max_speed = "
                               "1000 rad/s"),
    ({"limits.settle_window": 1e-9}, "limits.settle_window = 1e-09: shorter than one sample "
                                     "period (dt = 0.001 s)"),
    ({"limits.excitation_window": 1e6}, "limits.excitation_window = 1e+06: longer than the run "
                                        "(duration = 10 s)"),
    ({"eaob.substeps": 10**9}, "eaob.substeps = 1000000000: 1e+13 integration steps (1e+04 "
                               "samples × (plant.substeps + eaob.substeps)), more than "
                               "limits.max_steps = 100000000"),
    ({"plant.substeps": 10**6, "observer": "momentum", "momentum.velocity_source":
      "difference"}, "plant.substeps = 1000000: 1e+10 integration steps (1e+04 samples × "
                     "(plant.substeps)), more than limits.max_steps"),
    ({"observer": "eaob-ukf", "eaob.substeps": 10**5}, "eaob.substeps = 100000: 1e+09"),
])
def test_values_no_run_can_use_are_refused_by_name(changes, words):
    with pytest.raises(ScenarioError) as err:
        load_scenario(GOOD, changes)
    assert str(err.value).startswith(words), str(err.value)


def test_limits_max_steps_can_be_raised_and_the_windows_fit_the_run():
    with pytest.raises(ScenarioError, match=r"^eaob.substeps = 50000: 5e\+08 integration"):
        load_scenario(GOOD, {"eaob.substeps": 50_000})
    sc = load_scenario(GOOD, {"eaob.substeps": 50_000, "limits.max_steps": 10**9})
    assert sc.eaob.substeps == 50_000
    sc = load_scenario(GOOD, {"duration": 0.2, "limits.excitation_window": 0.2,
                              "limits.settle_window": 1e-3})
    assert sc.limits.excitation_window == 0.2
    load_scenario(GOOD, {"duration": 0.2})  # the default windows judge a shorter run whole
    load_scenario(GOOD, {"robot.q0": [1e3, -1e3], "robot.v0": [1e3, 0.0]})


def test_settling_at_a_zero_force_is_judged_against_one_newton():
    t = np.arange(0.0, 1.0, 1e-3)
    f_h = np.zeros((len(t), 2))
    assert check_settled(t, f_h, np.full_like(f_h, 3e-4), 1.0, 0.03) is None
    why = check_settled(t, f_h, np.full_like(f_h, 0.05), 1.0, 0.03)
    assert why is not None and "with f_h = 0 there" in why and "%" not in why.split("(")[0]
    # a force reference: a fraction of it, as before
    why = check_settled(t, f_h + 2.0, np.full_like(f_h, 1.0), 1.0, 0.03)
    assert why is not None and "50.0% of max |f_h|" in why


def test_a_wall_of_1e300_n_per_m_diverges_without_a_numpy_warning():
    from teleobs.metrics import compute_metrics, finite_or_none
    from teleobs.simulation import simulate

    traj = simulate(load_scenario(GOOD, {"duration": 0.01, "environment.stiffness": 1e300}))
    assert traj.status == "diverged"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scores = finite_or_none(compute_metrics(traj))
    assert scores["status"] == "diverged"
