"""What runs inside a Dask worker process (imported only there, and by `cluster.connect`: it
imports ``distributed``, which the rest of teleobs does not need).

Dask pickles these by reference, by their names: a worker needs teleobs importable, the same
version and sources as the submitting process (`identity`, checked before each task).
"""

from __future__ import annotations

import asyncio
import signal
import time
from collections.abc import Callable
from typing import Any

from distributed import WorkerPlugin

from .cluster import ClusterError, identity

_WARM: dict[str, float] = {}


def _warm_up() -> float:
    """Load (or compile) the compiled engine in this worker process; the seconds it took."""
    from ..scenarios import load_scenario
    from ..simulation import simulate

    start = time.perf_counter()
    simulate(load_scenario("paper/nominal", {"duration": 0.002}))
    return time.perf_counter() - start


class WarmUp(WorkerPlugin):  # type: ignore[misc]
    """Warms the compiled engine as a worker joins, before its first task, off its event loop
    (a first compile takes minutes; the worker keeps talking to the scheduler meanwhile)."""

    name = "teleobs-warm-up"

    async def setup(self, worker: Any) -> None:
        _WARM["seconds"] = await asyncio.to_thread(_warm_up)


def warm_seconds() -> float | None:
    """How long this worker's warm-up took (None: it has not run)."""
    return _WARM.get("seconds")


def call(fn: Callable[[Any], Any], task: Any, expected: dict[str, str]) -> Any:
    """``fn(task)``, in a worker whose teleobs, numpy and numba are the submitter's."""
    here = identity()
    if here != expected:
        differ = ", ".join(f"{k} {here.get(k)} here, {v} there" for k, v in expected.items()
                           if here.get(k) != v)
        raise ClusterError(f"this worker's environment is not the submitting process's: "
                           f"{differ}")
    return fn(task)


def dask_setup(worker: Any) -> None:
    """Dask's preload hook, in each worker process of a `LocalCluster` teleobs starts (which
    begins with SIGINT and SIGTERM held back, `cluster.connect`): a Ctrl-C at the terminal
    reaches the whole process group and is the submitting process's to handle (it closes the
    cluster), so the worker ignores it rather than print a traceback; SIGTERM ends it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, (signal.SIGINT, signal.SIGTERM))
