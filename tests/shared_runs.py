"""Whole preset runs that more than one test module checks, simulated once per test process
(not collected: no ``test_`` prefix). A scenario gives the same run bit for bit, so a cached
run is the run; its arrays are made read-only, so that no test changes what another reads.
Modules that share a run are put in one `xdist_group` ("robots"), so that they share it under
xdist too."""

from functools import cache

from teleobs import load_scenario, simulate
from teleobs.simulation import Trajectory


@cache
def preset_run(pid: str, observer: str) -> Trajectory:
    """``pid`` with ``observer``, its whole duration, on the engine `simulate` picks."""
    traj = simulate(load_scenario(pid, {"observer": observer}))
    for array in traj.signals.values():
        array.setflags(write=False)
    return traj
