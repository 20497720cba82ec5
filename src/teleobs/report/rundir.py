"""A run directory (written by ``teleobs run``) read back: its trajectory and its scenario, or
one line saying what is wrong, for `teleobs plot` and `teleobs animate`."""

from __future__ import annotations

import errno
import os
import tomllib
import zipfile
from pathlib import Path

from ..scenarios import Scenario, ScenarioError
from ..scenarios.io import scenario_from_dict
from ..simulation import Trajectory


class RunDirError(ValueError):
    """A run directory that cannot be read; the message is one line naming the path."""


def load_run(run_dir: str | Path) -> Trajectory:
    """The trajectory of a run directory (``RUN_DIR/trajectory.npz``), or `RunDirError`
    naming the path: a missing directory or file, or one that `Trajectory.load` cannot read."""
    d = Path(run_dir)
    path = d / "trajectory.npz"
    try:
        os.stat(path)
    except OSError as exc:  # e.g. a name too long: the system's reason, on one line
        if exc.errno not in (errno.ENOENT, errno.ENOTDIR):
            raise RunDirError(f"{str(path)!r}: cannot be read: {exc.strerror}") from None
    if not d.is_dir():
        what = "is not a directory" if d.exists() else "no such run directory"
        raise RunDirError(f"{str(d)!r}: {what} (a directory made by `teleobs run --out`)")
    if not path.is_file():
        raise RunDirError(f"{str(path)!r}: "
                          f"{'is not a regular file' if path.exists() else 'not found'}"
                          " (a directory made by `teleobs run --out` holds it)")
    if not zipfile.is_zipfile(path):
        raise RunDirError(f"{str(path)!r}: not a teleobs trajectory (not an .npz archive)")
    try:
        traj = Trajectory.load(path)
    except Exception as exc:  # a corrupt or foreign archive: any reason, on one line
        reason = (str(exc).strip("'\"").splitlines() or [type(exc).__name__])[0][:200]
        raise RunDirError(f"{str(path)!r}: not a teleobs trajectory ({reason})") from None
    if traj.n_steps == 0:
        raise RunDirError(f"{str(path)!r}: holds no samples")
    if not traj.scenario_toml:
        raise RunDirError(f"{str(path)!r}: records no scenario (made by an older teleobs); "
                          "run it again")
    try:
        sc = scenario_of(traj)
    except (ScenarioError, tomllib.TOMLDecodeError) as exc:
        raise RunDirError(f"{str(path)!r}: its scenario cannot be read: "
                          f"{str(exc).splitlines()[0]}") from None
    # the figures index the signals by the scenario's joints, task axes and parameters
    sizes = {"q_m": len(sc.robot.q0), "f_h": len(sc.operator.amplitude),
             "theta_m_hat": len(sc.robot.theta)}
    for name, size in sizes.items():
        if traj.signals[name].shape[1] != size:
            raise RunDirError(f"{str(path)!r}: not a teleobs trajectory ({name} has "
                              f"{traj.signals[name].shape[1]} columns, its scenario {size})")
    return traj


def check_out_of_run(run_dir: str | Path, out: str | Path) -> None:
    """`RunDirError` if the output ``out`` is the run directory or holds it (replacing it
    would delete the run)."""
    run_real, out_real = Path(run_dir).resolve(), Path(out).resolve()
    if out_real == run_real or out_real in run_real.parents:
        raise RunDirError(f"--out = {str(out)!r}: holds the run it would draw; name another "
                          "directory")


def scenario_of(traj: Trajectory) -> Scenario:
    """The resolved scenario that produced ``traj`` (its ``scenario_toml``)."""
    return scenario_from_dict(tomllib.loads(traj.scenario_toml))


__all__ = ["RunDirError", "check_out_of_run", "load_run", "scenario_of"]
