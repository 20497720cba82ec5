"""A compiled (numba) twin of the closed loop for the paper's 2-DOF arm.

`simulate_fast(sc)` returns the same `Trajectory` as `teleobs.simulation.simulate` with
``engine="reference"``, to round-off (tests hold them within 1e-9 on every preset); the
readable reference remains the definition. ``cache=True`` keeps the compiled code on disk so a
new process does not compile again.
"""

from __future__ import annotations

import math
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np

from ..observers import DISCRETISATIONS
from ..scenarios import Scenario
from ..simulation.build import as_matrix, build_sensor, gate_threshold, true_theta
from ..simulation.runner import EIG_EVERY, SIDES, generators
from ..simulation.trajectory import SIGNALS
from .loop import DIV_FORCE, DIV_INNOVATION, DIV_SPEED, DIV_THETA, N_SIG, STOPPED, run

REASONS = [f"non-finite {name}" for name in list(SIGNALS)[1:]]


def arrays_of(sc: Scenario) -> tuple:
    """The positional arguments of `loop.run` for scenario ``sc``."""
    theta = np.array(sc.robot.theta, dtype=float)
    true = np.stack([true_theta(sc, "master"), true_theta(sc, "slave")])
    n_steps = int(math.floor(sc.duration / sc.dt + 1e-9)) + 1
    rng, fault_rng = generators(sc.seed)
    se = sc.sensor
    noise_std = math.sqrt(se.noise_variance) if se.noise_variance else 0.0
    # the reference draws master then slave every sample: two normals each from the noise
    # generator, and (with faults) three uniforms each from the fault generator
    noise = (rng.standard_normal((n_steps, 2, 2)) if noise_std > 0.0
             else np.zeros((1, 2, 2)))
    faults = (fault_rng.random((n_steps, 2, 3)) if build_sensor(sc).faulty
              else np.zeros((1, 2, 3)))
    e, n = sc.eaob, sc.nicosia
    gm, gs = sc.controller.master, sc.controller.slave
    lim = sc.limits
    return (
        n_steps, sc.dt,
        np.array([*sc.robot.link_lengths, *sc.robot.gravity], dtype=float),
        true, np.array(sc.robot.q0, dtype=float), np.array(sc.robot.v0, dtype=float),
        np.array([*sc.operator.amplitude, sc.operator.bandwidth, sc.environment.stiffness,
                  *sc.environment.rest], dtype=float),
        sc.plant.substeps, noise, faults,
        np.array([noise_std, se.dropout, se.outlier_probability, se.outlier_scale,
                  se.resolution]),
        0 if sc.observer == "eaob" else 1,
        DISCRETISATIONS.index(e.discretisation),
        e.substeps if sc.observer == "eaob" else n.substeps,
        sc.model.theta_scale * theta,
        np.stack([as_matrix(e.master.Q), as_matrix(e.slave.Q)]),
        np.stack([as_matrix(e.master.R), as_matrix(e.slave.R)]),
        np.stack([as_matrix(e.master.P0), as_matrix(e.slave.P0)]),
        np.stack([np.array(e.master.f0, dtype=float), np.array(e.slave.f0, dtype=float)]),
        gate_threshold(e.gate, 2),
        np.stack([as_matrix(n.master.K1), as_matrix(n.slave.K1)]),
        np.stack([as_matrix(n.master.K2), as_matrix(n.slave.K2)]),
        n.singular_threshold, n.damping,
        *(as_matrix(g) for g in (gm.K_mc, gm.K_mic, gm.K_md, gm.K_mp, gs.K_sd, gs.K_sp)),
        np.array([lim.max_speed, lim.max_force, lim.max_innovation,
                  float(lim.max_failed_samples)]),
        np.array(gm.q_ref, dtype=float) if gm.q_ref else np.zeros(2),
    )


