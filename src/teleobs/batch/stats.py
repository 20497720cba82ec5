"""Means and 95% intervals over seeds, per axis, of a metric that may be missing (diverged)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class Summary:
    """Per-axis ``mean`` and 95% ``half_width`` over the ``n`` seeds that have the value;
    ``missing`` seeds did not (their run diverged before the window)."""

    mean: list[float] | None
    half_width: list[float] | None
    n: int
    missing: int

    def text(self, unit: str = "", scale: float = 1.0, digits: int = 3) -> str:
        """``"0.061 ± 0.004, 0.061 ± 0.005 N"``, or ``"–"`` when no seed has the value."""
        if self.mean is None:
            return "–"
        parts = []
        for i, m in enumerate(self.mean):
            part = f"{m * scale:.{digits}g}"
            if self.half_width is not None and self.n > 1:
                part += f" ± {self.half_width[i] * scale:.{digits}g}"
            parts.append(part)
        total = self.n + self.missing
        extra = f" ({self.missing} of {total} runs diverged)" if self.missing else ""
        return ", ".join(parts) + (f" {unit}" if unit else "") + extra


def get(metrics: dict[str, Any], path: str) -> Any:
    """``get(m, "force_tracking_rms.second_half")``."""
    node: Any = metrics
    for part in path.split("."):
        node = None if node is None else node.get(part)
    return node


def summarise(metric_dicts: list[dict[str, Any]], path: str) -> Summary:
    """Mean and 95% Student-t interval over seeds of the per-axis metric at ``path``."""
    values = [get(m, path) for m in metric_dicts]
    rows = [v for v in values if v is not None and all(x is not None for x in v)]
    missing = len(values) - len(rows)
    if not rows:
        return Summary(None, None, 0, missing)
    arr = np.array(rows, dtype=float)
    mean = arr.mean(axis=0)
    if len(rows) > 1:
        half = stats.t.ppf(0.975, len(rows) - 1) * arr.std(axis=0, ddof=1) / np.sqrt(len(rows))
    else:
        half = np.zeros_like(mean)
    return Summary(mean.tolist(), half.tolist(), len(rows), missing)


__all__ = ["Summary", "get", "summarise"]
