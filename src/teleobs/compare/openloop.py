"""Open-loop cases of `teleobs compare`: one observer watching one true arm.

The arm is the paper's 2-DOF arm at ``Q0`` (away from the singularity at q = 0) with the true
θ, and the observer has `PRESET`'s tuning (the paper's for the noisy runs' σ² = 1e-5). The
step alone also runs on another preset's arm and tuning, on either side (the matched-delay
calibration of each closed-loop preset, `tuning`). The harness, not a controller, chooses the
torque: over each sample period it holds ``τ = g(q_k) − s Jᵀ(q_k) f_k + τ_swing(t_k)`` and
the force ``f_k`` (zero-order hold, as the torque); the arm feels ``τ + s Jᵀ(q_k) f_k``
(s = −1 on the slave, +1 on the master, (15)) and the observer is told ``τ`` only. The cases
(`CASES`):

- ``step``: ``f = F`` from ``T_STEP`` on, the arm held still;
- ``sine``: ``f = F sin(2π t)`` (1 Hz), the arm held still;
- ``zero``: no force, the arm swung by ``τ_swing = (0.8 sin 2t, 0.5 cos 3t)`` N·m, ±0.5 rad
  about ``Q0``;
- ``inertia``: the step on the same swing (the arm moves as in ``zero``), every model's θ̂
  20% high (``model.theta_scale = 1.2``): only the EAOB estimates θ.

Measures (`measure`): t50 (of the step's `progress`, f̂ projected on F, linear between
samples), overshoot, bias and drift over the settled window (from ``T_STEP`` + five time
constants ``t50 / ln 2``), RMSE over the whole run, and, against the noise-free run of the
same case, the noise's standard deviation in f̂ over the settled window.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..interaction.environment import Spring
from ..observers import OBSERVERS, Measurement
from ..plant import JointState, PositionSensor, RobotPlant
from ..scenarios import Scenario, load_scenario
from ..simulation.build import MASTER, SLAVE, build_model, true_theta

CASES: dict[str, str] = {
    "step": "force step F = (2, −1.5) N at 0.2 s, arm held still",
    "sine": "force F sin(2π t), 1 Hz, arm held still",
    "zero": "no force, arm swung through ±0.5 rad by a torque",
    "inertia": "the force step on the swinging arm, every model's θ̂ 20% high",
}
Q0 = (0.3, 1.2)
F = np.array([2.0, -1.5])
T_STEP = 0.2
DURATION = 3.0
SIGMA2 = 1e-5  # rad², the noisy runs' sensor variance (the paper's noise)
#: the settled window must be at least this long for a bias or a noise figure (s)
MIN_WINDOW = 0.25
LIMIT = 1e4  # N: a larger |f̂| counts as diverged


#: the preset whose observer tuning the open-loop cases use: the paper's for σ² = 1e-5
PRESET = "paper/noise"
_F3 = (2.0, -1.5, 1.0)


def base_scenario(observer: str, overrides: dict[str, Any] | None = None,
                  preset: str = PRESET) -> Scenario:
    """The scenario an open-loop observer is built from: ``preset``'s tuning with
    ``observer``, the exact model (``model.theta_scale = 1``, no slave payload), the 2-DOF arm
    at ``Q0`` (another arm at its own ``robot.q0``), then ``overrides``."""
    base = load_scenario(preset)
    fixed: dict[str, Any] = {"observer": observer, "model.theta_scale": 1.0,
                             "robot.slave_theta": []}
    if base.robot.kind == "planar2r":
        fixed["robot.q0"] = list(Q0)
    return load_scenario(preset, {**fixed, **(overrides or {})})


def force_vector(m: int) -> np.ndarray:
    """The step's force on ``m`` task axes: ``F`` on the 2-DOF arm, (2, −1.5, 1) N cut to m."""
    return np.array(_F3[:m], dtype=float)


def _force(case: str, t: float, Fm: np.ndarray) -> np.ndarray:
    if case in ("step", "inertia"):
        return Fm.copy() if t >= T_STEP - 1e-9 else np.zeros(Fm.size)
    if case == "sine":
        return Fm * math.sin(2.0 * math.pi * t)
    return np.zeros(Fm.size)


def _swing(case: str, t: float) -> np.ndarray:
    """The 2-DOF arm's swing torque (N·m): ±0.5 rad about ``Q0``, clear of q2 = 0."""
    if case in ("zero", "inertia"):
        return np.array([0.8 * math.sin(2.0 * t), 0.5 * math.cos(3.0 * t)])
    return np.zeros(2)


