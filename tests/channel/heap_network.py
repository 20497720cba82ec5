"""The packet network as first written (a heap of packets in flight, stepped in Python): the
second implementation the tests hold `teleobs.channel.network.plan` to (its model: that
module's docstring). Not used by teleobs.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from teleobs.channel.network import SPAWN_KEYS, Link


@dataclass
class LinkState:
    """What one direction holds during a run (updated in place by `NetworkChannel.step`)."""

    rng: np.random.Generator
    bad: bool = False  # the Gilbert–Elliott chain's state
    sent: int = 0
    last_arrival: float = -math.inf  # for fifo
    newest: int = -1  # seq of the newest packet delivered
    newest_sent: float = math.nan  # its send time
    flight: list[tuple[float, int, float, Any]] = field(default_factory=list)  # heap
    # the packet log, one entry per packet sent (arrival NaN: lost or late)
    t_send: list[float] = field(default_factory=list)
    t_arrive: list[float] = field(default_factory=list)
    lost: list[bool] = field(default_factory=list)
    late: list[bool] = field(default_factory=list)
    reordered: list[bool] = field(default_factory=list)
    # per sample: the age of the newest packet delivered so far (s; NaN before the first)
    age: list[float] = field(default_factory=list)


def zero_like(packet: Any) -> Any:
    """The packet (an array, or a dataclass of arrays) set to zeros (the ``zero`` policy)."""
    if isinstance(packet, np.ndarray):
        return np.zeros_like(packet)
    return dataclasses.replace(packet, **{f.name: np.zeros_like(getattr(packet, f.name))
                                          for f in dataclasses.fields(packet)})


class NetworkChannel:
    """One direction of a packet network (`Link`), stepped once per sample of ``dt`` s."""

    def __init__(self, link: Link, dt: float, seed: int, direction: str = "forward"):
        self.link = link
        self.dt = float(dt)
        self.seed = int(seed)
        self.direction = direction
        # a packet arriving up to this much after a sample time counts as in time for it
        self._eps = 1e-9 * self.dt
        ge = link.loss_model == "gilbert-elliott" and link.loss > 0.0
        self._to_good = 1.0 / link.burst_length if ge else 1.0
        self._to_bad = link.loss / ((1.0 - link.loss) * link.burst_length) if ge else 0.0

    def init(self) -> LinkState:
        """A fresh state with the direction's own generator."""
        key = SPAWN_KEYS[self.direction]
        return LinkState(np.random.default_rng(np.random.SeedSequence(self.seed,
                                                                      spawn_key=(key,))))

    def _lost(self, st: LinkState) -> bool:
        u = st.rng.random()
        if self.link.loss_model == "gilbert-elliott":
            st.bad = (u >= self._to_good) if st.bad else (u < self._to_bad)
            return st.bad
        return u < self.link.loss

    def _delay(self, st: LinkState) -> float:
        j = self.link.jitter
        if j == 0.0:
            return self.link.delay
        if self.link.jitter_model == "uniform":
            z = st.rng.uniform(-1.0, 1.0)
        else:
            z = st.rng.standard_normal()
            while abs(z) > 3.0:  # truncated at ±3σ (redrawn: 0.27% of draws)
                z = st.rng.standard_normal()
        return max(self.link.delay + j * z, 0.0)

    def step(self, st: LinkState, t: float, packet: Any) -> tuple[LinkState, Any | None]:
        """Send ``packet`` at ``t``; return the state and the packet delivered at ``t`` (None:
        nothing new, hold the last one)."""
        link = self.link
        seq = st.sent
        st.sent += 1
        lost, late, arrival = self._lost(st), False, math.nan
        if not lost:
            arrival = t + self._delay(st)
            if link.order == "fifo":
                arrival = max(arrival, st.last_arrival)
                st.last_arrival = arrival
            if link.buffer > 0.0:
                play = t + link.buffer
                late = arrival > play + self._eps
                arrival = math.nan if late else play
        st.t_send.append(t)
        st.t_arrive.append(arrival)
        st.lost.append(lost)
        st.late.append(late)
        st.reordered.append(False)
        if not (lost or late):
            heapq.heappush(st.flight, (arrival, seq, t, packet))
        delivered = None
        while st.flight and st.flight[0][0] <= t + self._eps:
            _, s, sent, p = heapq.heappop(st.flight)
            if s < st.newest:  # overtaken by a newer packet already delivered
                st.reordered[s] = True
                continue
            st.newest, st.newest_sent, delivered = s, sent, p
        st.age.append(t - st.newest_sent)
        if delivered is None and link.missing == "zero" and st.newest >= 0:
            return st, zero_like(packet)
        return st, delivered

    def age(self, st: LinkState, t: float) -> float:
        """The age at ``t`` of the newest packet delivered (s); before the first, ``t`` (the
        values held at the start count as sent at 0)."""
        return t if st.newest < 0 else t - st.newest_sent

    def schedule(self, n_steps: int) -> tuple[np.ndarray, np.ndarray, LinkState]:
        """What `step` delivers at each of ``n_steps`` samples, whatever the packets hold (the
        network's draws do not depend on them): ``deliver`` (n_steps,) int64, the sequence
        number (= sample) of the packet delivered, −1 none (hold) or −2 zeros; ``age`` (n_steps,)
        (`age`); and the final state (for `summary`). The compiled engine runs on it."""
        st = self.init()
        deliver = np.empty(n_steps, dtype=np.int64)
        age = np.empty(n_steps)
        for k in range(n_steps):
            t = k * self.dt
            st, got = self.step(st, t, np.array([k + 1.0]))
            # a zero-filled packet carries sequence 0: −2
            deliver[k] = -1 if got is None else (-2 if got[0] == 0.0 else int(got[0]) - 1)
            age[k] = self.age(st, t)
        return deliver, age, st

    def log(self, st: LinkState, upto: int | None = None) -> dict[str, np.ndarray]:
        """The packet log (one entry per packet: ``seq``, ``t_send``, ``t_arrive`` (NaN: lost or
        late), ``lost``, ``late``, ``reordered``) and ``age`` per sample; with ``upto``, of the
        first ``upto`` samples only (one found stale after them still counts as reordered)."""
        k = st.sent if upto is None else min(int(upto), st.sent)
        log = {"seq": np.arange(k), "t_send": np.array(st.t_send[:k]),
               "t_arrive": np.array(st.t_arrive[:k]), "lost": np.array(st.lost[:k], dtype=bool),
               "late": np.array(st.late[:k], dtype=bool),
               "reordered": np.array(st.reordered[:k], dtype=bool), "age": np.array(st.age[:k])}
        return log
