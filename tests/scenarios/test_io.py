"""Scenario files: presets, validation, overrides, TOML round trip."""

import os
import re
import time
import tomllib

import numpy as np
import pytest

from teleobs.scenarios import (
    Scenario,
    ScenarioError,
    dump_scenario,
    load_scenario,
    override,
    parse_override,
    preset_ids,
    scenario_from_dict,
    scenario_keys,
)
from teleobs.scenarios import io as scenario_io

PAPER = ["paper/both", "paper/noise", "paper/nominal", "paper/params"]


DELAY = [f"delay/{p}-{m}" for p in ("intercontinental", "geo") for m in ("none", "wave", "tdpa")]


def test_presets_are_the_four_paper_cases_two_robots_and_the_delay_cases():
    assert preset_ids() == sorted(PAPER + ["panda/payload", "ur5/contact", *DELAY,
                                           "delay/rs2009-max-tdpa"])


@pytest.mark.parametrize("pid", preset_ids())
def test_preset_round_trips_through_toml(pid):
    sc = load_scenario(pid)
    assert sc.name == pid
    again = scenario_from_dict(tomllib.loads(dump_scenario(sc)))
    assert again == sc


def test_preset_numbers_are_the_papers():
    nominal, params = load_scenario("paper/nominal"), load_scenario("paper/params")
    noise, both = load_scenario("paper/noise"), load_scenario("paper/both")
    assert nominal.dt == 1e-3 and nominal.duration == 10.0
    for sc in (nominal, params, noise, both):
        assert sc.controller.master.K_mic == (1.4, 1.4)
        assert sc.controller.master.K_md == (200.0, 200.0)
        assert sc.controller.master.K_mp == (5000.0, 5000.0)
        assert sc.controller.slave.K_sd == (40.0, 40.0)
        assert sc.controller.slave.K_sp == (400.0, 400.0)
        assert sc.eaob.master.Q == (1e-10,) * 4 + (0.3, 0.3, 0.025, 0.025)
        assert sc.eaob.master.P0 == (1e-4,) * 4 + (1.0, 1.0, 1e-2, 1e-2)
        assert sc.nicosia.master.K1 == sc.nicosia.slave.K1 == (20.0, 20.0)
        assert sc.nicosia.master.K2 == sc.nicosia.slave.K2 == (200.0, 200.0)
        assert sc.environment.stiffness == 5.0 and sc.environment.rest == (1.0, 1.0)
        assert sc.operator.amplitude == (2.0, 2.0) and sc.operator.bandwidth == 2.0
        assert sc.robot.theta == (1.0, 2.0) and sc.robot.link_lengths == (1.0, 1.0)
    assert nominal.controller.master.K_mc == params.controller.master.K_mc == (0.5, 0.5)
    assert noise.controller.master.K_mc == both.controller.master.K_mc == (2.0, 2.0)
    assert nominal.eaob.slave.Q[4:] == (5.0, 5.0, 3.0, 3.0)
    assert nominal.eaob.slave.P0[4:] == (5.0,) * 4
    assert params.eaob.slave.Q[4:] == (1.0, 1.0, 0.08, 0.7)
    assert noise.eaob.slave.Q[4:] == (0.55, 0.5, 0.08, 0.7)
    assert both.eaob.slave.Q[4:] == (0.55, 0.55, 0.08, 0.7)
    for sc in (params, noise, both):
        assert sc.eaob.slave.P0[4:] == (1.0,) * 4
    assert nominal.eaob.master.R == params.eaob.slave.R == (1e-7, 1e-7)
    assert noise.eaob.master.R == both.eaob.slave.R == (1e-5, 1e-5)
    assert nominal.sensor.noise_variance == params.sensor.noise_variance == 0.0
    assert noise.sensor.noise_variance == both.sensor.noise_variance == 1e-5
    assert nominal.model.theta_scale == noise.model.theta_scale == 1.0
    assert params.model.theta_scale == both.model.theta_scale == 1.2


def test_required_keys_exist_under_their_names():
    keys = {k for k, *_ in scenario_keys()}
    for key in ["duration", "dt", "seed", "robot.theta", "robot.link_lengths",
                "operator.amplitude", "operator.bandwidth", "environment.stiffness",
                "environment.rest", "sensor.noise_variance", "model.theta_scale"]:
        assert key in keys


def test_overrides_apply_and_validate():
    sc = load_scenario("paper/nominal", {"environment.stiffness": 10, "operator.amplitude":
                                         [1.5, 1.0], "observer": "nicosia"})
    assert sc.environment.stiffness == 10.0 and sc.operator.amplitude == (1.5, 1.0)
    assert sc.observer == "nicosia"
    assert override(sc, **{"seed": 4}).seed == 4


