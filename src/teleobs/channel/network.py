"""A packet network, one direction: delay, jitter, loss, ordering, a play-out buffer, and what the
receiver does in a period without a new packet. Seeded, stepped once per sample.

Each sample the sender puts in one packet (sequence number ``seq``, sent at ``t``):

1. **loss**: ``bernoulli`` (each packet lost with probability ``loss``) or
   ``gilbert-elliott`` (a two-state chain, Bad loses every packet, Good none; the chain is
   stepped once a packet: Bad → Good with probability ``1 / burst_length``, Good → Bad with
   ``loss / ((1 − loss) · burst_length)``, so that the mean loss is ``loss`` and the mean burst
   ``burst_length`` packets);
2. **delay**: ``delay`` plus jitter, ``uniform`` on ``[−jitter, +jitter]`` or ``normal`` with
   σ = ``jitter`` truncated at ±3σ; never below 0;
3. **order**: ``fifo``, a packet never arrives before an earlier one (the queue adds the
   delay), or ``allow`` (a packet may overtake);
4. **buffer** (s, 0 = none): a play-out buffer hands each packet over at ``t_send + buffer``;
   one that arrives later counts as late (lost).

A packet arriving in ``(t − dt, t]`` is delivered at sample ``t``. Of those arriving in one
period, the newest (highest ``seq``) is delivered; one older than a packet already delivered is
stale: it counts as reordered and is dropped. In a period with nothing delivered the receiver
holds the last packet (``missing = "hold"``, `step` returns None) or gets zeros (``"zero"``).
With no delay, jitter, loss or buffer, every packet is delivered at once, unchanged: the ideal
channel, bit for bit.

Random draws come from a generator of the channel's own (spawned from the run's seed with the
direction's spawn key), so a channel leaves the sensor's noise and faults as they were.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._jit import njit

#: spawn keys of the two directions' generators (the sensor uses 0 and 1: `engines.generators`)
SPAWN_KEYS = {"forward": 2, "backward": 3}
JITTER_MODELS = ("uniform", "normal")
LOSS_MODELS = ("bernoulli", "gilbert-elliott")
ORDERS = ("fifo", "allow")
MISSING = ("hold", "zero")


@dataclass(frozen=True)
class Link:
    """One direction's network: times in s, ``loss`` a probability (`module docstring`)."""

    delay: float = 0.0
    jitter: float = 0.0
    jitter_model: str = "uniform"
    loss: float = 0.0
    loss_model: str = "bernoulli"
    burst_length: float = 1.0
    order: str = "fifo"
    buffer: float = 0.0
    missing: str = "hold"

    @property
    def ideal(self) -> bool:
        """Every packet delivered at once: no delay, jitter, loss or buffer."""
        return self.delay == self.jitter == self.loss == self.buffer == 0.0


