"""The communication channel between the two sides (ideal: delivered unchanged, same sample).

``step(state, packet) -> (state, delivered)``. The paper assumes an ideal channel; the state is
there so a delayed or lossy channel can keep its buffer without changing the loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .._types import Vector


@dataclass(frozen=True, slots=True)
class MasterToSlave:
    """The master's estimated ``q`` (rad), ``v`` (rad/s) and ``a`` (rad/s²), each (n,)."""

    q: Vector
    v: Vector
    a: Vector


@dataclass(frozen=True, slots=True)
class SlaveToMaster:
    """The slave's estimated environment force ``f_e`` (N), (m,)."""

    f_e: Vector


class IdealChannel:
    """Delivers every packet unchanged within the same sample."""

    def init(self) -> None:
        """Stateless."""
        return None

    def step(self, state: None, packet: Any) -> tuple[None, Any]:
        """Deliver ``packet`` now."""
        return None, packet


CHANNELS = {"ideal": IdealChannel}

__all__ = ["CHANNELS", "IdealChannel", "MasterToSlave", "SlaveToMaster"]