@pytest.mark.parametrize("text, key, value", [
    ("environment.stiffness=10", "environment.stiffness", 10),
    ("operator.amplitude=[1.5, 1.0]", "operator.amplitude", [1.5, 1.0]),
    ("observer=nicosia", "observer", "nicosia"),
    ("dt=2e-3", "dt", 2e-3),
    ("eaob.master.R=[[1e-7,0],[0,1e-7]]", "eaob.master.R", [[1e-7, 0], [0, 1e-7]]),
])
def test_parse_override(text, key, value):
    assert parse_override(text) == (key, value)


# Malformed values, unknown keys and presets, TOML syntax errors and a --set that is not one
# key are tested once, through the command line, in tests/test_hostile_input.py (the CLI prints
# the ScenarioError text as is); every field's invalid values through load_scenario in
# tests/test_properties.py.


def test_defaults_are_paper_nominal_except_name():
    sc = load_scenario("paper/nominal")
    assert scenario_from_dict({"name": sc.name, "description": sc.description}) == sc


def test_full_covariance_matrix_accepted():
    sc = load_scenario("paper/nominal", {"eaob.master.R": [[1e-7, 1e-8], [1e-8, 1e-7]]})
    assert np.array(sc.eaob.master.R).shape == (2, 2)
    assert isinstance(Scenario(), Scenario)


# -- one --set, one key; bounded reading and nesting ----------------------------------------


def test_text_keys_take_any_printable_unicode():
    sc = load_scenario("paper/nominal", {"name": "θ̂ café ✓", "description": "ein Lauf"})
    assert scenario_from_dict(tomllib.loads(dump_scenario(sc))).name == "θ̂ café ✓"


@pytest.mark.parametrize("key", ["name", "description", "robot.urdf", "robot.tool_frame"])
def test_text_keys_refuse_control_characters_from_python_too(key):
    with pytest.raises(ScenarioError, match=rf"^{re.escape(key)} = 'a\\x7fb': control"):
        load_scenario("paper/nominal", {key: "a\x7fb"})


def test_a_dotted_key_of_any_depth_is_refused_before_a_table_is_made():
    key = "a" + ".a" * 1_000_000
    start = time.monotonic()
    with pytest.raises(ScenarioError, match=r"unknown key: no section 'a'"):
        override(load_scenario("paper/nominal"), **{key: 1})
    assert time.monotonic() - start < 2


def test_a_deep_value_from_python_is_refused_without_recursion():
    deep: dict = {}
    node = deep
    for _ in range(50_000):
        node["x"] = {}
        node = node["x"]
    for data in ({"robot": {"kind": deep}}, {"robot": {"q0": deep}}):
        with pytest.raises(ScenarioError, match=r"^robot\.(kind|q0) = \(nested more than 8"):
            scenario_from_dict(data)
    with pytest.raises(ScenarioError, match=r"^robot\.q0 = \(nested more than 8"):
        load_scenario("paper/nominal", {"robot.q0": [deep]})


def test_a_scenario_file_is_read_only_up_to_its_limit(tmp_path, monkeypatch):
    """A 2 GB (sparse) file: read no further than the limit, and refused in one line."""
    big = tmp_path / "big.toml"
    with open(big, "wb") as f:
        f.truncate(2 << 30)
    read = []
    real_read = os.read
    monkeypatch.setattr(os, "read", lambda fd, n: read.append(n) or real_read(fd, n))
    with pytest.raises(ScenarioError, match=r"big\.toml: larger than the 1 MiB limit$"):
        load_scenario(big)
    assert sum(read) <= scenario_io.MAX_SCENARIO_BYTES + 1


def test_a_short_run_keeps_the_default_settle_window():
    """The default window (1 s) judges the whole of a shorter run; a window given must fit."""
    assert load_scenario("paper/nominal", {"duration": 0.5}).limits.settle_window == 1.0
    assert load_scenario("paper/nominal", {"duration": 0.5,
                                           "limits.settle_window": 0.5}).duration == 0.5
    with pytest.raises(ScenarioError, match=r"^limits\.settle_window = 0\.6: longer than the "
                                            r"run \(duration = 0\.5 s\)$"):
        load_scenario("paper/nominal", {"duration": 0.5, "limits.settle_window": 0.6})


def test_a_wall_needs_a_finite_normal():
    with pytest.raises(ScenarioError, match=r"^environment\.normal = .*non-zero, finite normal"):
        load_scenario("panda/payload", {"environment.normal": [1e308, 1e308]})