@njit
def plan(rng, n, dt, delay, jitter, normal, loss, ge, to_good, to_bad, fifo, buffer, zero):
    """The network's fate of ``n`` packets, one sent each sample ``t_k = k dt`` (module
    docstring), drawn from ``rng`` in order, one packet after the other: a uniform for the loss
    (``ge``: the Gilbert–Elliott chain's step, with ``to_good``/``to_bad``), then, for a packet
    not lost and ``jitter > 0``, a uniform on [−1, 1] (``normal`` false) or standard normals
    until one is within ±3.

    Returns ``t_arrive`` (NaN: lost or late), ``lost``, ``late``, ``stale`` (the sample at which
    a packet was found older than one already delivered and dropped; −1 never), ``deliver``
    (per sample the packet delivered, −1 none, −2 zeros: ``zero`` and one was delivered before)
    and ``newest`` (per sample the packet last delivered, −1 none yet). Both engines run on
    it: the reference engine's `NetworkChannel.step` and the compiled loop's schedule."""
    eps = 1e-9 * dt  # a packet arriving this much after a sample time counts as in time
    t_arrive = np.full(n, np.nan)
    lost = np.zeros(n, dtype=np.bool_)
    late = np.zeros(n, dtype=np.bool_)
    bad = False
    last = -np.inf
    for k in range(n):
        t = k * dt
        u = rng.random()
        if ge:
            bad = (u >= to_good) if bad else (u < to_bad)
            lost[k] = bad
        else:
            lost[k] = u < loss
        if lost[k]:
            continue
        d = delay
        if jitter > 0.0:
            if normal:
                z = rng.standard_normal()
                while abs(z) > 3.0:  # truncated at ±3σ (redrawn: 0.27% of draws)
                    z = rng.standard_normal()
            else:
                z = rng.uniform(-1.0, 1.0)
            d = max(delay + jitter * z, 0.0)
        arrival = t + d
        if fifo:
            arrival = max(arrival, last)
            last = arrival
        if buffer > 0.0:
            play = t + buffer
            if arrival > play + eps:
                late[k] = True
                continue
            arrival = play
        t_arrive[k] = arrival
    # delivery: packets in order of arrival, a tie by sequence (argsort puts NaN last)
    order = np.argsort(t_arrive, kind="mergesort")
    stale = np.full(n, -1, dtype=np.int64)
    deliver = np.full(n, -1, dtype=np.int64)
    newest = np.full(n, -1, dtype=np.int64)
    cur = -1
    j = 0
    for k in range(n):
        t = k * dt
        got = -1
        while j < n and t_arrive[order[j]] <= t + eps:
            s = order[j]
            j += 1
            if s < cur:  # overtaken by a newer packet already delivered
                stale[s] = k
                continue
            cur = s
            got = s
        if got < 0 and zero and cur >= 0:
            got = -2
        deliver[k] = got
        newest[k] = cur
    return t_arrive, lost, late, stale, deliver, newest


@dataclass
class LinkState:
    """What one direction holds during a run: the network's `plan` for the first samples
    (extended as the run goes on), the packets sent and the samples stepped (``sent``)."""

    sent: int = 0
    packets: list[Any] = field(default_factory=list)
    t_arrive: np.ndarray = field(default_factory=lambda: np.empty(0))
    lost: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=bool))
    late: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=bool))
    stale: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    deliver: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    newest: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))


def zero_like(packet: Any) -> Any:
    """The packet (an array, or a dataclass of arrays) set to zeros (the ``zero`` policy)."""
    if isinstance(packet, np.ndarray):
        return np.zeros_like(packet)
    return dataclasses.replace(packet, **{f.name: np.zeros_like(getattr(packet, f.name))
                                          for f in dataclasses.fields(packet)})


