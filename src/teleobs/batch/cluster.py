"""Runs on a Dask cluster (``--cluster``): the tasks of the process pool, submitted as Dask
futures, so that a study outgrows one machine without teleobs growing a scheduler of its own.

``local`` starts a `distributed.LocalCluster` in this process (one single-threaded worker
process per job; its scratch a teleobs temporary, `_scratch`); ``tcp://HOST:PORT`` connects to
a running scheduler (``dask scheduler``, then ``dask worker tcp://HOST:PORT`` on each machine,
in the same environment as teleobs), once the address has answered with Dask's handshake
(`handshake`: Dask itself would hang on an HTTP server, or read garbage as a length).

Each task is keyed by what it computes (a run: by its key, which names its grid point and its
seed) and by this connection (two sweeps sharing a scheduler never share a task). A task is
self-contained: a run carries its resolved scenario and the engine chosen here, its randomness
comes from its own seed only, and a worker runs it only if its teleobs sources, numpy and numba
are this process's (`identity`); so a cluster gives the pool's numbers, bit for bit, whatever
the number of workers. A worker that dies mid-task has the task re-run elsewhere (the
scheduler's ``allowed-failures``); a task that raises is tried `RETRIES` more times. Each
worker loads (or compiles) the compiled engine as it joins, before its first task, and the time
it took is reported (`Cluster.warm`). Nothing here imports ``distributed`` until a cluster is
asked for.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import logging
import os
import re
import shutil
import signal
import socket
import struct
import sys
import tempfile
import time
import urllib.request
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from functools import cache
from pathlib import Path
from typing import Any

from .. import _files, _signals

#: how to get Dask
EXTRA = 'pip install -e ".[cluster]"'
#: a scheduler's address
ADDRESS = re.compile(r"^tcp://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):([0-9]{1,5})$")
#: more tries of a task that raised (a worker that died is the scheduler's to count)
RETRIES = 1
#: seconds for a scheduler's address to answer with Dask's handshake (and then to connect),
#: and then for its first worker to join
CONNECT_TIMEOUT = 5.0
WORKER_TIMEOUT = 60.0
#: the most bytes a scheduler's handshake may take (Dask's takes about a hundred)
HANDSHAKE_BYTES = 65536
#: seconds between two asks of the scheduler for its worker count (for the progress bar)
COUNT_EVERY = 2.0
#: seconds between two looks for finished tasks
POLL = 0.02


class ClusterError(ValueError):
    """A cluster that cannot be used as asked; the message is one line."""


class ClusterLost(RuntimeError):
    """The scheduler went away, or cancelled the tasks, during a study (one line)."""


def check_address(text: str, jobs: int | None = None) -> str:
    """``text`` if it is ``local`` or ``tcp://HOST:PORT`` (and ``jobs`` None unless it is
    ``local``: a scheduler's workers are the ones started there), else `ClusterError`."""
    m = ADDRESS.match(text)
    if not (text == "local" or (m is not None and 0 < int(m.group(2)) <= 65535)):
        raise ClusterError(f"--cluster = {text!r}: expected 'local' or a scheduler's address, "
                           "tcp://HOST:PORT")
    if text != "local" and jobs is not None:
        raise ClusterError(f"--jobs = {jobs}: does not apply to --cluster = {text!r}, whose "
                           "workers are the ones started there")
    return text


def distributed_module() -> Any:
    """``distributed``, or `ClusterError` saying what to install."""
    try:
        import distributed
    except ImportError:
        raise ClusterError(f"--cluster needs Dask, which is not installed: {EXTRA}") from None
    return distributed


def task_key(name: str, what: str) -> str:
    """A Dask key for the task ``name`` that computes ``what`` (stable: the same task, the
    same key)."""
    return f"teleobs-{name}-{hashlib.sha256(what.encode()).hexdigest()[:20]}"


