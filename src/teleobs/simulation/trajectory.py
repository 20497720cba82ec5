"""A run's result: named, time-major signals in SI units, plus how the run ended.

Row ``k`` holds the samples at ``t[k] = k·dt``: the true state and forces at that instant, the
observers' estimates after using that instant's sample, and the torques then computed and held
over ``[t[k], t[k] + dt)``. A diverged run keeps only the rows before the divergence, so no
saved array holds a NaN. The signals are those of `record.SIGNALS`, each an attribute
(``traj.f_h``).
"""

from __future__ import annotations

import json
import math
import zipfile
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..record import NAMES, SIGNALS

#: One packet's entry in the log (`channel.network.NetworkChannel.log`): its sequence number
#: (= the sample it was sent at), send and arrival times (s; the arrival NaN when lost or
#: late), and whether it
#: was lost, arrived after the play-out deadline (late) or was dropped as older than one
#: already delivered (reordered).
PACKET_FIELDS = ("seq", "t_send", "t_arrive", "lost", "late", "reordered")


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
    statistics (`channel.network.NetworkChannel.summary`), and ``packets`` the log of every
    packet per direction (`PACKET_FIELDS`, one entry per packet sent, in sequence order;
    `channel.network.NetworkChannel.log`).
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
    packets: dict[str, dict[str, np.ndarray]] | None = field(default=None, repr=False)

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
        """Everything but the arrays (the ``meta`` of `save`)."""
        return {f.name: getattr(self, f.name) for f in fields(self)
                if f.name not in ("signals", "packets")}

    def save(self, path: str | Path) -> None:
        """Write ``path`` (an ``.npz``): every signal, the packet logs as
        ``packets/<direction>/<field>`` and the outcome as JSON metadata."""
        arrays: dict[str, Any] = {**self.signals, "meta": np.array(json.dumps(self.meta()))}
        for direction, log in (self.packets or {}).items():
            for name in PACKET_FIELDS:
                arrays[f"packets/{direction}/{name}"] = log[name]
        np.savez_compressed(path, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read a file written by `save`; `ValueError` (one line) for an archive that would
        expand beyond `MAX_LOAD_BYTES` or whose arrays or outcome are not a trajectory's
        (`_checked`): what a figure needs is checked here, before anything is drawn."""
        _check_archive(path)
        with np.load(path, allow_pickle=False) as data:
            missing = [name for name in (*SIGNALS, "meta") if name not in data.files]
            if missing:
                raise ValueError(f"no {', '.join(missing)}: made by an older teleobs or not by "
                                 "teleobs; run it again")
            signals = {name: data[name] for name in SIGNALS}
            meta = json.loads(str(data["meta"]))
            packets: dict[str, dict[str, np.ndarray]] = {}
            for key in data.files:
                if key.startswith("packets/"):
                    _, direction, name = key.split("/")
                    packets.setdefault(direction, {})[name] = data[key]
        _check_meta(meta)
        return cls(signals=_checked(signals), packets=packets or None, **meta)

    def packets_csv(self) -> str:
        """The packet logs as CSV text, one row per packet (``direction`` then
        `PACKET_FIELDS`; an empty ``t_arrive``: lost or late); "" for the ideal channel."""
        if not self.packets:
            return ""
        rows = ["direction," + ",".join(PACKET_FIELDS)]
        for direction, log in self.packets.items():
            for i in range(log["seq"].size):
                t = float(log["t_arrive"][i])
                rows.append(f"{direction},{int(log['seq'][i])},{float(log['t_send'][i])!r},"
                            f"{repr(t) if np.isfinite(t) else ''},{int(log['lost'][i])},"
                            f"{int(log['late'][i])},{int(log['reordered'][i])}")
        return "\n".join(rows) + "\n"


#: the most a trajectory.npz may expand to when read (its members' declared sizes): a run
#: of the default `limits.max_samples` of the paper's arm writes about 2.1 GB
MAX_LOAD_BYTES = 3_000_000_000
_MAX_MEMBERS = 256
#: signals a real run records finite (a diverged run stops before its first non-finite value)
_TRUE = ("t", "q_m", "v_m", "q_s", "v_s", "z_m", "z_s", "f_h", "f_e", "tau_m", "tau_s")
_NONE = type(None)
#: the outcome's fields and their types (the first four are required)
_META: dict[str, type | tuple[type, ...]] = {
    "duration": float, "dt": float, "seed": int, "observer": str, "status": str,
    "t_diverged": (float, _NONE), "reason": (str, _NONE), "covariance": (dict, _NONE),
    "channel": (dict, _NONE), "engine": str, "scenario_toml": str}


def _check_archive(path: str | Path) -> None:
    """Refuse, before decompressing anything, an archive that would expand beyond
    `MAX_LOAD_BYTES` (a zip bomb) or holds more members than a trajectory has."""
    with zipfile.ZipFile(path) as zf:
        infos = zf.infolist()
    if len(infos) > _MAX_MEMBERS:
        raise ValueError(f"{len(infos)} arrays, more than a trajectory holds")
    size = sum(i.file_size for i in infos)
    if size > MAX_LOAD_BYTES:
        raise ValueError(f"expands to {size / 1e9:.3g} GB, more than the "
                         f"{MAX_LOAD_BYTES / 1e9:g} GB a trajectory may take")


def _check_meta(meta: Any) -> None:
    if not isinstance(meta, dict) or not set(_META) >= set(meta) >= set(list(_META)[:4]):
        raise ValueError("its outcome (meta) is not a trajectory's")
    for key, value in meta.items():
        kind = _META[key]
        if type(value) is int and float in (kind if isinstance(kind, tuple) else (kind,)):
            value = float(value)
        if not isinstance(value, kind) or isinstance(value, bool):
            raise ValueError(f"its outcome's {key} is {value!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"its outcome's {key} is {value!r}")
    if meta.get("status", "ok") not in ("ok", "unsettled", "diverged"):
        raise ValueError(f"its outcome's status is {meta['status']!r}")


def _checked(signals: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The signals, or `ValueError` naming the first that is not as `save`
    writes it: numbers, one row per sample, every row as wide as its kind (`SIGNALS`: the
    same n, m, p throughout); the time finite and increasing; each true signal finite
    somewhere (a real run's are, up to a divergence)."""
    rows = signals["t"].shape[0] if signals["t"].ndim == 1 else -1
    widths: dict[str, int] = {"1": 1, "2": 2}
    for name, (_, kind, _) in SIGNALS.items():
        a = signals[name]
        if a.dtype.kind not in "biuf":
            raise ValueError(f"{name} holds {a.dtype} values, not numbers")
        shape = (rows,) if kind == "1" else (rows, widths.setdefault(
            kind, a.shape[1] if a.ndim == 2 and a.shape[1] > 0 else -1))
        if a.shape != shape or rows < 0:
            raise ValueError(f"{name} has shape {a.shape}, not {shape} (as t and the other "
                             "signals)")
        if name in _TRUE and rows and not np.isfinite(a).any():
            raise ValueError(f"{name} has no finite value")
    t = signals["t"]
    if not np.isfinite(t).all() or (t.size > 1 and not (np.diff(t) > 0).all()):
        raise ValueError("t is not a finite, increasing time")
    return signals


__all__ = ["MAX_LOAD_BYTES", "PACKET_FIELDS", "SIGNALS", "Trajectory"]