class NetworkChannel:
    """One direction of a packet network (`Link`), stepped once per sample of ``dt`` s."""

    #: samples planned at first (doubled whenever a run goes beyond)
    FIRST_PLAN = 4096

    def __init__(self, link: Link, dt: float, seed: int, direction: str = "forward"):
        self.link = link
        self.dt = float(dt)
        self.seed = int(seed)
        self.direction = direction
        ge = link.loss_model == "gilbert-elliott" and link.loss > 0.0
        self._ge = ge
        self._to_good = 1.0 / link.burst_length if ge else 1.0
        self._to_bad = link.loss / ((1.0 - link.loss) * link.burst_length) if ge else 0.0

    def _rng(self) -> np.random.Generator:
        """The direction's own generator (spawned from the run's seed, `SPAWN_KEYS`)."""
        key = SPAWN_KEYS[self.direction]
        return np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(key,)))

    def _plan(self, n: int) -> tuple[np.ndarray, ...]:
        link = self.link
        return plan(self._rng(), int(n), self.dt, float(link.delay), float(link.jitter),
                    link.jitter_model == "normal", float(link.loss), self._ge, self._to_good,
                    self._to_bad, link.order == "fifo", float(link.buffer),
                    link.missing == "zero")

    def init(self) -> LinkState:
        """A fresh state (the network planned for the first samples)."""
        st = LinkState()
        self._extend(st, self.FIRST_PLAN)
        return st

    def _extend(self, st: LinkState, n: int) -> None:
        # a plan of n samples begins with the plan of fewer: the same draws, in the same order,
        # and a delivery at sample k depends only on the packets sent up to k
        (st.t_arrive, st.lost, st.late, st.stale, st.deliver, st.newest) = self._plan(n)

    def step(self, st: LinkState, t: float, packet: Any) -> tuple[LinkState, Any | None]:
        """Send ``packet`` at ``t`` (the next sample); return the state and the packet delivered
        at ``t`` (None: nothing new, hold the last one)."""
        k = st.sent
        if k >= st.deliver.size:
            self._extend(st, 2 * st.deliver.size)
        st.packets.append(packet)
        st.sent += 1
        which = int(st.deliver[k])
        if which >= 0:
            return st, st.packets[which]
        if which == -2:
            return st, zero_like(packet)
        return st, None

    def age(self, st: LinkState, t: float) -> float:
        """The age at the last sample stepped (``t``) of the newest packet delivered (s), in
        whole samples; before the first, ``t`` (the values held at the start count as sent at
        0)."""
        k = st.sent - 1
        newest = int(st.newest[k]) if k >= 0 else -1
        return k * self.dt if newest < 0 else (k - newest) * self.dt

    def schedule(self, n_steps: int) -> tuple[np.ndarray, np.ndarray, LinkState]:
        """What `step` delivers at each of ``n_steps`` samples, whatever the packets hold:
        ``deliver`` (n_steps,) int64 (`plan`), ``age`` (n_steps,) (`age`) and the final state
        (for `summary`). The compiled engine runs on it."""
        st = LinkState(sent=int(n_steps))
        self._extend(st, int(n_steps))
        k = np.arange(n_steps)
        age = np.where(st.newest >= 0, (k - st.newest) * self.dt, k * self.dt)
        return st.deliver.copy(), age, st

    def log(self, st: LinkState, upto: int | None = None) -> dict[str, np.ndarray]:
        """The packet log of the samples stepped (the first ``upto`` only, when given): one
        entry per packet (``seq``, ``t_send``, ``t_arrive`` (NaN: lost or late), ``lost``,
        ``late``, ``reordered``: dropped as stale by then) and ``age`` per sample (s; NaN before
        the first delivery)."""
        k = st.sent if upto is None else min(int(upto), st.sent)
        seq = np.arange(k)
        newest = st.newest[:k]
        age = np.where(newest >= 0, (seq - newest) * self.dt, np.nan)
        stale = st.stale[:k]
        return {"seq": seq, "t_send": seq * self.dt, "t_arrive": st.t_arrive[:k].copy(),
                "lost": st.lost[:k].copy(), "late": st.late[:k].copy(),
                "reordered": (stale >= 0) & (stale < k), "age": age}

    def summary(self, st: LinkState, upto: int | None = None) -> dict[str, Any]:
        """Counts and ages of a run (of its first ``upto`` samples), for ``metrics.json``'s
        ``channel`` section."""
        log = self.log(st, upto)
        arrived = np.isfinite(log["t_arrive"])
        delay = log["t_arrive"][arrived] - log["t_send"][arrived]
        age = log["age"][np.isfinite(log["age"])]

        def stats(x: np.ndarray) -> dict[str, float | None]:
            if x.size == 0:
                return {"mean": None, "p99": None, "max": None}
            return {"mean": float(x.mean()), "p99": float(np.percentile(x, 99)),
                    "max": float(x.max())}

        return {"sent": int(log["seq"].size), "lost": int(log["lost"].sum()),
                "late": int(log["late"].sum()), "reordered": int(log["reordered"].sum()),
                "delay_s": stats(delay), "age_s": stats(age)}


__all__ = ["JITTER_MODELS", "LOSS_MODELS", "MISSING", "ORDERS", "SPAWN_KEYS", "Link",
           "LinkState", "NetworkChannel", "plan", "zero_like"]
