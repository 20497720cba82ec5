"""teleobs: sensorless bilateral teleoperation with the Extended Active Observer (EAOB).

The public API, for notebooks and scripts::

    import teleobs
    sc = teleobs.load_scenario("paper/nominal", {"duration": 2.0})
    traj = teleobs.simulate(sc)
    teleobs.compute_metrics(traj)["force_tracking_rms"]
"""

__version__ = "0.1.0"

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
from .simulation import Trajectory, build, simulate

__all__ = [
    "OBSERVERS", "ExtendedActiveObserver", "ManipulatorModel", "NicosiaObserver", "Planar2R",
    "Scenario", "ScenarioError", "Trajectory", "__version__", "build", "compute_metrics",
    "dump_scenario", "load_scenario", "override", "preset_ids", "simulate",
]