@cache
def identity() -> dict[str, str]:
    """What must be the same in a worker as here: teleobs's sources, numpy, numba, Python."""
    import numpy

    digest = hashlib.sha256()
    root = Path(__file__).resolve().parents[1]
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    try:
        import numba
        numba_version = str(numba.__version__)
    except Exception:  # noqa: BLE001 - the compiled engine then refuses, here and there
        numba_version = "none"
    return {"teleobs sources": digest.hexdigest()[:16], "numpy": numpy.__version__,
            "numba": numba_version, "python": sys.version.split()[0]}


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


class Cluster:
    """A connected Dask client (and the `LocalCluster` it started, if any)."""

    def __init__(self, address: str, client: Any, local: Any = None,
                 warm: dict[str, float] | None = None):
        self.address, self.client, self.local = address, client, local
        self.warm = warm or {}
        # this connection's part of every key: another client's tasks are never ours
        self.token = hashlib.sha256(f"{os.getpid()} {time.time_ns()} {id(self)}".encode()
                                    ).hexdigest()[:8]
        self._count = (0.0, 0)

    def workers(self) -> int:
        """How many workers the scheduler has (asked at most every `COUNT_EVERY` s)."""
        asked, n = self._count
        if time.monotonic() - asked > COUNT_EVERY:
            with contextlib.suppress(Exception):  # for display only
                n = len(self.client.nthreads())
            self._count = (time.monotonic(), n)
        return n

    @property
    def dashboard(self) -> str | None:
        """The scheduler's dashboard, if it answers there."""
        try:
            link = str(self.client.dashboard_link)
            with urllib.request.urlopen(link, timeout=2.0) as reply:  # noqa: S310 - http only
                return link if reply.status == 200 else None
        except Exception:  # noqa: BLE001 - no dashboard (no bokeh, or switched off)
            return None

    def _lost(self, exc: BaseException | None) -> ClusterLost:
        what = "cancelled" if exc is None else type(exc).__name__
        return ClusterLost(f"--cluster = {self.address!r}: lost the scheduler or its tasks "
                           f"({what})")

    def key(self, name: str, label: str) -> str:
        """The Dask key of the task ``name`` labelled ``label`` (e.g. a run's key) here."""
        return f"{task_key(name, label)}-{self.token}"

    def describe(self) -> str:
        """``dask local`` or ``dask tcp://...``, as outputs record it."""
        return f"dask {self.address}"

    @contextmanager
    def map(self, fn: Callable[[Any], Any], tasks: Sequence[Any], labels: Sequence[str],
            name: str = "run", tick: float = 0.5, on_tick: Callable[[], None] | None = None
            ) -> Iterator[Iterator[tuple[int, Any, str | None]]]:
        """Submit ``fn(task)`` for every task; yields an iterator of ``(i, fn(tasks[i]),
        None)`` as tasks finish, or ``(i, None, error)`` for one that raised on every try.
        ``on_tick`` is called every ``tick`` s while nothing finishes. Leaving the block
        early (an exception, an interruption) cancels what is still pending.
        `ClusterLost` if the scheduler goes away or cancels the tasks."""
        if len(set(labels)) != len(labels):
            raise ValueError("two tasks with the same label")
        from ._dask_worker import call

        futures = [self.client.submit(call, fn, task, identity(), key=self.key(name, label),
                                      retries=RETRIES)
                   for task, label in zip(tasks, labels, strict=True)]
        pending = dict(zip((f.key for f in futures), range(len(futures)), strict=True))
        try:
            yield self._results(futures, pending, tick, on_tick)
        finally:
            if pending:
                with contextlib.suppress(Exception):  # the scheduler may be gone already
                    self.client.cancel([futures[i] for i in pending.values()])

    def _results(self, futures: list[Any], pending: dict[Any, int], tick: float,
                 on_tick: Callable[[], None] | None
                 ) -> Iterator[tuple[int, Any, str | None]]:
        distributed = distributed_module()
        # told by the scheduler as each finishes: no round trip per wait
        arrived = distributed.as_completed(futures, loop=self.client.loop)
        last = time.monotonic()
        while pending:
            try:
                batch = arrived.next_batch(block=False)
            except Exception as exc:  # noqa: BLE001 - the scheduler went away
                raise self._lost(exc) from None
            _signals.check()  # an interruption lost on the way (`_signals`)
            if not batch:
                if on_tick is not None and time.monotonic() - last >= tick:
                    on_tick()
                    last = time.monotonic()
                time.sleep(POLL)
                continue
            for f in sorted(batch, key=lambda f: pending.get(f.key, -1)):
                if f.key not in pending:
                    continue  # told twice
                if f.status not in ("finished", "error"):  # cancelled: by the scheduler
                    raise self._lost(None)
                try:  # fetched from the worker, through the scheduler
                    result, error = ((f.result(), None) if f.status == "finished" else
                                     (None, _one_line(f.exception())))
                except Exception as exc:  # noqa: BLE001 - the scheduler (or worker) went away
                    raise self._lost(exc) from None
                i = pending.pop(f.key)
                f.release()
                yield i, result, error
            last = time.monotonic()


