"""teleobs: sensorless bilateral teleoperation with the Extended Active Observer (EAOB).

The public API, for notebooks and scripts::

    import teleobs
    sc = teleobs.load_scenario("paper/nominal", {"duration": 2.0})
    traj = teleobs.simulate(sc)
    teleobs.compute_metrics(traj)["force_tracking_rms"]

The names below are imported on first use, so that the command line can install its signal
handlers before numpy, numba and Pinocchio load.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: public name -> module that defines it
_API = {
    "compute_metrics": "metrics",
    "ManipulatorModel": "model", "Planar2R": "model",
    "OBSERVERS": "observers", "ExtendedActiveObserver": "observers",
    "NicosiaObserver": "observers",
    "Scenario": "scenarios", "ScenarioError": "scenarios", "dump_scenario": "scenarios",
    "load_scenario": "scenarios", "override": "scenarios", "preset_ids": "scenarios",
    "Trajectory": "simulation", "build": "simulation", "simulate": "simulation",
}

if TYPE_CHECKING:
    from .metrics import compute_metrics
    from .model import ManipulatorModel, Planar2R
    from .observers import OBSERVERS, ExtendedActiveObserver, NicosiaObserver
    from .scenarios import (
        Scenario,
        ScenarioError,
        dump_scenario,
        load_scenario,
        override,
        preset_ids,
    )
    from .simulation import Trajectory, simulate
    from .simulation.build import build


def __getattr__(name: str) -> Any:
    if name not in _API:
        raise AttributeError(f"module 'teleobs' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_API[name]}", __name__), name)
    globals()[name] = value  # once
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])


__all__ = [
    "OBSERVERS", "ExtendedActiveObserver", "ManipulatorModel", "NicosiaObserver", "Planar2R",
    "Scenario", "ScenarioError", "Trajectory", "__version__", "build", "compute_metrics",
    "dump_scenario", "load_scenario", "override", "preset_ids", "simulate",
]
assert sorted(__all__) == sorted([*_API, "__version__"])
