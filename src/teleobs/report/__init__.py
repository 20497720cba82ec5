"""Reproducing the paper: many runs, its figures, its claims, a report."""

from .jobs import ProgressBar, RunResult, RunSpec, execute, run_all
from .reproduce import plan, reproduce

__all__ = ["ProgressBar", "RunResult", "RunSpec", "execute", "plan", "reproduce", "run_all"]
