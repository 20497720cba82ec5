"""Reproducing the paper: its figures, its claims, a report."""

from .reproduce import plan, reproduce

__all__ = ["plan", "reproduce"]
