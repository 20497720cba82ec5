"""The engines that run a scenario, and the registry that chooses one.

Each engine says whether it supports a scenario (`Engine.refuses`: None, or the reason it does
not) and runs it into a record (`record.Layout` rows) with the run's outcome. Nothing falls
back: ``engine="fast"`` on a scenario it does not support, or without numba, is an error naming
why (`EngineError`); ``"auto"`` takes the first engine of `ENGINES` that supports the scenario
(the fastest first), and every trajectory records which engine ran.

- ``fast``: `compiled.run`, the whole loop compiled, for the closed-form arm with an observer
  it has a kernel for (`compiled.OBSERVERS`) and the ideal channel;
- ``reference``: the readable loop of `system.step`, for every scenario (its components call
  the same compiled drivers; on a Pinocchio arm, their Python twins).
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from .. import _signals
from .._jit import NUMBA_ERROR
from ..channel.coupling import initial_packets
from ..controllers.master_task import TASK_GAINS
from ..model.planar2r_kernels import NQ
from ..record import Layout
from ..scenarios import Scenario
from ..scenarios.io import n_samples
from .build import build
from .health import (
    DIV_COVARIANCE,
    DIV_INNOVATION,
    EIG_EVERY,
    OK,
    STOPPED,
    innovation_health,
    reason,
    row_health,
)
from .system import TeleopSystem, init, step
from .trajectory import PACKET_FIELDS

#: a callback that sees the simulated time a run has reached (seconds), now and then
Progress = Callable[[float], None]

#: seconds of wall time between two calls of a run's progress callback (about)
PROGRESS_EVERY = 0.25

#: the reference loop looks at the clock every this many samples (only with a callback)
CLOCK_EVERY = 32

#: what a loop may raise on a state that has blown up (numba raises ZeroDivisionError for a
#: float division by zero; math.sin(inf) a ValueError): the run ends as diverged there
NUMERICAL_ERRORS = (np.linalg.LinAlgError, ZeroDivisionError, OverflowError, ValueError)


class EngineError(ValueError):
    """An engine that cannot run a scenario; the message says why (one line)."""


@dataclass(frozen=True)
class Outcome:
    """What an engine returns: the good rows of the record, how the run ended and the health of
    the EAOB's covariances (None without them)."""

    rec: np.ndarray
    layout: Layout
    status: str
    t_diverged: float | None
    reason: str | None
    covariance: dict | None
    channel: dict | None = None
    packets: dict | None = None


def n_steps(sc: Scenario) -> int:
    """Samples of a run: ``t = 0, dt, …, duration`` (`scenarios.io.n_samples`)."""
    return int(n_samples(sc))


def generators(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """The run's two generators: sensor noise (``default_rng(seed)``) and sensor faults (a
    child spawned from the same seed, so that faults leave the noise sequence as it was)."""
    return (np.random.default_rng(seed),
            np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1,))))


#: A run's channel summary and packet logs (`_channel`).
ChannelResult = tuple[dict | None, dict | None]


def _channel(pairs: Any, upto: int | None = None) -> ChannelResult:
    """Each direction's packet counts and ages (`channel.network.NetworkChannel.summary`)
    and its packet log (`NetworkChannel.log`), of the first ``upto`` samples when given;
    ``(None, None)`` for the ideal channel. ``pairs``: (name, channel, link state)."""
    links = [(name, ch, st) for name, ch, st in pairs if hasattr(ch, "summary")]
    if not links:
        return None, None
    return ({name: ch.summary(st, upto) for name, ch, st in links},
            {name: {f: v for f, v in ch.log(st, upto).items() if f in PACKET_FIELDS}
             for name, ch, st in links})


def _links(system: TeleopSystem, state: Any) -> tuple:
    """The reference engine's (name, channel, link state) per direction."""
    return (("forward", system.channel_ms, state.ch_ms),
            ("backward", system.channel_sm, state.ch_sm))


def _covariance(cov: np.ndarray) -> dict | None:
    if not np.isfinite(cov[:, 0]).all():
        return None
    return {"min_eigenvalue": cov[:, 0].tolist(), "max_condition": cov[:, 1].tolist(),
            "checked_every": EIG_EVERY}


# -- reference -------------------------------------------------------------------------------


