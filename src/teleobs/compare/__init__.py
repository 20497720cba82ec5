"""`teleobs compare`: every registered observer on the same cases, as published and at
matched delay, with the noise–delay front (`study`), its open-loop cases (`openloop`), the
matched-delay bisection (`tuning`) and what it writes (`page`)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from .._files import prepare_output
from .._progress import ProgressBar
from . import openloop, page, study, tuning


def compare(out: str | Path, seeds: int = 10, jobs: int | None = None,
            observers: list[str] | None = None, quick: bool = False, force: bool = False,
            quiet: bool = False, command: str = "") -> dict[str, Any]:
    """Run the comparison and write ``out`` in one move (its location checked before any run);
    returns the calibrations, the rows and the verdict."""
    p = study.plan(seeds, observers, quick)
    start = time.perf_counter()
    with prepare_output(out, force, "compare", command) as output:
        bars: dict[str, ProgressBar] = {}

        def progress(name: str, done: int, total: int) -> None:
            if quiet:
                return
            bar = bars.setdefault(name, ProgressBar(f"{name:11s}"))
            bar(done, total, name)

        res = study.run(p, jobs, progress)
        rows, front, cals = study.tables(res)
        with output.writing() as tmp:
            page.write(tmp, res, rows, front, cals, command)
    return {"calibrations": cals, "rows": rows, "front": front,
            "verdict": page.verdict(rows, front), "seconds": time.perf_counter() - start,
            "phases": res["phases"]}


__all__ = ["compare", "openloop", "page", "study", "tuning"]
