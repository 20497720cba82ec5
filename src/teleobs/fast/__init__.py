"""A compiled (numba) twin of the closed loop for the paper's 2-DOF arm.

`simulate_fast(sc)` returns the same `Trajectory` as `teleobs.simulation.simulate` with
``engine="reference"``, to round-off (tests hold them within 1e-9 on every preset); the
readable reference remains the definition. ``cache=True`` keeps the compiled code on disk so a
new process does not compile again.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from ..observers import DISCRETISATIONS
from ..scenarios import Scenario
from ..simulation.build import as_matrix
from ..simulation.trajectory import SIGNALS
from .loop import run

REASONS = [f"non-finite {name}" for name in list(SIGNALS)[1:]]


def arrays_of(sc: Scenario) -> tuple:
    """The positional arguments of `loop.run` for scenario ``sc``."""
    theta = np.array(sc.robot.theta, dtype=float)
    n_steps = int(math.floor(sc.duration / sc.dt + 1e-9)) + 1
    rng = np.random.default_rng(sc.seed)
    noise_std = math.sqrt(sc.sensor.noise_variance) if sc.sensor.noise_variance else 0.0
    # the reference draws master then slave, two normals each, every sample
    noise = (rng.standard_normal((n_steps, 2, 2)) if noise_std > 0.0
             else np.zeros((n_steps, 2, 2)))
    e, n = sc.eaob, sc.nicosia
    gm, gs = sc.controller.master, sc.controller.slave
    return (
        n_steps, sc.dt,
        np.array([*sc.robot.link_lengths, *sc.robot.gravity], dtype=float),
        theta, np.array(sc.robot.q0, dtype=float), np.array(sc.robot.v0, dtype=float),
        np.array([*sc.operator.amplitude, sc.operator.bandwidth, sc.environment.stiffness,
                  *sc.environment.rest], dtype=float),
        sc.plant.substeps, noise, noise_std,
        0 if sc.observer == "eaob" else 1,
        DISCRETISATIONS.index(e.discretisation),
        e.substeps if sc.observer == "eaob" else n.substeps,
        sc.model.theta_scale * theta,
        np.stack([as_matrix(e.master.Q), as_matrix(e.slave.Q)]),
        np.stack([as_matrix(e.master.R), as_matrix(e.slave.R)]),
        np.stack([as_matrix(e.master.P0), as_matrix(e.slave.P0)]),
        np.stack([np.array(e.master.f0, dtype=float), np.array(e.slave.f0, dtype=float)]),
        np.stack([as_matrix(n.master.K1), as_matrix(n.slave.K1)]),
        np.stack([as_matrix(n.master.K2), as_matrix(n.slave.K2)]),
        n.singular_threshold, n.damping,
        *(as_matrix(g) for g in (gm.K_mc, gm.K_mic, gm.K_md, gm.K_mp, gs.K_sd, gs.K_sp)),
        sc.limits.max_speed,
    )


_announced = False


def _announce_compile() -> None:
    """Say so on stderr when the engine has to be compiled (no cached copy yet)."""
    global _announced
    if _announced or run.signatures:
        return
    _announced = True
    from numba import config

    # numba keeps the cache beside the module, or under $NUMBA_CACHE_DIR
    cache = Path(config.CACHE_DIR) if config.CACHE_DIR else Path(__file__).parent / "__pycache__"
    if not any(cache.rglob("loop.run-*.nbi")):
        print("teleobs: compiling the simulation engine (once; about half a minute)...",
              file=sys.stderr, flush=True)


def run_fast(sc: Scenario) -> tuple[dict[str, np.ndarray], str, float | None, str | None]:
    """``(arrays, status, t_diverged, reason)`` with status ``"ok"`` or ``"diverged"``."""
    _announce_compile()
    args = arrays_of(sc)
    rec, k, code, value = run(*args)
    n_steps = args[0]
    arrays = {"t": np.arange(k) * sc.dt}
    for i, name in enumerate(list(SIGNALS)[1:]):
        arrays[name] = rec[:k, i, :].copy()
    if code < 0:
        return arrays, "ok", None, None
    if code < len(REASONS):
        reason = REASONS[code]
    elif code == 20:
        reason = f"joint speed {value:.3g} rad/s above limits.max_speed = {sc.limits.max_speed:g}"
    else:
        name = "theta_m_hat" if code == 21 else "theta_s_hat"
        theta = rec[k, 16 if code == 21 else 17]
        reason = f"{name} = {np.array2string(theta, precision=4)} left the physical range (> 0)"
    del n_steps
    return arrays, "diverged", k * sc.dt, reason


__all__ = ["arrays_of", "run_fast"]