class ReferenceEngine:
    """The readable loop (`system.step`), for every scenario and for custom components."""

    name = "reference"

    def refuses(self, sc: Scenario) -> str | None:
        """Never: every registered component has a readable class."""
        return None

    def run(self, sc: Scenario, system: TeleopSystem | None = None,
            progress: Progress | None = None) -> Outcome:
        """Run ``sc`` (on ``system`` when given: components built elsewhere); ``progress``
        sees the time of the sample the loop is at about every `PROGRESS_EVERY` s."""
        system = build(sc) if system is None else system
        layout = system.layout
        off = layout.offsets
        lim = sc.limits
        steps = n_steps(sc)
        rec = np.empty((steps, layout.width))
        rng, fault_rng = generators(sc.seed)
        state = init(system)
        failed = np.zeros(2)
        cov = np.empty((2, 2))
        cov[:, 0], cov[:, 1] = np.inf, 0.0
        positive_theta = sc.robot.kind == "planar2r"
        from ..observers.ekf_kernels import covariance_ok, track_eigenvalues

        dt = system.dt
        last = time.perf_counter()
        with np.errstate(all="ignore"):
            for k in range(steps):
                if k % CLOCK_EVERY == 0:
                    _signals.check()  # an interruption lost on the way (`_signals`)
                    now = time.perf_counter()
                    if progress is not None and now - last >= PROGRESS_EVERY:
                        last = now
                        progress(k * dt)
                try:
                    state, row = step(system, state, rng, fault_rng, rec[k])
                except NUMERICAL_ERRORS as exc:
                    return Outcome(rec[:k], layout, "diverged", k * sc.dt,
                                   f"{type(exc).__name__}: {exc}", _covariance(cov),
                                   *_channel(_links(system, state)))
                code, side, value = row_health(row, off, lim.max_speed, lim.max_force,
                                               positive_theta)
                if code == OK:
                    side = innovation_health(row, off, failed, lim.max_innovation,
                                             float(lim.max_failed_samples))
                    code, value = (DIV_INNOVATION, failed[side]) if side >= 0 else (OK, 0.0)
                if code == OK:
                    for s, obs in enumerate((state.obs_m, state.obs_s)):
                        P = getattr(obs, "P", None)
                        if P is None:
                            continue
                        if not covariance_ok(P, np.zeros_like(P), P.shape[0]):
                            code, side = DIV_COVARIANCE, s
                            break
                        if k % EIG_EVERY == 0:
                            track_eigenvalues(P, cov[s])
                if code != OK:
                    return Outcome(rec[:k], layout, "diverged", k * sc.dt,
                                   reason(code, side, value, row, off, lim), _covariance(cov),
                                   *_channel(_links(system, state)))
        return Outcome(rec, layout, "ok", None, None, _covariance(cov),
                       *_channel(_links(system, state)))


# -- fast (compiled) -------------------------------------------------------------------------

_announced = False


def _announce_compile() -> None:
    """Say so on stderr when the compiled loop has no cached copy yet."""
    global _announced
    if _announced:
        return
    _announced = True
    from numba import config

    from . import compiled

    cache_dir = getattr(config, "CACHE_DIR", "")
    cache = Path(cache_dir) if cache_dir else Path(compiled.__file__).parent / "__pycache__"
    if not any(cache.rglob("compiled.run-*.nbi")):
        print("teleobs: compiling the simulation engine (once; a few minutes)...",
              file=sys.stderr, flush=True)


