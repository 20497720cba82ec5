"""Run a scenario from start to end and collect a `Trajectory`."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..scenarios import Scenario, dump_scenario
from .build import build
from .system import StepRecord, TeleopSystem, init, step
from .trajectory import SIGNALS, Trajectory


def check_health(rec: StepRecord, max_speed: float) -> str | None:
    """Why this record means the run has diverged, or None if it has not."""
    for name in SIGNALS:
        value = getattr(rec, name)
        if not np.all(np.isfinite(value)):
            return f"non-finite {name}"
    speed = max(np.abs(rec.v_m).max(), np.abs(rec.v_s).max(),
                np.abs(rec.v_m_hat).max(), np.abs(rec.v_s_hat).max())
    if speed > max_speed:
        return f"joint speed {speed:.3g} rad/s above limits.max_speed = {max_speed:g}"
    for name in ("theta_m_hat", "theta_s_hat"):
        theta = getattr(rec, name)
        if np.any(theta <= 0.0):
            return f"{name} = {np.array2string(theta, precision=4)} left the physical range (> 0)"
    return None


def check_settled(t: np.ndarray, f_h: np.ndarray, f_e: np.ndarray, window: float,
                  tolerance: float) -> str | None:
    """Why a completed run has not settled (``f_e → f_h``, so ``Z_s → rest + f_h / k``), or None.

    Judged on the true forces over the final ``window`` seconds: the RMS of ``f_e − f_h`` on
    each axis must be within ``tolerance`` of ``max |f_h|`` there.
    """
    last = t >= t[-1] - window + 1e-12
    err = np.sqrt(np.mean((f_e[last] - f_h[last]) ** 2, axis=0))
    scale = max(float(np.abs(f_h[last]).max()), 1e-9)
    worst = int(np.argmax(err))
    if err[worst] > tolerance * scale:
        return (f"f_e - f_h over the last {window:g} s has RMS {err[worst]:.3g} N on axis "
                f"{worst + 1}, {100 * err[worst] / scale:.1f}% of max |f_h| "
                f"(limits.settle_tolerance = {100 * tolerance:g}%)")
    return None


ENGINES = ("fast", "reference")


def simulate(sc: Scenario, seed: int | None = None, system: TeleopSystem | None = None,
             engine: str = "fast") -> Trajectory:
    """Simulate ``sc`` (with ``seed`` replacing ``sc.seed`` if given).

    ``status`` is ``"ok"`` (completed and settled), ``"unsettled"`` (completed, but the contact
    force has not come to the operator's, `check_settled`) or ``"diverged"``: a run that
    diverges stops at the first unhealthy sample (`check_health`), and the trajectory then
    holds the samples before it, the time and the reason.

    ``engine="fast"`` runs the compiled twin (`teleobs.fast`) of the loop below;
    ``"reference"`` runs this readable loop, as does any call given its own ``system`` (custom
    components are not compiled). Both give the same trajectory to round-off.
    """
    if seed is not None:
        sc = dataclasses.replace(sc, seed=seed)
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    if engine == "fast" and system is None:
        from ..fast import run_fast

        try:
            arrays, status, t_div, reason = run_fast(sc)
        except Exception:  # noqa: BLE001 - e.g. a singular solve: let the reference say why
            return simulate(sc, system=system, engine="reference")
        return _finish(sc, arrays, status, t_div, reason)
    system = system or build(sc)
    rng = np.random.default_rng(sc.seed)
    n_steps = int(math.floor(sc.duration / sc.dt + 1e-9)) + 1
    state = init(system)
    columns: dict[str, np.ndarray] = {}
    status, t_div, reason = "ok", None, None
    k = 0
    with np.errstate(all="ignore"):
        for k in range(n_steps):
            try:
                state, rec = step(system, state, rng)
            except (np.linalg.LinAlgError, ZeroDivisionError, OverflowError, ValueError) as exc:
                # math.sin(inf) and friends: the state has already blown up
                status, t_div, reason = "diverged", k * sc.dt, f"{type(exc).__name__}: {exc}"
                break
            why = check_health(rec, sc.limits.max_speed)
            if why is not None:
                status, t_div, reason = "diverged", rec.t, why
                break
            if not columns:
                columns = {name: np.empty((n_steps,) + np.shape(getattr(rec, name)))
                           for name in SIGNALS}
            for name in SIGNALS:
                columns[name][k] = getattr(rec, name)
        else:
            k = n_steps
    arrays = {name: col[:k] for name, col in columns.items()} if columns else {
        name: np.empty((0,) if name == "t" else (0, 2)) for name in SIGNALS}
    return _finish(sc, arrays, status, t_div, reason)


def _finish(sc: Scenario, arrays: dict[str, np.ndarray], status: str, t_div: float | None,
            reason: str | None) -> Trajectory:
    if status == "ok":
        why = check_settled(arrays["t"], arrays["f_h"], arrays["f_e"], sc.limits.settle_window,
                            sc.limits.settle_tolerance)
        if why is not None:
            status, reason = "unsettled", why
    return Trajectory(**arrays, duration=sc.duration, dt=sc.dt, seed=sc.seed,
                      observer=sc.observer, status=status, t_diverged=t_div, reason=reason,
                      scenario_toml=dump_scenario(sc))


__all__ = ["check_health", "check_settled", "simulate"]
