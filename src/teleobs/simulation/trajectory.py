"""A run's result: named, time-major signals in SI units, plus how the run ended.

Row ``k`` holds the samples at ``t[k] = k·dt``: the true state and forces at that instant, the
observers' estimates after using that instant's sample, and the torques then computed and held
over ``[t[k], t[k] + dt)``. A diverged run keeps only the rows before the divergence, so no
saved array holds a NaN.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from .._types import Matrix

#: signal name -> (unit, meaning); every one is an array with one row per sample.
SIGNALS: dict[str, tuple[str, str]] = {
    "t": ("s", "sample time"),
    "q_m": ("rad", "master joint positions (true)"),
    "v_m": ("rad/s", "master joint velocities (true)"),
    "q_s": ("rad", "slave joint positions (true)"),
    "v_s": ("rad/s", "slave joint velocities (true)"),
    "y_m": ("rad", "master position samples (y = q + noise; the last one that arrived)"),
    "y_s": ("rad", "slave position samples (the last one that arrived)"),
    "q_m_hat": ("rad", "master observer's joint positions"),
    "v_m_hat": ("rad/s", "master observer's joint velocities"),
    "q_s_hat": ("rad", "slave observer's joint positions"),
    "v_s_hat": ("rad/s", "slave observer's joint velocities"),
    "z_m": ("m", "master end-effector position (true)"),
    "z_s": ("m", "slave end-effector position (true)"),
    "f_h": ("N", "operator force on the master (true)"),
    "f_e": ("N", "environment force on the slave (true)"),
    "f_h_hat": ("N", "master observer's operator force"),
    "f_e_hat": ("N", "slave observer's environment force"),
    "theta_m_hat": ("kg·m²", "master observer's θ (Nicosia: the fixed nominal θ)"),
    "theta_s_hat": ("kg·m²", "slave observer's θ (Nicosia: the fixed nominal θ)"),
    "tau_m": ("N·m", "master torque held over [t, t + dt)"),
    "tau_s": ("N·m", "slave torque held over [t, t + dt)"),
    "sample_status": ("-", "how the [master, slave] observer used its sample: 0 used, "
                      "1 missing (predict only), 2 rejected by the innovation gate"),
}


@dataclass(frozen=True)
class Trajectory:
    """Time-major signals (see `SIGNALS`) and the run's outcome.

    ``status`` is ``"ok"``, ``"unsettled"`` or ``"diverged"`` (`simulation.runner.simulate`);
    ``reason`` says why a run is not ok, ``t_diverged`` (s) when it diverged, and the arrays of
    a diverged run stop at the last good sample. ``covariance`` (EAOB runs; None for Nicosia)
    holds the health of each side's ``P``: ``min_eigenvalue`` and ``max_condition`` seen,
    ``[master, slave]``, checked every ``checked_every`` samples (positive definiteness is
    checked at every sample). ``scenario_toml``
    is the fully resolved scenario that produced the run; ``seed`` its seed.
    """

    t: np.ndarray
    q_m: Matrix
    v_m: Matrix
    q_s: Matrix
    v_s: Matrix
    y_m: Matrix
    y_s: Matrix
    q_m_hat: Matrix
    v_m_hat: Matrix
    q_s_hat: Matrix
    v_s_hat: Matrix
    z_m: Matrix
    z_s: Matrix
    f_h: Matrix
    f_e: Matrix
    f_h_hat: Matrix
    f_e_hat: Matrix
    theta_m_hat: Matrix
    theta_s_hat: Matrix
    tau_m: Matrix
    tau_s: Matrix
    sample_status: Matrix
    duration: float
    dt: float
    seed: int
    observer: str
    status: str = "ok"
    t_diverged: float | None = None
    reason: str | None = None
    covariance: dict | None = None
    scenario_toml: str = field(default="", repr=False)

    @property
    def n_steps(self) -> int:
        """Number of recorded samples."""
        return int(self.t.size)

    def save(self, path: str | Path) -> None:
        """Write ``path`` (an ``.npz``): every signal plus the outcome as JSON metadata."""
        arrays = {name: getattr(self, name) for name in SIGNALS}
        meta = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in SIGNALS}
        np.savez_compressed(path, **arrays, meta=np.array(json.dumps(meta)))

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read a file written by `save`."""
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in SIGNALS}
            meta = json.loads(str(data["meta"]))
        return cls(**arrays, **meta)


__all__ = ["SIGNALS", "Trajectory"]