@contextmanager
def connect(address: str | None, jobs: int | None = None, quiet: bool = False,
            warm: bool = True) -> Iterator[Cluster | None]:
    """A `Cluster` at ``address`` (``None``: none, the process pool runs), its workers
    checked and (``warm``) their compiled engine loaded, closed on the way out; its workers
    and dashboard said on stderr unless ``quiet``."""
    if address is None:
        yield None
        return
    check_address(address, jobs)
    distributed = distributed_module()
    from . import _dask_worker

    quiet_logs = _quiet_logs()
    local = client = scratch = None
    finished = False
    try:
        try:
            if address == "local":
                import dask

                from .jobs import available_cores

                # the scheduler and the event loop's thread start with the signals held
                # back (a signal that arrives meanwhile is raised after); the workers,
                # started by that thread, inherit the block (their preload lets SIGTERM in
                # and ignores SIGINT), while the wait for them here can be interrupted
                with _signals.blocked():
                    scratch = _scratch()
                    with dask.config.set({"temporary-directory": str(scratch)}):
                        local = distributed.LocalCluster(
                            n_workers=0, threads_per_worker=1, processes=True,
                            dashboard_address="127.0.0.1:0", host="127.0.0.1",
                            silence_logs=logging.ERROR, preload=[_dask_worker.__name__],
                            local_directory=str(scratch))
                    client = distributed.Client(local, set_as_default=False)
                local.scale(jobs or available_cores())
                # Dask's own wait (a worker that fails to start raises), shielded: an
                # interruption must not cancel the start, which closing finishes
                local.sync(lambda: asyncio.shield(local._correct_state()))
            else:
                handshake(address)
                kind = server_type(address)
                if kind != "Scheduler":  # a worker or a nanny speaks Dask too
                    raise ClusterError(f"--cluster = {address!r}: not a Dask scheduler (a "
                                       f"Dask {kind}; give the scheduler's address)")
                client = distributed.Client(address, timeout=f"{CONNECT_TIMEOUT}s",
                                            set_as_default=False)
                _first_worker(client, address, quiet)
        except ClusterError:
            raise
        except Exception as exc:  # noqa: BLE001 - refused, timed out, a bad address, ...
            raise ClusterError(f"--cluster = {address!r}: cannot connect "
                               f"({_one_line(exc)})") from None
        cluster = Cluster(address, client, local, _check(client, address, warm))
        if not quiet:
            _say(cluster)
        yield cluster
        finished = True
    finally:
        with _signals.blocked():
            _close(client, local, scratch, finished)
        quiet_logs()


