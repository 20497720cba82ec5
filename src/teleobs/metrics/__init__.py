"""Scores of a run, computed from its `Trajectory` alone (a saved run can be re-scored).

Per task axis, over the whole run and over its second half (``t ≥ duration / 2``):

- ``force_tracking_rms``: RMS of ``f_h − f̂_e`` (N), what the master's force law regulates;
- ``f_h_estimation_rms``: RMS of ``f_h − f̂_h`` (N);
- ``f_e_estimation_rms``: RMS of ``f_e − f̂_e`` (N);
- ``position_tracking_rms``: RMS of ``Z_m − Z_s`` (m), master–slave task-space error.

Plus the initial and final ``θ̂`` of each side, the final true and estimated forces, the
outcome, ``samples`` (per side: ``missing`` and ``rejected`` counts, `Trajectory.sample_status`)
and ``covariance`` (EAOB: smallest eigenvalue and largest condition number of ``P`` seen), and
``energy`` (`energy_audit`: the physical energy with the true forces, which only a simulator
can compute), ``theta_excitation`` (`excitation_metrics`: whether Theorem 1's excitation of
θ held along the run) and ``cartesian`` (`cartesian_metrics`: the joint-torque-to-force map and
how much it was damped).
For a diverged run the scores cover the samples before the divergence; a window with no sample
scores ``null``.
"""

from __future__ import annotations

import math
import tomllib
from typing import Any

import numpy as np

from ..observers import OBSERVERS
from ..observers.cartesian import map_settings, regularisation
from ..scenarios import ScenarioError, scenario_from_dict
from ..scenarios.config import LimitsConfig
from ..simulation.build import build_model
from ..simulation.runner import check_oscillation
from ..simulation.trajectory import Trajectory

ERRORS = {
    "force_tracking_rms": ("f_h", "f_e_hat"),
    "f_h_estimation_rms": ("f_h", "f_h_hat"),
    "f_e_estimation_rms": ("f_e", "f_e_hat"),
    "position_tracking_rms": ("z_m", "z_s"),
}


def rms(x: np.ndarray) -> list[float | None]:
    """Per-column RMS of a (steps, m) array; None for each column when there are no rows."""
    if x.shape[0] == 0:
        return [None] * x.shape[1]
    return [float(v) for v in np.sqrt(np.mean(x**2, axis=0))]


def energy_audit(traj: Trajectory) -> dict[str, Any]:
    """The energy the true forces put through the teleoperator (J): ``operator_in`` =
    ``∫ f_h · Ż_m dt`` (into the master from the operator), ``environment_in`` = ``∫ f_e · Ż_s dt``
    (into the environment from the slave; ``f_e`` is the slave's force on it), and
    ``teleoperator`` = their difference over time (``final``, ``min``): the energy the master,
    the slave, their controllers and the channel have absorbed. A passive teleoperator that
    starts at rest keeps it ≥ 0; a negative minimum means it generated energy.

    Ż by central differences of the recorded Z (second order), the integrals by the trapezoid
    rule; None for a run of fewer than 3 samples."""
    if traj.n_steps < 3:
        return {"operator_in": None, "environment_in": None,
                "teleoperator": {"final": None, "min": None}}
    from scipy.integrate import cumulative_trapezoid

    t = traj.t
    # P = f · Ż per sample, summed over the task axes
    p_h = np.sum(traj.f_h * np.gradient(traj.z_m, t, axis=0), axis=1)
    p_e = np.sum(traj.f_e * np.gradient(traj.z_s, t, axis=0), axis=1)
    e_h = cumulative_trapezoid(p_h, t, initial=0.0)
    e_e = cumulative_trapezoid(p_e, t, initial=0.0)
    net = e_h - e_e
    return {"operator_in": float(e_h[-1]), "environment_in": float(e_e[-1]),
            "teleoperator": {"final": float(net[-1]), "min": float(net.min())}}


def channel_metrics(traj: Trajectory) -> dict[str, Any] | None:
    """``metrics.json``'s ``channel`` section: per direction the packet counts and ages
    (`channel.network.NetworkChannel.summary`), and the channel's books on the signals that
    cross it (`channel.coupling`): ``energy_min`` and ``energy_final`` of ``e_channel`` (J), the
    observed energies' minima per port (J) and, per port, the share of samples the passivity
    controller acted and the samples it was saturated. None on the ideal channel without a
    coupling method (the paper's) — and when nothing was recorded."""
    if traj.n_steps == 0:
        return traj.channel
    pc = traj.pc_active
    books = {
        "energy_min": float(traj.e_channel.min()),
        "energy_final": float(traj.e_channel[-1]),
        "observed_min": {side: float(traj.e_observed[:, i].min())
                         for i, side in enumerate(("master", "slave"))},
        "pc_acted": {side: float(np.mean(pc[:, i] > 0)) for i, side in
                     enumerate(("master", "slave"))},
        "pc_saturated": {side: int(np.sum(pc[:, i] == 2)) for i, side in
                         enumerate(("master", "slave"))},
    }
    method = _method(traj)
    if traj.channel is None and method == "none":
        return None
    return {"method": method, "stable": stable(traj), **(traj.channel or {}), **books}


