"""The metrics table (one row per preset × observer) and the discretisation study table."""

from __future__ import annotations

from typing import Any

from ..batch.stats import summarise
from ..metrics import ERRORS
from ..observers import OBSERVERS

AXES = (1, 2)


def _status(runs: list[dict[str, Any]]) -> str:
    counts: dict[str, int] = {}
    for m in runs:
        counts[m["status"]] = counts.get(m["status"], 0) + 1
    if len(runs) == 1:
        m = runs[0]
        return m["status"] + (f" at {m['t_diverged']:.3g} s" if m["t_diverged"] is not None
                              else "")
    return ", ".join(f"{n}× {s}" for s, n in sorted(counts.items()))


def metrics_rows(groups: dict[tuple[str, str], list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """One row per (preset, observer): every per-axis metric, mean over the seeds."""
    rows = []
    for (pid, obs), runs in groups.items():
        row: dict[str, Any] = {"preset": pid, "observer": obs, "seeds": len(runs),
                               "status": _status(runs)}
        for name in ERRORS:
            for window in ("whole", "second_half"):
                s = summarise(runs, f"{name}.{window}")
                for i in AXES:
                    row[f"{name}.{window}.{i}"] = None if s.mean is None else s.mean[i - 1]
                    if window == "second_half":
                        row[f"{name}.{window}.{i}.ci95"] = (None if s.half_width is None
                                                            else s.half_width[i - 1])
        for side in ("m", "s"):
            s = summarise(runs, f"final_theta_{side}_hat")
            # "–" (None) for an observer that does not estimate θ
            mean = s.mean if OBSERVERS[obs].estimates_theta else None
            for i in AXES:
                row[f"final_theta_{side}_hat.{i}"] = None if mean is None else mean[i - 1]
        rows.append(row)
    return rows


def _pair(row: dict[str, Any], name: str, scale: float = 1.0, ci: bool = True) -> str:
    parts = []
    for i in AXES:
        v = row.get(f"{name}.{i}")
        if v is None:
            parts.append("–")
            continue
        text = f"{v * scale:.3g}"
        h = row.get(f"{name}.{i}.ci95") if ci else None
        if h and row["seeds"] > 1:
            text += f" ± {h * scale:.2g}"
        parts.append(text)
    return ", ".join(parts)


def metrics_markdown(rows: list[dict[str, Any]]) -> str:
    """``metrics.md``: second-half RMS per axis (mean ± 95% interval over seeds)."""
    lines = ["| preset | observer | seeds | status | force tracking f_h − f̂_e (N) | "
             "f_h − f̂_h (N) | f_e − f̂_e (N) | Z_m − Z_s (mm) | final θ̂ master | "
             "final θ̂ slave |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['preset']} | {r['observer']} | {r['seeds']} | {r['status']} | "
            f"{_pair(r, 'force_tracking_rms.second_half')} | "
            f"{_pair(r, 'f_h_estimation_rms.second_half')} | "
            f"{_pair(r, 'f_e_estimation_rms.second_half')} | "
            f"{_pair(r, 'position_tracking_rms.second_half', 1e3)} | "
            f"{_pair(r, 'final_theta_m_hat', ci=False)} | "
            f"{_pair(r, 'final_theta_s_hat', ci=False)} |")
    return "\n".join(lines) + "\n"


def _worst(m: dict[str, Any], name: str, scale: float = 1.0) -> str:
    v = m.get(name, {}).get("second_half")
    if not v or any(x is None for x in v):
        return "–"
    return f"{max(v) * scale:.3g}"


def study_markdown(entries: list[tuple[str, str, str, float, dict[str, Any]]]) -> str:
    """Discretisation study: ``(preset, observer, discretisation, dt, metrics)`` per row;
    the worse axis of each second-half RMS."""
    lines = ["| preset | observer | EAOB discretisation | dt (ms) | status | "
             "force tracking (N) | f_h − f̂_h (N) | f_e − f̂_e (N) | Z_m − Z_s (mm) | "
             "final θ̂ slave |", "|---|---|---|---|---|---|---|---|---|---|"]
    for pid, obs, disc, dt, m in entries:
        status = m["status"] + (f" at {m['t_diverged']:.3g} s" if m["t_diverged"] is not None
                                else "")
        th = m.get("final_theta_s_hat")
        theta = "–" if th is None else ", ".join(f"{x:.3g}" for x in th)
        lines.append(f"| {pid} | {obs} | {disc} | {dt * 1e3:g} | {status} | "
                     f"{_worst(m, 'force_tracking_rms')} | {_worst(m, 'f_h_estimation_rms')} | "
                     f"{_worst(m, 'f_e_estimation_rms')} | "
                     f"{_worst(m, 'position_tracking_rms', 1e3)} | {theta} |")
    return "\n".join(lines) + "\n"


def robots_markdown(rows: list[tuple[str, str, dict[str, Any], float]]) -> str:
    """The URDF-robot cases, a row per preset × observer: ``(preset, observer, metrics,
    true payload)``; RMS over the second half."""
    head = ["preset", "observer", "status", "f_e − f̂_e (N)", "f_h − f̂_e (N)",
            "final payload θ̂ slave (kg)", "true (kg)", "final f_e (N)", "final f̂_e (N)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def vec(v: Any) -> str:
        return "–" if v is None else ", ".join("–" if x is None else f"{x:.3g}" for x in v)

    for pid, obs, m, mass in rows:
        status = m["status"] + (f" at {m['t_diverged']:.3g} s" if m["t_diverged"] else "")
        lines.append("| " + " | ".join([
            pid, obs, status, vec(m["f_e_estimation_rms"]["second_half"]),
            vec(m["force_tracking_rms"]["second_half"]),
            vec(m["final_theta_s_hat"] if OBSERVERS[obs].estimates_theta else None),
            f"{mass:g}", vec(m["final_f_e"]), vec(m["final_f_e_hat"])]) + " |")
    return "\n".join(lines) + "\n"


__all__ = ["robots_markdown", "metrics_markdown", "metrics_rows", "study_markdown"]
