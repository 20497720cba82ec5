"""Run a scenario from start to end and collect a `Trajectory`."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..observers import ExtendedActiveObserver
from ..observers.base import REJECTED
from ..scenarios import Scenario, dump_scenario
from ..scenarios.config import LimitsConfig
from .build import build, closed_form
from .system import StepRecord, TeleopSystem, init, step
from .trajectory import SIGNALS, Trajectory


def check_health(rec: StepRecord, limits: LimitsConfig,
                 positive_theta: bool = True) -> str | None:
    """Why this record means the run has diverged, or None if it has not (one sample's tests;
    the covariance and the sustained innovation test are `Health`'s). ``positive_theta``: θ̂
    must stay > 0 (the paper's inertial parameters; not a payload mass, which starts at 0)."""
    for name in SIGNALS:
        if not np.isfinite(getattr(rec, name)).all():
            return f"non-finite {name}"
    speed = max(np.abs(rec.v_m).max(), np.abs(rec.v_s).max(),
                np.abs(rec.v_m_hat).max(), np.abs(rec.v_s_hat).max())
    if speed > limits.max_speed:
        return f"joint speed {speed:.3g} rad/s above limits.max_speed = {limits.max_speed:g}"
    for name in ("theta_m_hat", "theta_s_hat") if positive_theta else ():
        theta = getattr(rec, name)
        if np.any(theta <= 0.0):
            return f"{name} = {np.array2string(theta, precision=4)} left the physical range (> 0)"
    for name in ("f_h_hat", "f_e_hat"):
        force = float(np.abs(getattr(rec, name)).max())
        if force > limits.max_force:
            return f"{name} = {force:.3g} N above limits.max_force = {limits.max_force:g}"
    return None


def covariance_ok(P: np.ndarray) -> bool:
    """Whether ``P`` is a healthy covariance: a Cholesky factorisation exists, where a zero
    pivot is allowed only for a state decoupled from the others (a frozen state, zero in ``Q``
    and ``P0``); relative tolerance 1e-14 of the largest variance."""
    if not np.all(np.isfinite(P)):
        return False
    try:
        np.linalg.cholesky(P)
        return True  # positive definite: the common case, one LAPACK call
    except np.linalg.LinAlgError:
        pass
    # semi-definite at most: allowed only where a zero pivot belongs to a decoupled state
    n = P.shape[0]
    eps = 1e-14 * float(np.abs(np.diag(P)).max())
    L = np.zeros_like(P)
    for j in range(n):
        d = P[j, j] - L[j, :j] @ L[j, :j]
        below = P[j + 1:, j] - L[j + 1:, :j] @ L[j, :j]
        if d > eps:
            L[j, j] = math.sqrt(d)
            L[j + 1:, j] = below / L[j, j]
        elif not (d >= -eps and np.all(np.abs(below) <= eps)):
            return False
    return True


#: samples between eigenvalue checks of P (an 8×8 eigvalsh costs about half a compiled sample;
#: positive definiteness itself is checked at every sample)
EIG_EVERY = 100
SIDES = ("master", "slave")


class Health:
    """The tests that need more than one record: ``P`` healthy at every sample
    (`covariance_ok`), its eigenvalues every `EIG_EVERY` samples, and the innovation test
    failing on ``limits.max_failed_samples`` consecutive samples."""

    def __init__(self, limits: LimitsConfig):
        self.limits = limits
        self.failed = [0, 0]
        self.min_eig = [math.inf, math.inf]
        self.max_cond = [0.0, 0.0]
        self.seen = False

    def check(self, k: int, rec: StepRecord, covs: tuple) -> str | None:
        """Why the run has diverged at sample ``k``, or None."""
        for i, (y, q_hat) in enumerate(((rec.y_m, rec.q_m_hat), (rec.y_s, rec.q_s_hat))):
            fails = (rec.sample_status[i] == REJECTED
                     or float(np.abs(y - q_hat).max()) > self.limits.max_innovation)
            self.failed[i] = self.failed[i] + 1 if fails else 0
            if self.failed[i] >= self.limits.max_failed_samples:
                return (f"{SIDES[i]} innovation test failed on {self.failed[i]} consecutive "
                        f"samples (limits.max_failed_samples)")
        for i, P in enumerate(covs):
            if P is None:
                continue
            if not covariance_ok(P):
                return f"{SIDES[i]} EAOB covariance P is no longer positive definite"
            if k % EIG_EVERY == 0:
                eig = np.linalg.eigvalsh(P)
                self.seen = True
                self.min_eig[i] = min(self.min_eig[i], float(eig[0]))
                cond = float(eig[-1] / eig[0]) if eig[0] > 0.0 else math.inf
                self.max_cond[i] = max(self.max_cond[i], cond)
        return None

    def summary(self) -> dict | None:
        """`Trajectory.covariance`, or None without a covariance."""
        if not self.seen:
            return None
        return {"min_eigenvalue": self.min_eig, "max_condition": self.max_cond,
                "checked_every": EIG_EVERY}


def check_settled(t: np.ndarray, f_h: np.ndarray, f_e_hat: np.ndarray, window: float,
                  tolerance: float) -> str | None:
    """Why a completed run's force loop has not settled, or None.

    The master law (11)-(13) drives ``f̂_e`` to ``f_h`` with integral action, so once it has
    settled the mean of ``f_h − f̂_e`` over the final ``window`` seconds vanishes, with or
    without sensor noise; it must be within ``tolerance`` of ``max |f_h|`` there on each axis.
    (Sensor noise and the observer's own error are not settling failures: the metrics report
    them, and the steady-state tests check the true ``f_e`` of noise-free runs.)
    """
    last = t >= t[-1] - window + 1e-12
    err = np.abs(np.mean(f_h[last] - f_e_hat[last], axis=0))
    scale = max(float(np.abs(f_h[last]).max()), 1e-9)
    worst = int(np.argmax(err))
    if err[worst] > tolerance * scale:
        return (f"f_h - f_e^ over the last {window:g} s has mean {err[worst]:.3g} N on axis "
                f"{worst + 1}, {100 * err[worst] / scale:.1f}% of max |f_h| "
                f"(limits.settle_tolerance = {100 * tolerance:g}%)")
    return None


ENGINES = ("fast", "reference")


def compiled(sc: Scenario) -> bool:
    """Whether the compiled engine covers ``sc`` (the paper's arm, closed form, a spring)."""
    return closed_form(sc) and sc.environment.kind == "spring"


def simulate(sc: Scenario, seed: int | None = None, system: TeleopSystem | None = None,
             engine: str = "fast") -> Trajectory:
    """Simulate ``sc`` (with ``seed`` replacing ``sc.seed`` if given).

    ``status`` is ``"ok"`` (completed and settled), ``"unsettled"`` (completed, but the force
    loop has not brought f̂_e to f_h, `check_settled`) or ``"diverged"``: a run that
    diverges stops at the first unhealthy sample (`check_health`), and the trajectory then
    holds the samples before it, the time and the reason.

    ``engine="fast"`` runs the compiled twin (`teleobs.fast`) of the loop below where it
    exists (`compiled`: the closed-form 2-DOF arm and a spring); other scenarios run the
    readable loop, and on a Pinocchio arm (URDF robots) with the EAOB's filter operations
    compiled (`teleobs.fast.arm.ArmEaob`);
    ``"reference"`` runs this readable loop, as does any call given its own ``system`` (custom
    components are not compiled). Both give the same trajectory to round-off.
    """
    if seed is not None:
        sc = dataclasses.replace(sc, seed=seed)
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    if engine == "fast" and system is None and compiled(sc):
        from ..fast import run_fast

        # no fallback: numerical trouble is a divergence there too, anything else a bug
        arrays, status, t_div, reason, covariance = run_fast(sc)
        return _finish(sc, arrays, status, t_div, reason, covariance)
    if system is None:
        # not covered by the compiled loop: the readable loop, with the EAOB's filter
        # operations compiled for Pinocchio arms under engine="fast"
        eaob = ExtendedActiveObserver
        if engine == "fast" and not closed_form(sc):
            from ..fast.arm import ArmEaob as eaob
        system = build(sc, eaob)
    rng, fault_rng = generators(sc.seed)
    n_steps = int(math.floor(sc.duration / sc.dt + 1e-9)) + 1
    state = init(system)
    health = Health(sc.limits)
    columns: dict[str, np.ndarray] = {}
    status, t_div, reason = "ok", None, None
    k = 0
    with np.errstate(all="ignore"):
        for k in range(n_steps):
            try:
                state, rec = step(system, state, rng, fault_rng)
            except (np.linalg.LinAlgError, ZeroDivisionError, OverflowError, ValueError) as exc:
                # math.sin(inf) and friends: the state has already blown up
                status, t_div, reason = "diverged", k * sc.dt, f"{type(exc).__name__}: {exc}"
                break
            why = check_health(rec, sc.limits, sc.robot.kind == "planar2r")
            if why is None:
                why = health.check(k, rec, (getattr(state.obs_m, "P", None),
                                            getattr(state.obs_s, "P", None)))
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
    arrays = {name: col[:k] for name, col in columns.items()} if columns else _empty(system)
    return _finish(sc, arrays, status, t_div, reason, health.summary())


def _empty(system: TeleopSystem) -> dict[str, np.ndarray]:
    """The signals of a run that stopped before its first record, with their widths."""
    m = system.model
    width = {"n": m.nq, "m": m.n_task, "p": m.n_theta}
    kinds = {"z_m": "m", "z_s": "m", "f_h": "m", "f_e": "m", "f_h_hat": "m", "f_e_hat": "m",
             "theta_m_hat": "p", "theta_s_hat": "p"}
    return {name: np.empty((0,) if name == "t" else
                           (0, 2 if name == "sample_status" else width[kinds.get(name, "n")]))
            for name in SIGNALS}


def generators(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """The run's two generators: sensor noise (``default_rng(seed)``, as before faults
    existed) and sensor faults (a child spawned from the same seed)."""
    return (np.random.default_rng(seed),
            np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1,))))


def _finish(sc: Scenario, arrays: dict[str, np.ndarray], status: str, t_div: float | None,
            reason: str | None, covariance: dict | None) -> Trajectory:
    if status == "ok":
        why = check_settled(arrays["t"], arrays["f_h"], arrays["f_e_hat"], sc.limits.settle_window,
                            sc.limits.settle_tolerance)
        if why is not None:
            status, reason = "unsettled", why
    return Trajectory(**arrays, duration=sc.duration, dt=sc.dt, seed=sc.seed,
                      observer=sc.observer, status=status, t_diverged=t_div, reason=reason,
                      covariance=covariance, scenario_toml=dump_scenario(sc))


__all__ = ["Health", "check_health", "check_settled", "compiled", "covariance_ok", "generators",
           "simulate"]
