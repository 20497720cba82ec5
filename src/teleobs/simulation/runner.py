"""Run a scenario from start to end and collect a `Trajectory` (the engines: `engines`)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..scenarios import Scenario, dump_scenario
from .build import build_model, channel_kind
from .engines import Progress, choose
from .excitation import theta_excitation
from .system import TeleopSystem
from .trajectory import Trajectory


def check_settled(t: np.ndarray, f_h: np.ndarray, f_e_hat: np.ndarray, window: float,
                  tolerance: float) -> str | None:
    """Why a completed run's force loop has not settled, or None.

    The master law (11)-(13) drives ``f̂_e`` to ``f_h`` with integral action, so once it has
    settled the mean of ``f_h − f̂_e`` over the final ``window`` seconds vanishes, with or
    without sensor noise; it must be within ``tolerance`` of ``max |f_h|`` there on each axis
    (of 1 N where f_h is 0 there).
    (Sensor noise and the observer's own error are not settling failures: the metrics report
    them, and the steady-state tests check the true ``f_e`` of noise-free runs.)
    """
    last = t >= t[-1] - window + 1e-12
    err = np.abs(np.mean(f_h[last] - f_e_hat[last], axis=0))
    peak = float(np.abs(f_h[last]).max())
    # a zero f_h leaves no fraction to take: the tolerance is then taken of 1 N
    scale = peak if peak > 1e-9 else 1.0
    worst = int(np.argmax(err))
    if err[worst] > tolerance * scale:
        share = (f"{100 * err[worst] / scale:.1f}% of max |f_h| (limits.settle_tolerance = "
                 f"{100 * tolerance:g}%)" if scale == peak else
                 f"with f_h = 0 there (limits.settle_tolerance = {100 * tolerance:g}%, taken "
                 "of 1 N)")
        return (f"f_h - f_e^ over the last {window:g} s has mean {err[worst]:.3g} N on axis "
                f"{worst + 1}, {share}")
    return None


def check_oscillation(t: np.ndarray, v_s: np.ndarray, window: float,
                      limit: float) -> str | None:
    """Why a completed run still oscillates, or None: the stated instability rule of a run over
    a network channel (README, Delay). A run that settles has the slave at rest at the end, so
    the RMS of its joint speed ``‖v_s‖`` over the final ``window`` seconds is at most ``limit``
    of the run's peak speed; a growing or sustained oscillation (a limit cycle) is not."""
    speed = np.linalg.norm(v_s, axis=1)
    peak = float(speed.max(initial=0.0))
    if peak == 0.0:
        return None
    last = t >= t[-1] - window + 1e-12
    ratio = float(np.sqrt(np.mean(speed[last] ** 2))) / peak
    if ratio > limit:
        return (f"oscillating: the slave's speed RMS over the last {window:g} s is "
                f"{100 * ratio:.1f}% of its peak {peak:.3g} rad/s (limits.oscillation = "
                f"{100 * limit:g}%)")
    return None


class _Forward:
    """A progress callback that never goes back in time (a repeated time is passed on: the
    compiled engine reports 0 s while it compiles, so that a progress line's clock moves)."""

    def __init__(self, progress: Progress):
        self.progress = progress
        self.last = -float("inf")

    def __call__(self, t: float) -> None:
        if t >= self.last:
            self.last = t
            self.progress(t)


def simulate(sc: Scenario, seed: int | None = None, system: TeleopSystem | None = None,
             engine: str = "auto", progress: Progress | None = None) -> Trajectory:
    """Simulate ``sc`` (with ``seed`` replacing ``sc.seed`` if given) on ``engine``
    (`engines.CHOICES`; ``"auto"``: the fastest engine that supports ``sc``; a ``system`` of
    the caller's own components runs on the reference engine). The trajectory's ``engine``
    says which ran; an engine that cannot run ``sc`` raises `engines.EngineError`.

    ``status`` is ``"ok"`` (completed and settled), ``"unsettled"`` (completed, but the force
    loop has not brought f̂_e to f_h, `check_settled`, or, over a network channel or with a
    coupling method, the slave still oscillates, `check_oscillation`) or ``"diverged"``: a run that
    diverges stops at the first unhealthy sample (`health`), and the trajectory then holds
    the samples before it, the time and the reason.

    ``progress``, when given, sees the simulated time reached (seconds, strictly increasing)
    while the run goes on, about every `engines.PROGRESS_EVERY` s of wall time, and last the
    time of the run's last sample; it changes nothing of the run.
    """
    if seed is not None:
        sc = dataclasses.replace(sc, seed=seed)
    runner = choose(sc, engine, custom=system is not None)
    forward = None if progress is None else _Forward(progress)
    out = runner.run(sc, system, forward)
    signals = out.layout.split(out.rec)
    # the one derived signal: the loop leaves its columns, both engines get it from here
    model = system.model if system is not None else build_model(sc)
    theta_excitation(model, signals, sc.dt, sc.limits.excitation_window,
                     out=signals["theta_excitation"])
    if forward is not None and len(signals["t"]):
        forward(float(signals["t"][-1]))
    status, reason = out.status, out.reason
    if status == "ok":
        why = check_settled(signals["t"], signals["f_h"], signals["f_e_hat"],
                            sc.limits.settle_window, sc.limits.settle_tolerance)
        if why is None and (channel_kind(sc) != "ideal" or sc.channel.method != "none"):
            why = check_oscillation(signals["t"], signals["v_s"], sc.limits.settle_window,
                                    sc.limits.oscillation)
        if why is not None:
            status, reason = "unsettled", why
    return Trajectory(signals=signals, duration=sc.duration, dt=sc.dt, seed=sc.seed,
                      observer=sc.observer, status=status, t_diverged=out.t_diverged,
                      reason=reason, covariance=out.covariance, channel=out.channel,
                      packets=out.packets, engine=runner.name,
                      scenario_toml=dump_scenario(sc))


__all__ = ["check_oscillation", "check_settled", "simulate"]