class CompiledEngine:
    """`compiled.run`: the loop compiled whole (module docstring)."""

    name = "fast"

    def refuses(self, sc: Scenario) -> str | None:
        """Why the compiled loop cannot run ``sc``, or None."""
        if NUMBA_ERROR is not None:
            return NUMBA_ERROR
        if sc.robot.kind != "planar2r" or sc.model.backend != "closed-form":
            return (f"the compiled engine runs the closed-form planar2r arm only (robot.kind = "
                    f"{sc.robot.kind!r}, model.backend = {sc.model.backend!r})")
        from .compiled import OBSERVERS

        if sc.observer not in OBSERVERS:
            return f"observer {sc.observer!r} has no kernel in the compiled loop"
        uses_eaob = sc.observer == "eaob" or (sc.observer == "momentum"
                                              and sc.momentum.velocity_source == "eaob")
        if uses_eaob and sc.eaob.form != "standard":
            return (f"eaob.form = {sc.eaob.form!r} runs in the reference engine only (its step "
                    "is compiled; the whole loop carries the standard form)")
        return None

    def params(self, sc: Scenario) -> tuple[Any, Any, Any, Callable[..., ChannelResult], Layout]:
        """The compiled loop's `compiled.Params`, `compiled.Draws` and `compiled.Net` for
        ``sc`` and the channel's summary, read from the components `build` makes of it (so that
        the scenario is read in one place)."""
        from .compiled import DIFFERENCE, LAWS, LAYOUT, OBSERVERS, SOURCES, Draws, Net, Params

        sy = build(sc)
        n = NQ
        nx = 2 * n + sy.model.n_task + sy.model.n_theta
        outer: tuple[Any, Any] = (sy.observer_m, sy.observer_s)
        momentum = sc.observer == "momentum"
        # the observer that gives q̂, v̂: the momentum observer's velocity source, or itself
        code = SOURCES[sc.momentum.velocity_source] if momentum else OBSERVERS[sc.observer]
        obs = tuple(o.source for o in outer) if momentum else outer
        eaob, eso = code == OBSERVERS["eaob"], code == OBSERVERS["eso"]
        sta = code == OBSERVERS["sta"]
        # the super-twisting observer's gains (zeros without it)
        sta_alpha, sta_lam, sta_cutoff = np.zeros((2, n)), np.zeros((2, n)), 0.0
        # the ESO's gains, room for the longest force chain (S = 2), and its order
        L, eso_order = np.zeros((2, 4 * n, n)), 1
        eaob_order = 1
        theta_max = np.full(len(sc.robot.theta), np.inf)
        theta_min = -theta_max
        # the other observer's fields: unused, of the same types (one compiled signature)
        zeros = (np.zeros((2, nx, nx)), np.zeros((2, n, n)), np.zeros((2, n)))
        if eaob:
            st = [o.settings for o in obs]
            Q, R_d = np.stack([o.Q for o in obs]), np.stack([o.R_d for o in obs])
            R_inv, P0 = np.stack([o.R_inv for o in obs]), np.stack([o.P0 for o in obs])
            f0, K1, K2 = np.stack([s.f0 for s in st]), zeros[1], zeros[1]
            theta0, disc, gate = st[0].theta0, obs[0].code, st[0].gate
            theta_min, theta_max = obs[0].theta_min, obs[0].theta_max
            threshold = damping = 0.0
            eaob_order = obs[0].order
        elif code == DIFFERENCE:
            st = [o.settings for o in outer]
            Q, R_d, R_inv, P0, f0 = zeros[0], zeros[1], zeros[1], zeros[0], zeros[2]
            K1, K2, theta0, disc, gate = zeros[1], zeros[1], st[0].theta, 0, np.inf
            threshold = damping = 0.0
        else:
            st = [o.settings for o in obs]
            Q, R_d, R_inv, P0, f0 = zeros[0], zeros[1], zeros[1], zeros[0], zeros[2]
            if sta:
                K1, K2, sta_cutoff = zeros[1], zeros[1], st[0].cutoff
                sta_alpha = np.stack([s.alpha for s in st])
                sta_lam = np.stack([s.lam for s in st])
            elif eso:
                K1, K2, eso_order = zeros[1], zeros[1], st[0].order
                for s, o in enumerate(st):
                    L[s, :o.L.shape[0]] = o.L
            else:
                K1, K2 = np.stack([s.K1 for s in st]), np.stack([s.K2 for s in st])
            theta0, disc, gate = st[0].theta, 0, np.inf
            threshold, damping = st[0].singular_threshold, st[0].damping
        # the momentum observer's own fields (zeros and the nominal θ without it)
        ms = [o.settings for o in outer] if momentum else None
        mom_K = np.stack([m.K for m in ms]) if ms else np.zeros((2, n))
        plants = (sy.plant_m, sy.plant_s)
        width = max(p.agent.params.size for p in plants)
        agent = np.zeros((2, width))
        for s, p in enumerate(plants):
            agent[s, :p.agent.params.size] = p.agent.params
        se = sy.sensor_m
        gm: Any = sy.controller_m
        gs: Any = sy.controller_s
        lim = sc.limits
        pr = Params(
            dt=float(sy.dt), geo=sy.model.params,
            theta=np.stack([p.theta for p in plants]), q0=sy.q0, v0=sy.v0,
            agent_kind=np.array([p.agent.kind for p in plants], dtype=np.int64), agent=agent,
            plant_substeps=int(plants[0].substeps),
            sensor=np.array([se.sigma, se.dropout, se.outlier_probability, se.outlier_scale,
                             se.resolution]),
            faulty=se.faulty, observer=OBSERVERS[sc.observer], disc=int(disc),
            obs_substeps=int(getattr(st[0], "substeps", 1)), theta0=np.array(theta0, dtype=float),
            eaob_order=int(eaob_order), Q=Q, R_d=R_d, R_inv=R_inv, P0=P0, f0=f0,
            gate=float(gate), theta_min=np.array(theta_min, dtype=float),
            theta_max=np.array(theta_max, dtype=float), K1=K1, K2=K2,
            sing_threshold=float(threshold), damping=float(damping), L=L,
            eso_order=int(eso_order), vsource=int(code), mom_K=mom_K,
            mom_order=int(ms[0].order) if ms else 1,
            mom_exact=bool(ms[0].discretisation == "exact") if ms else True,
            v_cutoff=float(ms[0].velocity_cutoff) if ms else 0.0,
            mom_theta=np.array(ms[0].theta if ms else theta0, dtype=float),
            mom_threshold=float(ms[0].singular_threshold) if ms else 0.0,
            mom_damping=float(ms[0].damping) if ms else 0.0,
            sta_alpha=sta_alpha, sta_lam=sta_lam, sta_cutoff=float(sta_cutoff),
            K_mc=getattr(gm.gains, "K_mc", np.zeros((n, n))),
            K_mic=getattr(gm.gains, "K_mic", np.zeros((n, n))),
            K_md=gm.gains.K_md, K_mp=gm.gains.K_mp, K_sd=gs.gains.K_sd, K_sp=gs.gains.K_sp,
            q_ref=gm.q_ref, law=LAWS[sc.controller.master.law],
            task=np.array([getattr(gm.gains, k, 0.0) for k in TASK_GAINS]),
            limits=np.array([lim.max_speed, lim.max_force, lim.max_innovation,
                             float(lim.max_failed_samples)]),
            positive_theta=True,
            method=int(sy.coupling.method), b=np.asarray(sy.coupling.b, dtype=float),
            max_damping=float(sy.coupling.max_damping), drift=float(sy.coupling.drift),
            rx_f0=initial_packets(sy.q0, sy.v0, sy.model.n_task)[0],
            rx_b0=initial_packets(sy.q0, sy.v0, sy.model.n_task)[1],
        )
        steps = n_steps(sc)
        # the network's draws do not depend on the packets: its schedule is computed here, by
        # the same channel objects the reference engine steps
        plans = [ch.schedule(steps) for ch in (sy.channel_ms, sy.channel_sm)]
        net = Net(np.stack([p[0] for p in plans]), np.stack([p[1] for p in plans]))
        pairs = (("forward", sy.channel_ms, plans[0][2]), ("backward", sy.channel_sm, plans[1][2]))

        def summary(upto: int | None = None) -> ChannelResult:
            """`_channel` of the packets of the first ``upto`` samples."""
            return _channel(pairs, upto)

        rng, fault_rng = generators(sc.seed)
        # the reference draws master then slave every sample: n normals each from the noise
        # generator, and (with faults) n + 1 uniforms each from the fault generator
        noise = (rng.standard_normal((steps, 2, n)) if se.sigma > 0.0
                 else np.zeros((1, 2, n)))
        faults = (fault_rng.random((steps, 2, n + 1)) if se.faulty
                  else np.zeros((1, 2, n + 1)))
        return pr, Draws(noise, faults), net, summary, LAYOUT

    def run(self, sc: Scenario, system: TeleopSystem | None = None,
            progress: Progress | None = None) -> Outcome:
        """Run ``sc`` in a thread without the GIL, so that this (main) thread stays free to
        handle Ctrl-C and SIGTERM: an interruption asks the loop to stop (it looks every
        `compiled.STOP_EVERY` samples), waits briefly for it and propagates. A numerical error
        inside the loop ends the run as diverged at that sample; anything else propagates.
        While it waits, this thread hands ``progress`` the time of the sample the loop is at
        (``ctrl[1]``) every `PROGRESS_EVERY` s."""
        if system is not None:
            raise EngineError("the compiled engine builds its own components (custom "
                              "components run on the reference engine)")
        why = self.refuses(sc)
        if why is not None:
            raise EngineError(f"--engine fast cannot run this scenario: {why}")
        from .compiled import EAOB, run

        _announce_compile()
        pr, draws, net, summary, layout = self.params(sc)
        steps = n_steps(sc)
        rec = np.empty((steps, layout.width))
        ctrl = np.zeros(2, dtype=np.int64)  # [stop request, sample the loop is at]
        cov = np.empty((2, 2))
        cov[:, 0], cov[:, 1] = np.inf, 0.0
        outcome: dict[str, Any] = {}

        def target() -> None:
            try:
                outcome["result"] = run(rec, ctrl, steps, pr, draws, net, cov)
            except BaseException as exc:  # handed to the main thread, which decides
                outcome["error"] = exc

        worker = threading.Thread(target=target, name="teleobs-fast", daemon=True)
        worker.start()
        wait = max(min(PROGRESS_EVERY, 0.25), 0.01)
        try:
            while worker.is_alive():
                worker.join(wait)
                _signals.check()  # an interruption lost on the way (`_signals`)
                if progress is not None and worker.is_alive():
                    progress(int(ctrl[1]) * pr.dt)
        except BaseException:
            ctrl[0] = 1  # the loop returns within STOP_EVERY samples
            worker.join(0.1)  # not longer: a first compile cannot be stopped (a daemon thread)
            raise
        error = outcome.get("error")
        covariance = _covariance(cov) if pr.vsource == EAOB else None
        if error is not None:
            if not isinstance(error, NUMERICAL_ERRORS):
                raise error
            k = int(ctrl[1])
            return Outcome(rec[:k], layout, "diverged", k * sc.dt,
                           f"{type(error).__name__}: {error}", covariance, *summary(k))
        k, code, side, value = outcome["result"]
        if code == STOPPED:  # only a stop request of ours: cannot happen here
            raise RuntimeError("the compiled loop stopped without being asked to")
        if code == OK:
            return Outcome(rec, layout, "ok", None, None, covariance, *summary())
        return Outcome(rec[:k], layout, "diverged", k * sc.dt,
                       reason(code, side, value, rec[k], layout.offsets, sc.limits), covariance,
                       *summary(k + 1))