def _reason(sc: Scenario, rec: np.ndarray, k: int, code: int, side: int, value: float) -> str:
    """The reference's words (`simulation.runner.check_health`, `Health`) for a code of
    `loop.run`."""
    lim = sc.limits
    if code < len(REASONS):
        return REASONS[code]
    if code == DIV_SPEED:
        return f"joint speed {value:.3g} rad/s above limits.max_speed = {lim.max_speed:g}"
    if code == DIV_THETA:
        theta = rec[k, 16 + side]
        return (f"{('theta_m_hat', 'theta_s_hat')[side]} = {np.array2string(theta, precision=4)}"
                " left the physical range (> 0)")
    if code == DIV_FORCE:
        return (f"{('f_h_hat', 'f_e_hat')[side]} = {value:.3g} N above limits.max_force = "
                f"{lim.max_force:g}")
    if code == DIV_INNOVATION:
        return (f"{SIDES[side]} innovation test failed on {int(value)} consecutive samples "
                "(limits.max_failed_samples)")
    return f"{SIDES[side]} EAOB covariance P is no longer positive definite"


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


#: what the compiled loop may raise on a state that has blown up (numba raises
#: ZeroDivisionError for a float division by zero); the readable loop catches the same
NUMERICAL_ERRORS = (np.linalg.LinAlgError, ZeroDivisionError, OverflowError, ValueError)


def run_fast(sc: Scenario) -> tuple[dict[str, np.ndarray], str, float | None, str | None,
                                    dict | None]:
    """``(arrays, status, t_diverged, reason, covariance)`` with status ``"ok"`` or
    ``"diverged"`` (`Trajectory` has the meaning of each).

    The compiled loop runs in a thread without the GIL, so that this (main) thread stays free
    to handle Ctrl-C and SIGTERM: an interruption asks the loop to stop (it looks every
    `loop.STOP_EVERY` samples), waits briefly for it and propagates. A numerical error raised
    inside the loop ends the run as ``diverged`` at the sample it was raised in; anything else
    is a bug and propagates.
    """
    _announce_compile()
    args = arrays_of(sc)
    n_steps = args[0]
    rec = np.empty((n_steps, N_SIG, 2))
    ctrl = np.zeros(2, dtype=np.int64)  # [stop request, sample the loop is at]
    outcome: dict[str, Any] = {}

    def target() -> None:
        try:
            outcome["result"] = run(rec, ctrl, *args)
        except BaseException as exc:  # handed to the main thread, which decides
            outcome["error"] = exc

    worker = threading.Thread(target=target, name="teleobs-fast", daemon=True)
    worker.start()
    try:
        while worker.is_alive():
            worker.join(0.25)
    except BaseException:
        ctrl[0] = 1  # the loop returns within STOP_EVERY samples
        worker.join(0.5)  # not longer: a first compile cannot be stopped (the thread is a daemon)
        raise
    error = outcome.get("error")
    if error is not None:
        if not isinstance(error, NUMERICAL_ERRORS):
            raise error
        k = int(ctrl[1])
        return (_arrays(sc, rec, k), "diverged", k * sc.dt, f"{type(error).__name__}: {error}",
                None)
    k, code, side, value, cov = outcome["result"]
    if code == STOPPED:  # only a stop request of ours: cannot happen here
        raise RuntimeError("the compiled loop stopped without being asked to")
    arrays = _arrays(sc, rec, k)
    covariance = None
    if sc.observer == "eaob" and np.isfinite(cov[:, 0]).all():
        covariance = {"min_eigenvalue": cov[:, 0].tolist(), "max_condition": cov[:, 1].tolist(),
                      "checked_every": EIG_EVERY}
    if code < 0:
        return arrays, "ok", None, None, covariance
    return arrays, "diverged", k * sc.dt, _reason(sc, rec, k, code, side, value), covariance


def _arrays(sc: Scenario, rec: np.ndarray, k: int) -> dict[str, np.ndarray]:
    """The first ``k`` rows of the compiled record as named signals."""
    arrays = {"t": np.arange(k) * sc.dt}
    for i, name in enumerate(list(SIGNALS)[1:]):
        arrays[name] = rec[:k, i, :].copy()
    return arrays


__all__ = ["arrays_of", "run_fast"]
