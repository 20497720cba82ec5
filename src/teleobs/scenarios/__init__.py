"""Scenarios: the paper's presets, TOML files, validation, overrides and resource estimates."""

from .config import Scenario
from .io import (
    RunEstimate,
    ScenarioError,
    check_resources,
    dump_scenario,
    estimate_run,
    group_overrides,
    load_scenario,
    override,
    parse_override,
    preset_ids,
    preset_path,
    scenario_from_dict,
    scenario_keys,
    scenario_to_dict,
)

__all__ = ["RunEstimate", "Scenario", "ScenarioError", "check_resources", "dump_scenario",
           "estimate_run", "group_overrides", "load_scenario", "override", "parse_override",
           "preset_ids", "preset_path", "scenario_from_dict", "scenario_keys", "scenario_to_dict"]