class Engine(Protocol):
    """What an engine offers: its name, whether it refuses a scenario (and why), and a run."""

    name: str

    def refuses(self, sc: Scenario) -> str | None:
        """None if the engine runs ``sc``, else the reason it does not."""
        ...

    def run(self, sc: Scenario, system: TeleopSystem | None = None,
            progress: Progress | None = None) -> Outcome:
        """Run ``sc``, handing ``progress`` (when given) the simulated time reached, in
        seconds, about every `PROGRESS_EVERY` s of wall time; it never changes the run."""
        ...


#: the engines, fastest first (``auto`` takes the first that supports a scenario)
ENGINES: dict[str, Engine] = {"fast": CompiledEngine(), "reference": ReferenceEngine()}
CHOICES = ("auto", *ENGINES)


def choose(sc: Scenario, name: str = "auto", custom: bool = False) -> Engine:
    """The engine ``name`` (``"auto"``: the fastest that supports ``sc``; ``custom``:
    components built by the caller, which only the reference engine takes)."""
    if name == "auto":
        if custom:
            return ENGINES["reference"]
        return next(e for e in ENGINES.values() if e.refuses(sc) is None)
    if name not in ENGINES:
        raise EngineError(f"unknown engine {name!r}; choose one of {', '.join(CHOICES)}")
    engine = ENGINES[name]
    why = engine.refuses(sc)
    if why is not None:
        raise EngineError(f"--engine {name} cannot run this scenario: {why}")
    return engine


__all__ = ["CHOICES", "ENGINES", "NUMERICAL_ERRORS", "PROGRESS_EVERY", "CompiledEngine",
           "EngineError", "Outcome", "Progress", "ReferenceEngine", "choose", "generators",
           "n_steps"]