def stable(traj: Trajectory, window: float = 1.0, limit: float = 0.01) -> bool:
    """The stated stability rule (README, Delay): the run did not diverge and its slave does
    not still oscillate at the end (`simulation.runner.check_oscillation`: speed RMS over the
    final ``window`` s at most ``limit`` of its peak)."""
    return (traj.status != "diverged" and traj.n_steps > 0
            and check_oscillation(traj.t, traj.v_s, window, limit) is None)


def _method(traj: Trajectory) -> str:
    try:
        return str(tomllib.loads(traj.scenario_toml).get("channel", {}).get("method", "none"))
    except (tomllib.TOMLDecodeError, AttributeError, TypeError):
        return "none"


def excitation_metrics(traj: Trajectory) -> dict[str, Any]:
    """Theorem 1 along the run (`simulation.excitation`): per side the smallest
    ``theta_excitation`` after the first window, the share of those samples below the
    threshold, and ``identifiable``: never below it (None for a run shorter than a window)."""
    try:
        limits = tomllib.loads(traj.scenario_toml).get("limits", {})
    except (tomllib.TOMLDecodeError, AttributeError, TypeError):
        limits = {}
    window = float(limits.get("excitation_window", LimitsConfig().excitation_window))
    threshold = float(limits.get("excitation_threshold", LimitsConfig().excitation_threshold))
    after = traj.t >= window - 1e-12
    out: dict[str, Any] = {"window": window, "threshold": threshold}
    for key in ("min", "share_below", "identifiable"):
        out[key] = {}
    for i, side in enumerate(("master", "slave")):
        e = traj.theta_excitation[after, i]
        out["min"][side] = float(e.min()) if e.size else None
        out["share_below"][side] = float(np.mean(e < threshold)) if e.size else None
        out["identifiable"][side] = bool(e.min() >= threshold) if e.size else None
    return out


def cartesian_metrics(traj: Trajectory) -> dict[str, Any] | None:
    """The map from joint torques to forces (`observers.cartesian`): ``native`` for the
    observers that estimate ``f`` itself, else the map, its threshold and damping and per side
    the smallest σ_min(J(q̂)), the share of samples damped and the largest λ used (the map is
    evaluated at q̂, so this is computed from the record). None without a scenario."""
    try:
        sc = scenario_from_dict(tomllib.loads(traj.scenario_toml))
    except (tomllib.TOMLDecodeError, ScenarioError, AttributeError, TypeError):
        return None
    if getattr(OBSERVERS[sc.observer], "native_force", False):
        return {"map": "native"}
    settings = map_settings(sc.cartesian)
    model = build_model(sc)
    out: dict[str, Any] = {"map": sc.cartesian.map, **settings}
    for side, name in (("master", "q_m_hat"), ("slave", "q_s_hat")):
        out[side] = regularisation(model, getattr(traj, name), settings["singular_threshold"],
                                   settings["damping"])
    return out


def compute_metrics(traj: Trajectory) -> dict[str, Any]:
    """The metrics dictionary written to ``metrics.json`` (module docstring)."""
    # huge values (a 1e300 N/m wall) overflow in the sums: a non-finite score is written as
    # null (`finite_or_none`), not warned about
    with np.errstate(over="ignore", invalid="ignore"):
        return _metrics(traj)


def _metrics(traj: Trajectory) -> dict[str, Any]:
    second = traj.t >= 0.5 * traj.duration - 1e-12
    out: dict[str, Any] = {
        "status": traj.status,
        "t_diverged": traj.t_diverged,
        "reason": traj.reason,
        "observer": traj.observer,
        "engine": traj.engine,
        "seed": traj.seed,
        "duration": traj.duration,
        "simulated": float(traj.t[-1]) if traj.n_steps else 0.0,
    }
    for name, (a, b) in ERRORS.items():
        err = getattr(traj, a) - getattr(traj, b)
        out[name] = {"whole": rms(err), "second_half": rms(err[second])}
    if traj.n_steps:
        out["initial_theta_m_hat"] = traj.theta_m_hat[0].tolist()
        out["initial_theta_s_hat"] = traj.theta_s_hat[0].tolist()
    status = traj.sample_status
    out["samples"] = {side: {"missing": int(np.sum(status[:, i] == 1)),
                             "rejected": int(np.sum(status[:, i] == 2))}
                      for i, side in enumerate(("master", "slave"))}
    out["covariance"] = traj.covariance
    out["theta_excitation"] = excitation_metrics(traj)
    out["cartesian"] = cartesian_metrics(traj)
    out["channel"] = channel_metrics(traj)
    out["energy"] = energy_audit(traj)
    last = -1 if traj.n_steps else None
    for name in ("theta_m_hat", "theta_s_hat", "f_h", "f_e", "f_h_hat", "f_e_hat", "z_s"):
        out[f"final_{name}"] = (getattr(traj, name)[last].tolist() if last is not None
                                else None)
    return out


def finite_or_none(x: Any) -> Any:
    """JSON-safe copy: non-finite floats become None."""
    if isinstance(x, dict):
        return {k: finite_or_none(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [finite_or_none(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


__all__ = ["ERRORS", "cartesian_metrics", "compute_metrics", "excitation_metrics",
           "finite_or_none", "rms"]
