"""A run's result: named, time-major signals in SI units, plus how the run ended.

Row ``k`` holds the samples at ``t[k] = k·dt``: the true state and forces at that instant, the
observers' estimates after using that instant's sample, and the torques then computed and held
over ``[t[k], t[k] + dt)``. A diverged run keeps only the rows before the divergence, so no
saved array holds a NaN. The signals are those of `record.SIGNALS`, each an attribute
(``traj.f_h``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..record import NAMES, SIGNALS


@dataclass(frozen=True)
class Trajectory:
    """Time-major signals (`record.SIGNALS`, as attributes) and the run's outcome.

    ``status`` is ``"ok"``, ``"unsettled"`` or ``"diverged"`` (`simulation.runner.simulate`);
    ``reason`` says why a run is not ok, ``t_diverged`` (s) when it diverged, and the arrays of
    a diverged run stop at the last good sample. ``covariance`` (EAOB runs; None for Nicosia)
    holds the health of each side's ``P``: ``min_eigenvalue`` and ``max_condition`` seen,
    ``[master, slave]``, checked every ``checked_every`` samples (positive definiteness is
    checked at every sample). ``engine`` is the engine that ran (`engines.ENGINES`).
    ``channel`` (a network channel; None for the ideal one): per direction (``forward``
    master → slave, ``backward``) the packets sent, lost, late and reordered, and delay and age
    statistics (`channel.network.NetworkChannel.summary`).
    ``scenario_toml`` is the fully resolved scenario that produced the run; ``seed`` its seed.
    """

    signals: dict[str, np.ndarray] = field(repr=False)
    duration: float
    dt: float
    seed: int
    observer: str
    status: str = "ok"
    t_diverged: float | None = None
    reason: str | None = None
    covariance: dict | None = None
    channel: dict | None = None
    engine: str = "reference"
    scenario_toml: str = field(default="", repr=False)

    def __post_init__(self) -> None:
        missing = [name for name in NAMES if name not in self.signals]
        if missing or len(self.signals) != len(NAMES):
            raise ValueError(f"a trajectory needs exactly the signals of SIGNALS; missing "
                             f"{missing}, extra {sorted(set(self.signals) - set(NAMES))}")

    def __getattr__(self, name: str) -> np.ndarray:
        # only reached for names that are not fields: the signals
        signals = self.__dict__.get("signals", {})
        if name in signals:
            return signals[name]
        raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")

    @property
    def n_steps(self) -> int:
        """Number of recorded samples."""
        return int(self.signals["t"].size)

    def meta(self) -> dict:
        """Everything but the signals (the ``meta`` of `save`)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "signals"}

    def save(self, path: str | Path) -> None:
        """Write ``path`` (an ``.npz``): every signal plus the outcome as JSON metadata."""
        arrays: dict[str, Any] = {**self.signals, "meta": np.array(json.dumps(self.meta()))}
        np.savez_compressed(path, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read a file written by `save`."""
        with np.load(path, allow_pickle=False) as data:
            signals = {name: data[name] for name in SIGNALS}
            meta = json.loads(str(data["meta"]))
        return cls(signals=signals, **meta)


__all__ = ["SIGNALS", "Trajectory"]
