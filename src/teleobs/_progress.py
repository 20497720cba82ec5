"""Progress on a terminal: the bar of sweeps, `reproduce` and `animate` (`ProgressBar`) and the
line of a long `teleobs run` (`RunProgress`). A leaf: the command line imports it without the
batch machinery (and its scipy.stats)."""

from __future__ import annotations

import sys
import time
from typing import Any


class ProgressBar:
    """A one-line progress bar on a terminal; silent when stderr is not one.

    ``bar(done, total, what)`` fills the bar by the count; `run_all` ticks it instead
    (`tick`), with the share of the simulated time done and the worker count."""

    def __init__(self, label: str, stream: Any = None):
        self.stream = stream or sys.stderr
        self.label = label
        self.enabled = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.start = time.perf_counter()

    def __call__(self, done: int, total: int, what: str, fraction: float | None = None,
                 workers: int | None = None) -> None:
        """Redraw after ``done`` of ``total``, filled to ``fraction`` (of the work, 0 to 1)
        when given, else to ``done / total``."""
        if not self.enabled:
            return
        width = 30
        share = done / total if fraction is None else min(max(fraction, 0.0), 1.0)
        fill = int(width * share)
        elapsed = time.perf_counter() - self.start
        line = f"\r{self.label} [{'#' * fill}{'.' * (width - fill)}] {done}/{total} "
        if fraction is not None:
            line += f"{100 * share:3.0f}% simulated "
        line += f"{elapsed:5.0f} s  "
        if workers is not None:
            line += f"{workers} worker{'' if workers == 1 else 's'}  "
        self.stream.write(f"{line}{what[:40]:<40}")
        if done == total:
            self.stream.write("\n")
        self.stream.flush()

    def tick(self, done: int, total: int, fraction: float, workers: int, what: str = "") -> None:
        """Redraw with ``fraction`` of the simulated time done by ``workers`` processes
        (`run_all`), ``done`` of ``total`` runs finished."""
        self(done, total, what, fraction, workers)


#: seconds a ``teleobs run`` takes before its progress line shows (a short run shows none)
RUN_LINE_AFTER = 2.0


class RunProgress:
    """The line of ``teleobs run`` on a terminal: the simulated time reached of the run's,
    and the time elapsed; shown only once the run has taken ``after`` s (default
    `RUN_LINE_AFTER`), and silent when the stream is not a terminal. Call it with the
    simulated time (`simulate`'s ``progress``); `finish` clears the line."""

    def __init__(self, duration: float, stream: Any = None, after: float | None = None):
        self.stream = stream or sys.stderr
        self.duration = duration
        self.after = RUN_LINE_AFTER if after is None else after
        self.enabled = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.start = time.perf_counter()
        self.shown = 0  # characters of the line on the terminal

    def __call__(self, t: float) -> None:
        """Redraw at simulated time ``t`` (s)."""
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        if elapsed < self.after:
            return
        share = min(max(t / self.duration, 0.0), 1.0) if self.duration > 0 else 1.0
        line = (f"teleobs: simulated {t:.2f} of {self.duration:g} s ({100 * share:.0f}%), "
                f"{elapsed:.0f} s elapsed")
        self.stream.write("\r" + line.ljust(self.shown))
        self.stream.flush()
        self.shown = max(self.shown, len(line))

    def finish(self) -> None:
        """Clear the line (if one was drawn)."""
        if self.shown:
            self.stream.write("\r" + " " * self.shown + "\r")
            self.stream.flush()
            self.shown = 0


__all__ = ["RUN_LINE_AFTER", "ProgressBar", "RunProgress"]
