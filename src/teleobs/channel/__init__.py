"""The communication channel between the two sides.

Protocol (`Channel`): ``state = ch.init()``, then once per sample
``state, delivered = ch.step(state, t, packet)``: the packet sent at ``t`` goes in, and what
arrives at ``t`` comes out: a packet, or None when nothing arrives in this period (the receiver
then keeps the last packet delivered). The paper assumes an ideal channel: everything arrives
unchanged within the same sample.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .._types import Vector


@dataclass(frozen=True, slots=True)
class MasterToSlave:
    """The master's estimated ``q`` (rad), ``v`` (rad/s) and ``a`` (rad/s²), each (n,)."""

    q: Vector
    v: Vector
    a: Vector


@dataclass(frozen=True, slots=True)
class SlaveToMaster:
    """The slave's estimated environment force ``f_e`` (N), (m,); with a coupling method
    (`coupling`), the torque ``effort`` (N·m, (n,)) the master displays instead."""

    f_e: Vector
    effort: Vector | None = None


class Channel(Protocol):
    """One direction of the link."""

    def init(self) -> Any:
        """The state before the first packet."""
        ...

    def step(self, state: Any, t: float, packet: Any) -> tuple[Any, Any | None]:
        """Send ``packet`` at ``t``; return the new state and what arrives at ``t``."""
        ...

    def age(self, state: Any, t: float) -> float:
        """The age at ``t`` of the newest packet delivered (s)."""
        ...

    def schedule(self, n_steps: int) -> tuple[Any, Any, Any]:
        """Per sample, which packet `step` delivers (−1 none, −2 zeros) and its age; the
        final state."""
        ...


class IdealChannel:
    """Delivers every packet unchanged within the same sample (stateless)."""

    def init(self) -> None:
        """Stateless."""

    def step(self, state: None, t: float, packet: Any) -> tuple[None, Any]:
        """Deliver ``packet`` now."""
        return None, packet

    def age(self, state: None, t: float) -> float:
        """Every packet is delivered as it is sent: age 0."""
        return 0.0

    def schedule(self, n_steps: int) -> tuple[Any, Any, None]:
        """Each sample's own packet, at age 0 (`network.NetworkChannel.schedule`)."""
        return np.arange(n_steps, dtype=np.int64), np.zeros(n_steps), None


from .network import NetworkChannel  # noqa: E402  (after the protocol it implements)

#: the registry of channels (`build` and the engines read it): ``ideal`` when nothing is
#: delayed, lost or buffered, else ``network`` (`network.NetworkChannel`, ``channel.*`` keys)
CHANNELS: dict[str, Any] = {"ideal": IdealChannel, "network": NetworkChannel}

__all__ = ["CHANNELS", "Channel", "IdealChannel", "MasterToSlave", "NetworkChannel",
           "SlaveToMaster"]