def _close(client: Any, local: Any, scratch: Path | None, finished: bool) -> None:
    """Close the client and the LocalCluster, then remove its scratch. Left early (an
    interruption, an error), the LocalCluster's workers are killed first: Dask's close would
    retire them gracefully, after the runs they are in."""
    from . import _dask_worker

    if local is not None and not finished:
        # the workers still starting too (Dask lists them only once all have started)
        for nanny in {*local.workers.values(), *getattr(local, "_created", ())}:
            with contextlib.suppress(Exception):
                nanny.close_gracefully()  # not restarted once killed
                if nanny.pid:
                    os.kill(nanny.pid, signal.SIGKILL)
    if client is not None:
        if local is None:  # a scheduler that stays: later workers need not warm up for us
            with contextlib.suppress(Exception):
                client.unregister_worker_plugin(_dask_worker.WarmUp.name)
        with contextlib.suppress(Exception):
            client.close()
    if local is not None:
        with contextlib.suppress(Exception):
            local.close()
    if scratch is not None:
        shutil.rmtree(scratch, ignore_errors=True)


def _scratch() -> Path:
    """A LocalCluster's scratch directory (Dask's ``dask-scratch-space``, its workers' spill
    and locks): a teleobs temporary in the system's temporary directory, which `connect`
    removes on the way out and, after a SIGKILL, the next one's `clean_stale`."""
    root = Path(tempfile.gettempdir())
    _files.clean_stale(root)
    made = Path(tempfile.mkdtemp(prefix=_files._temporary_prefix(root / "dask"), dir=root))
    _files.write_marker(made, "scratch", "the scratch directory of a Dask LocalCluster")
    return made


def handshake(address: str) -> None:
    """`ClusterError` unless ``tcp://HOST:PORT`` answers, within `CONNECT_TIMEOUT` s, with the
    handshake a Dask server sends first: anything else (an HTTP server, which waits for a
    request; garbage, which Dask would read as a length of exabytes) is one line."""
    m = ADDRESS.match(address)
    assert m is not None  # checked before (`check_address`)
    deadline = time.monotonic() + CONNECT_TIMEOUT
    try:
        sock = socket.create_connection((m.group(1).strip("[]"), int(m.group(2))),
                                        timeout=CONNECT_TIMEOUT)
    except OSError as exc:  # refused, unreachable, no such host
        raise ClusterError(f"--cluster = {address!r}: cannot connect ({_one_line(exc)})"
                           ) from None
    with sock:
        try:
            (size,) = struct.unpack("Q", _receive(sock, 8, deadline))
            ok = size <= HANDSHAKE_BYTES and _is_handshake(_receive(sock, size, deadline))
            why = None if ok else "its first message is not Dask's handshake"
        except TimeoutError:
            why = f"no Dask handshake within {CONNECT_TIMEOUT:g} s"
        except EOFError:
            why = "it closed the connection without a Dask handshake"
        except OSError as exc:
            why = _one_line(exc)
    if why is not None:
        raise ClusterError(f"--cluster = {address!r}: not a Dask scheduler ({why})")


def server_type(address: str) -> str:
    """What the Dask server at ``address`` says it is (``identity``'s type: "Scheduler",
    "Worker", "Nanny"), asked within `CONNECT_TIMEOUT` s before a `Client` is made: a client
    of a worker's port fails inside Dask and leaves a traceback at exit."""
    from distributed.core import rpc

    async def ask() -> Any:
        async with rpc(address, timeout=CONNECT_TIMEOUT) as server:
            return await asyncio.wait_for(server.identity(), CONNECT_TIMEOUT)

    try:
        info = asyncio.run(ask())
    except Exception as exc:  # noqa: BLE001 - whatever the server made of the question
        raise ClusterError(f"--cluster = {address!r}: not a Dask scheduler (it did not say "
                           f"what it is: {_one_line(exc)})") from None
    kind = info.get("type") if isinstance(info, dict) else None
    return kind if isinstance(kind, str) else "server of an unknown type"


