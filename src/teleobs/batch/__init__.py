"""Many runs at once: worker processes, seeds, grids, and summaries over seeds."""

from .jobs import ProgressBar, RunResult, RunSpec, execute, run_all
from .stats import Summary, summarise
from .sweep import sweep

__all__ = ["ProgressBar", "RunResult", "RunSpec", "Summary", "execute", "run_all", "summarise",
           "sweep"]
