"""Scenarios: the paper's presets, TOML files, validation and overrides."""

from .config import Scenario
from .io import (
    ScenarioError,
    dump_scenario,
    load_scenario,
    override,
    parse_override,
    preset_ids,
    preset_path,
    scenario_from_dict,
    scenario_keys,
    scenario_to_dict,
)

__all__ = ["Scenario", "ScenarioError", "dump_scenario", "load_scenario", "override",
           "parse_override", "preset_ids", "preset_path", "scenario_from_dict", "scenario_keys",
           "scenario_to_dict"]