def _is_handshake(data: bytes) -> bool:
    """Whether ``data`` (a message's frames) is Dask's handshake."""
    from distributed.protocol import loads
    from distributed.protocol.utils import unpack_frames

    try:
        frames, missing = unpack_frames(data, partial=True)
        message = loads(frames, deserialize=False)
    except Exception:  # noqa: BLE001 - whatever the frames or msgpack make of garbage
        return False
    return not missing and isinstance(message, dict) and {"compression", "python"} <= set(
        message)


def _receive(sock: socket.socket, n: int, deadline: float) -> bytes:
    """``n`` bytes from ``sock`` by ``deadline`` (`TimeoutError`; `EOFError` if it closes)."""
    data = b""
    while len(data) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError
        sock.settimeout(left)
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise EOFError
        data += chunk
    return data


def _first_worker(client: Any, address: str, quiet: bool) -> None:
    """Wait up to `WORKER_TIMEOUT` s for a scheduler without workers to get one, saying so."""
    if client.scheduler_info().get("workers"):
        return
    if not quiet:
        print(f"teleobs: dask {address}: no worker yet; waiting up to {WORKER_TIMEOUT:g} s "
              "for one", file=sys.stderr, flush=True)
    try:
        client.wait_for_workers(1, timeout=WORKER_TIMEOUT)
    except TimeoutError:
        raise ClusterError(f"--cluster = {address!r}: no worker joined within "
                           f"{WORKER_TIMEOUT:g} s") from None


def _check(client: Any, address: str, warm: bool) -> dict[str, float]:
    """Check that every worker has this environment; warm it (and every later one) before
    its first task; the warm-up's seconds per worker."""
    from . import _dask_worker

    try:
        theirs = client.run(identity)
    except Exception as exc:  # noqa: BLE001 - a worker without teleobs, or a broken one
        raise ClusterError(f"--cluster = {address!r}: a worker cannot import teleobs "
                           f"({_one_line(exc)}); workers need this process's environment"
                           ) from None
    for worker, found in sorted(theirs.items()):
        if found != identity():
            differ = ", ".join(f"{k} {v} there, {identity()[k]} here" for k, v in found.items()
                               if identity().get(k) != v)
            raise ClusterError(f"--cluster = {address!r}: worker {worker} has another "
                               f"environment than this process ({differ})")
    if not warm:
        return {}
    try:
        client.register_plugin(_dask_worker.WarmUp())
        seconds = client.run(_dask_worker.warm_seconds)
    except Exception as exc:  # noqa: BLE001
        raise ClusterError(f"--cluster = {address!r}: a worker failed to load the compiled "
                           f"engine ({_one_line(exc)})") from None
    return {w: float(s) for w, s in seconds.items() if s is not None}


def _say(cluster: Cluster) -> None:
    warm = sorted(cluster.warm.values())
    n = cluster.workers()
    line = f"teleobs: dask {cluster.address}: {n} worker{'' if n == 1 else 's'}"
    if warm:
        line += (f", compiled engine ready in {warm[0]:.1f} s" if len(warm) == 1 else
                 f", compiled engine ready in {warm[0]:.1f}–{warm[-1]:.1f} s")
    dashboard = cluster.dashboard
    if dashboard:
        line += f"; dashboard {dashboard}"
    print(line, file=sys.stderr, flush=True)


def _quiet_logs() -> Callable[[], None]:
    """Keep distributed's log (a worker lost, a task rescheduled) off stderr while teleobs
    reports; returns what puts the levels back."""
    # distributed sets some of its loggers' levels itself (distributed.client: warning)
    names = [n for n in list(logging.root.manager.loggerDict)
             if n.split(".")[0] in ("distributed", "tornado")]
    loggers = [logging.getLogger(name) for name in {"distributed", "tornado", *names}]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)

    def restore() -> None:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)
    return restore


__all__ = ["ADDRESS", "Cluster", "ClusterError", "ClusterLost", "EXTRA", "check_address",
           "connect", "identity", "task_key"]