@dataclass(frozen=True)
class OpenLoopRun:
    """Time-major signals of one open-loop run: ``t`` (steps,), the joint positions ``q``
    (steps, n), true ``f`` and estimate ``f_hat`` (steps, m) in N, the step's force ``step``
    (m,); ``status`` ``"ok"`` or ``"diverged"`` (an estimate non-finite or above `LIMIT`, or
    the observer gave up, e.g. a covariance no longer positive definite; the signals then
    stop before that sample, and ``reason`` says why)."""

    t: np.ndarray
    f: np.ndarray
    f_hat: np.ndarray
    status: str
    reason: str = ""
    q: np.ndarray | None = None
    step: np.ndarray | None = None


def run(case: str, observer: str, overrides: dict[str, Any] | None = None,
        seed: int | None = None, duration: float = DURATION, preset: str = PRESET,
        side: str = "slave") -> OpenLoopRun:
    """One open-loop run of ``case`` (`CASES`) with ``side``'s observer of ``preset``'s
    tuning (`base_scenario`); ``seed`` None: noise-free, else σ² = `SIGMA2` from
    ``numpy.random.default_rng(seed)``. The arm feels ``τ + s Jᵀ f`` (s = −1 on the slave,
    +1 on the master, as in (15)) and the observer is told ``τ``."""
    if case not in CASES:
        raise ValueError(f"case = {case!r}: not one of {', '.join(CASES)}")
    if side not in ("master", "slave"):
        raise ValueError(f"side = {side!r}: not master or slave")
    extra = {"model.theta_scale": 1.2} if case == "inertia" else {}
    sc = base_scenario(observer, {**extra, **(overrides or {})}, preset)
    sc = dataclasses.replace(sc, duration=duration)
    model = build_model(sc)
    truth = model.instance()
    n, m = truth.nq, truth.n_task
    if case in ("zero", "inertia") and (n, m) != (2, 2):
        raise ValueError(f"case {case!r} swings the 2-DOF arm: not for {preset}'s arm")
    sign = SLAVE if side == "slave" else MASTER
    theta = true_theta(sc, side)
    plant = RobotPlant(model.instance(), theta, Spring(0.0, np.zeros(m)), sign, 4)
    obs = OBSERVERS[observer].from_scenario(sc, model.instance(), side, sign)
    sensor = PositionSensor(SIGMA2 if seed is not None else 0.0)
    rng = np.random.default_rng(0 if seed is None else seed)
    Fm = force_vector(m)
    dt, steps = sc.dt, int(round(duration / sc.dt)) + 1
    x = JointState(np.array(sc.robot.q0, float), np.zeros(n))
    state = obs.init(x.q.copy(), x.v.copy(), 0.0)
    t_out, q_out = np.zeros(steps), np.zeros((steps, n))
    f_out, fh_out = np.zeros((steps, m)), np.zeros((steps, m))
    held, status, reason = np.zeros(n), "ok", ""
    k = 0
    for k in range(steps):
        t = k * dt
        y = sensor.measure(x.q, rng)
        f_now = _force(case, t, Fm)
        try:
            state, est = obs.step(state, Measurement(t, y, held))
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            status, reason = "diverged", f"{type(exc).__name__}: {exc}"
            break
        t_out[k], q_out[k], f_out[k], fh_out[k] = t, x.q, f_now, est.f
        if not (np.isfinite(est.f).all() and np.abs(est.f).max() <= LIMIT):
            status, reason = "diverged", f"|f̂| above {LIMIT:g} N or not finite"
            break
        # s Jᵀ f: the force's joint torque over the period, which τ cancels (the arm is held
        # still, or swings as without the force)
        ext = sign * truth.jacobian(x.q).T @ f_now
        held = truth.gravity(x.q, theta) - ext
        if n == 2 and m == 2:
            held = held + _swing(case, t)
        x = plant.step(x, held + ext, t, dt)
    else:
        k = steps
    n_out = k if status == "diverged" else steps
    return OpenLoopRun(t_out[:n_out], f_out[:n_out], fh_out[:n_out], status, reason,
                       q_out[:n_out], Fm)


def progress(r: OpenLoopRun, step: np.ndarray | None = None) -> np.ndarray:
    """The estimate's progress along the step, ``f̂·F / ‖F‖²`` (1 when f̂ = F), (steps,);
    ``F`` the run's own step unless given."""
    F_ = _step_of(r, step)
    return r.f_hat @ F_ / float(F_ @ F_)


