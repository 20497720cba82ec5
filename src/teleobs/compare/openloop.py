"""Open-loop cases of `teleobs compare`: one slave-side observer watching one true arm.

The arm is the paper's 2-DOF arm at ``Q0`` (away from the singularity at q = 0) with the true
θ. The harness, not a controller, chooses the torque: over each sample period it holds
``τ = g(q_k) + τ_motion(t_k)`` and the external force ``f_k`` (zero-order hold, as the torque);
the arm is integrated with ``τ − Jᵀ(q_k) f_k`` (the slave's sign, (15b)) and the observer is
told ``τ`` only. The cases (`CASES`):

- ``step``: ``f = F`` from ``T_STEP`` on, and ``τ_motion = −Jᵀ(q_k) f_k`` holds the arm still;
- ``sine``: ``f = F sin(2π t)`` (1 Hz), the arm held the same way;
- ``zero``: no force, the arm swung by ``τ_motion = (0.8 sin 2t, 0.5 cos 3t)`` N·m;
- ``inertia``: the step of ``step`` on the swinging arm of ``zero``, every model's θ̂ 20% high
  (``model.theta_scale = 1.2``): only the EAOB estimates θ.

Measures of one run (`measure`): t50 (of the step's `progress`, f̂ projected on F, linear
between samples), overshoot, bias (the mean error over the settled window, from ``T_STEP`` +
five time constants ``t50 / ln 2``), RMSE over the whole run, and, against the noise-free run
of the same case, the noise's standard deviation in f̂ over the settled window.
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
from ..simulation.build import SLAVE, build_model, true_theta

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


def base_scenario(observer: str, overrides: dict[str, Any] | None = None) -> Scenario:
    """The scenario the open-loop observer is built from: ``paper/nominal`` at ``Q0`` with
    ``observer`` and ``overrides`` (its tuning)."""
    return load_scenario("paper/nominal", {"observer": observer, "robot.q0": list(Q0),
                                           **(overrides or {})})


def _force(case: str, t: float) -> np.ndarray:
    if case in ("step", "inertia"):
        return F.copy() if t >= T_STEP - 1e-9 else np.zeros(2)
    if case == "sine":
        return F * math.sin(2.0 * math.pi * t)
    return np.zeros(2)


def _motion(case: str, t: float) -> np.ndarray:
    if case in ("zero", "inertia"):
        return np.array([0.8 * math.sin(2.0 * t), 0.5 * math.cos(3.0 * t)])
    return np.zeros(2)


@dataclass(frozen=True)
class OpenLoopRun:
    """Time-major signals of one open-loop run: ``t`` (steps,), true ``f`` and estimate
    ``f_hat`` (steps, m) in N; ``status`` ``"ok"`` or ``"diverged"`` (an estimate non-finite
    or above `LIMIT`, or the observer gave up, e.g. a covariance no longer positive definite;
    the signals then stop before that sample, and ``reason`` says why)."""

    t: np.ndarray
    f: np.ndarray
    f_hat: np.ndarray
    status: str
    reason: str = ""


def run(case: str, observer: str, overrides: dict[str, Any] | None = None,
        seed: int | None = None, duration: float = DURATION) -> OpenLoopRun:
    """One open-loop run of ``case`` (`CASES`); ``seed`` None: noise-free, else σ² = `SIGMA2`
    from ``numpy.random.default_rng(seed)``."""
    if case not in CASES:
        raise ValueError(f"case = {case!r}: not one of {', '.join(CASES)}")
    extra = {"model.theta_scale": 1.2} if case == "inertia" else {}
    sc = base_scenario(observer, {**extra, **(overrides or {})})
    sc = dataclasses.replace(sc, duration=duration)
    model = build_model(sc)
    truth = model.instance()
    theta = true_theta(sc, "slave")
    plant = RobotPlant(model.instance(), theta, Spring(0.0, np.zeros(2)), SLAVE, 4)
    obs = OBSERVERS[observer].from_scenario(sc, model.instance(), "slave", SLAVE)
    sensor = PositionSensor(SIGMA2 if seed is not None else 0.0)
    rng = np.random.default_rng(0 if seed is None else seed)
    dt, steps = sc.dt, int(round(duration / sc.dt)) + 1
    x = JointState(np.array(Q0, float), np.zeros(2))
    state = obs.init(x.q.copy(), x.v.copy(), 0.0)
    t_out, f_out, fh_out = np.zeros(steps), np.zeros((steps, 2)), np.zeros((steps, 2))
    held, status, reason = np.zeros(2), "ok", ""
    k = 0
    for k in range(steps):
        t = k * dt
        y = sensor.measure(x.q, rng)
        f_now = _force(case, t)
        try:
            state, est = obs.step(state, Measurement(t, y, held))
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            status, reason = "diverged", f"{type(exc).__name__}: {exc}"
            break
        t_out[k], f_out[k], fh_out[k] = t, f_now, est.f
        if not (np.isfinite(est.f).all() and np.abs(est.f).max() <= LIMIT):
            status, reason = "diverged", f"|f̂| above {LIMIT:g} N or not finite"
            break
        J = truth.jacobian(x.q)
        motion = _motion(case, t)
        if case in ("step", "sine"):
            motion = motion + J.T @ f_now  # τ_motion = −s Jᵀ f: the arm stays where it is
        held = truth.gravity(x.q, theta) + motion
        # the arm feels τ + s Jᵀ f with s = −1, both held over the period
        x = plant.step(x, held - J.T @ f_now, t, dt)
    else:
        k = steps
    n = k if status == "diverged" else steps
    return OpenLoopRun(t_out[:n], f_out[:n], fh_out[:n], status, reason)


def progress(r: OpenLoopRun, step: np.ndarray = F) -> np.ndarray:
    """The estimate's progress along the step, ``f̂·F / ‖F‖²`` (1 when f̂ = F), (steps,)."""
    return r.f_hat @ step / float(step @ step)


def t50(r: OpenLoopRun, step: np.ndarray = F, t0: float = T_STEP) -> float:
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


def overshoot(r: OpenLoopRun, step: np.ndarray = F, t0: float = T_STEP) -> float:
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


def measure(clean: OpenLoopRun, t_50: float, noisy: list[OpenLoopRun] | None = None
            ) -> dict[str, Any]:
    """The numbers of one case for one observer and tuning: the noise-free run's bias (largest
    axis's |mean error| over `settled`), RMSE (whole run) and, per noisy run (same case, same
    length), RMSE and the noise std (RMS over axes of the std of f̂_noisy − f̂_clean over the
    settled window). ``t_50``: the observer's step t50 for this tuning (sets the window)."""
    w = settled(clean, t_50)
    err = clean.f_hat - clean.f
    failed = [r.reason for r in [clean, *(noisy or [])] if r.status != "ok"]
    out: dict[str, Any] = {
        "status": clean.status, "reason": failed[0] if failed else "",
        "rmse_clean": float(np.sqrt(np.mean(err ** 2))) if err.size else math.nan,
        "bias": float(np.abs(err[w].mean(axis=0)).max()) if w.any() else math.nan,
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


__all__ = ["CASES", "DURATION", "F", "OpenLoopRun", "Q0", "SIGMA2", "T_STEP", "base_scenario",
           "measure", "overshoot", "progress", "run", "settled", "t50"]