def _step_of(r: OpenLoopRun, step: np.ndarray | None) -> np.ndarray:
    if step is not None:
        return step
    return r.step if r.step is not None else F


def t50(r: OpenLoopRun, step: np.ndarray | None = None, t0: float = T_STEP) -> float:
    """The time from ``t0`` at which `progress` first reaches 1/2 (linear between samples);
    NaN when it never does."""
    after = r.t >= t0 - 1e-9
    t, x = r.t[after], progress(r, step)[after]
    above = np.nonzero(x >= 0.5)[0]
    if above.size == 0:
        return math.nan
    i = int(above[0])
    if i == 0:
        return float(t[0] - t0)
    # the crossing between samples i − 1 and i
    a, b = x[i - 1], x[i]
    return float(t[i - 1] + (0.5 - a) / (b - a) * (t[i] - t[i - 1]) - t0)


def overshoot(r: OpenLoopRun, step: np.ndarray | None = None, t0: float = T_STEP) -> float:
    """Largest `progress` − 1 after ``t0`` (0 when f̂ never passes F along it)."""
    x = progress(r, step)[r.t >= t0 - 1e-9]
    return float(max(0.0, x.max() - 1.0)) if x.size else math.nan


def settled(r: OpenLoopRun, t_50: float) -> np.ndarray:
    """The samples from five time constants (``t50 / ln 2``) after the step to the end; none
    when fewer than `MIN_WINDOW` seconds remain."""
    start = T_STEP + 5.0 * t_50 / math.log(2.0) if math.isfinite(t_50) else math.inf
    window = r.t >= start
    if r.t.size == 0 or r.t[-1] - start < MIN_WINDOW:
        return np.zeros(r.t.size, dtype=bool)
    return window


def measure(clean: OpenLoopRun, t_50: float, noisy: list[OpenLoopRun] | None = None,
            periodic: bool = False) -> dict[str, Any]:
    """The numbers of one case for one observer and tuning. From the noise-free run over the
    settled window (`settled`; ``window`` says whether there is one): the ``error`` (RMS over
    axes and samples), and, unless the case is ``periodic`` (a force or a swing that repeats,
    whose mean over a window of no whole number of periods means nothing), the ``bias`` (the
    largest axis's |mean error|) and the ``drift`` (the largest axis's change of the mean
    error from the window's first half to its second); the RMSE over the whole run. Per noisy
    run (same case, same length): RMSE and the noise std (RMS over axes of the std of
    f̂_noisy − f̂_clean over the settled window). ``t_50``: the observer's step t50 for this
    tuning (it sets the window)."""
    w = settled(clean, t_50)
    err = clean.f_hat - clean.f
    failed = [r.reason for r in [clean, *(noisy or [])] if r.status != "ok"]
    bias = drift = error = math.nan
    if w.any():
        e = err[w]
        error = float(np.sqrt(np.mean(e ** 2)))
        if not periodic:
            half = e.shape[0] // 2
            bias = float(np.abs(e.mean(axis=0)).max())
            drift = float(np.abs(e[half:].mean(axis=0) - e[:half].mean(axis=0)).max())
    out: dict[str, Any] = {
        "status": clean.status, "reason": failed[0] if failed else "",
        "window": bool(w.any()),
        "rmse_clean": float(np.sqrt(np.mean(err ** 2))) if err.size else math.nan,
        "error": error, "bias": bias, "drift": drift,
        "rmse": [], "noise_std": [], "noisy_status": [],
    }
    for r in noisy or []:
        out["noisy_status"].append(r.status)
        if r.status != "ok" or clean.status != "ok":
            out["rmse"].append(math.nan)
            out["noise_std"].append(math.nan)
            continue
        e = r.f_hat - r.f
        out["rmse"].append(float(np.sqrt(np.mean(e ** 2))))
        d = (r.f_hat - clean.f_hat)[w]
        out["noise_std"].append(float(np.sqrt(np.mean(d.std(axis=0) ** 2))) if w.any()
                                else math.nan)
    return out


__all__ = ["CASES", "DURATION", "F", "OpenLoopRun", "PRESET", "Q0", "SIGMA2", "T_STEP",
           "base_scenario", "force_vector", "measure", "overshoot", "progress", "run", "settled",
           "t50"]
