"""What `teleobs compare` writes: the tables (CSV and Markdown), the noise–delay front figure
and ``compare.html``, whose text is made from the numbers (`verdict`)."""

from __future__ import annotations

import html
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .._files import to_csv
from ..report import style
from ..report.html import Section, figure, markdown_table, page
from . import openloop, tuning
from .study import COLUMNS, Plan

BIAS_LIMIT = 0.02  # N: the open-loop step's bias with the exact model and no noise
ZERO_LIMIT = 1e-3  # N: the zero-force run's largest |f̂|


def _g(v: Any, digits: int = 3) -> str:
    if isinstance(v, float):
        return "–" if not math.isfinite(v) else f"{v:.{digits}g}"
    return str(v)


def _pm(mean: float, half: float) -> str:
    if not math.isfinite(mean):
        return "–"
    return f"{mean:.3g}" + (f" ± {half:.2g}" if math.isfinite(half) and half > 0 else "")


def _factor(r: dict[str, Any]) -> str:
    if math.isfinite(r.get("scale_master", math.nan)):
        return f"m {_g(r['scale_master'])}, s {_g(r['scale'])}"
    return _g(r["scale"])


def compare_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """``compare.md``'s table: one row per case, observer and tuning."""
    head = ("| case | observer | tuning | factor | t50 (ms) | overshoot (%) | bias (N) | "
            "drift (N) | settled error (N) | RMSE f̂ (N) | noise std (N) | RMSE f̂_h (N) | "
            "runs | status |")
    lines = [head, "|" + "---|" * 14]
    for r in rows:
        lines.append(
            f"| {r['case']} | {r['observer']} | {r['tuning']} | {_factor(r)} | "
            f"{_g(r['t50_ms'])} | {_g(r['overshoot_pct'], 2)} | {_g(r['bias_N'], 2)} | "
            f"{_g(r['drift_N'], 2)} | {_g(r['error_N'], 2)} | "
            f"{_pm(r['rmse_N'], r['rmse_ci_N'])} | "
            f"{_pm(r['noise_std_N'], r['noise_std_ci_N'])}"
            f" | {_pm(r['rmse_master_N'], r['rmse_master_ci_N'])} | {r['runs']} | "
            f"{r['status']} |")
    return "\n".join(lines) + "\n"


def calibration_markdown(cals: Sequence[dict[str, Any]]) -> str:
    lines = ["| observer | preset | side | tuning factor scales | published t50 (ms) | "
             "matched factor | matched t50 (ms) | runs | matched |", "|" + "---|" * 9]
    for c in cals:
        ok = "yes" if c["matched"] else f"no: {c['reason']}"
        lines.append(f"| {c['observer']} | {c['preset']} | {c['side']} | {c['knob']} | "
                     f"{_g(c['published_t50_ms'])} | {_g(c['scale'], 4)} | "
                     f"{_g(c['t50_ms'], 4)} | {c['runs']} | {ok} |")
    return "\n".join(lines) + "\n"


def front_markdown(front: Sequence[dict[str, Any]]) -> str:
    lines = ["| observer | factor | t50 (ms) | noise std (N) | bias (N) | runs | status |",
             "|" + "---|" * 7]
    for r in front:
        lines.append(f"| {r['observer']} | {_g(r['scale'], 4)} | {_g(r['t50_ms'])} | "
                     f"{_pm(r['noise_std_N'], r['noise_std_ci_N'])} | {_g(r['bias_N'], 2)} | "
                     f"{r['runs']} | {r['status']} |")
    return "\n".join(lines) + "\n"


def front_figure(out: Path, front: Sequence[dict[str, Any]]) -> Path:
    """``front.png/pdf``: noise std against t50 per observer (log–log, 95% bars)."""
    plt = style.plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2), layout=style.LAYOUT)
    observers = list(dict.fromkeys(r["observer"] for r in front))
    for o in observers:
        rs = [r for r in front if r["observer"] == o and math.isfinite(r["t50_ms"])
              and math.isfinite(r["noise_std_N"]) and r["noise_std_N"] > 0]
        if not rs:
            continue
        ax.errorbar([r["t50_ms"] for r in rs], [r["noise_std_N"] for r in rs],
                    yerr=[r["noise_std_ci_N"] for r in rs], fmt="o-", ms=4, capsize=2,
                    color=style.colour(o), label=o)
    ax.axvline(1e3 * tuning.TARGET, color="0.5", lw=0.8, ls="--")
    ax.set_xscale("log")
    ax.set_yscale("log")
    style.finish(ax, f"noise–delay front (σ² = {openloop.SIGMA2:g} rad², open-loop step)",
                 "noise std of f̂ (N)", "step t50 (ms)")
    style.save(fig, out / "front")
    return out / "front.png"


def _usable(r: dict[str, Any], tuning_: str = "matched") -> bool:
    """A row the verdict may rank: no run diverged, the RMSE known and, at matched delay, its
    calibration reached the target (a drifting or unsettled run completed: it is ranked, and
    its status shown)."""
    status = str(r["status"])
    if "diverged" in status or (tuning_ == "matched" and "not matched" in status):
        return False
    return math.isfinite(r["rmse_N"])


def _shown(r: dict[str, Any]) -> str:
    return "" if r["status"] == "ok" else f" ({r['status']})"


def _apart(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether the two RMSEs' 95% intervals do not overlap (a single run: its value)."""
    ha = a["rmse_ci_N"] if math.isfinite(a["rmse_ci_N"]) else 0.0
    hb = b["rmse_ci_N"] if math.isfinite(b["rmse_ci_N"]) else 0.0
    return abs(a["rmse_N"] - b["rmse_N"]) > ha + hb


def verdict(rows: Sequence[dict[str, Any]], front: Sequence[dict[str, Any]],
            observer: str = "eaob", tuning_: str = "matched") -> dict[str, list[str]]:
    """Where ``observer`` wins, loses or ties under ``tuning_``, from the numbers: per case,
    its RMSE against the best other observer whose runs all completed (the others named);
    a tie when the two 95% intervals overlap. Also the settled error under the wrong inertia
    and, at matched delay, the noise at the front's point nearest `tuning.TARGET`."""
    out: dict[str, list[str]] = {"wins": [], "losses": [], "ties": []}
    cases = list(dict.fromkeys(r["case"] for r in rows))
    for c in cases:
        here = [r for r in rows if r["case"] == c and r["tuning"] == tuning_]
        mine = [r for r in here if r["observer"] == observer]
        if not mine:
            continue
        me = mine[0]
        others = sorted((r for r in here if r["observer"] != observer
                         and _usable(r, tuning_)), key=lambda r: r["rmse_N"])
        failed = [f"{r['observer']} ({r['status']})" for r in here
                  if r["observer"] != observer and not _usable(r, tuning_)]
        note = f"; not ranked: {', '.join(failed)}" if failed else ""
        if not others and not failed:
            continue  # nobody to compare with
        if not _usable(me, tuning_):
            best = (f"; best {others[0]['observer']} {others[0]['rmse_N']:.3g} N"
                    if others else "")
            out["losses"].append(f"{c}: {observer} {me['status']}{best}{note}")
            continue
        if not others:
            out["wins"].append(f"{c}: RMSE {me['rmse_N']:.3g} N{_shown(me)}, the only one "
                               f"ranked{note}")
            continue
        rival = others[0]
        ratio = me["rmse_N"] / rival["rmse_N"] if rival["rmse_N"] > 0 else math.inf
        text = (f"{c}: RMSE {_pm(me['rmse_N'], me['rmse_ci_N'])} N{_shown(me)} against "
                f"{rival['observer']}'s {_pm(rival['rmse_N'], rival['rmse_ci_N'])} "
                f"N{_shown(rival)}, the best of the others ({ratio:.2f}×){note}")
        key = "ties" if not _apart(me, rival) else ("wins" if ratio < 1.0 else "losses")
        out[key].append(text)
    inertia = [r for r in rows if r["case"] == "inertia" and r["tuning"] == tuning_
               and math.isfinite(r["error_N"]) and _usable(r, tuning_)]
    mine_i = [r for r in inertia if r["observer"] == observer]
    rivals = sorted((r for r in inertia if r["observer"] != observer),
                    key=lambda r: r["error_N"])
    if mine_i and rivals:
        me, rival = mine_i[0], rivals[0]
        text = (f"noise-free error under a 20% inertia error (settled RMS): "
                f"{me['error_N']:.2g} N against {rival['observer']}'s {rival['error_N']:.2g} N")
        # noise-free numbers have no interval: within 5% of each other is a tie
        if abs(me["error_N"] - rival["error_N"]) <= 0.05 * max(me["error_N"],
                                                                rival["error_N"]):
            out["ties"].append(text)
        else:
            out["wins" if me["error_N"] < rival["error_N"] else "losses"].append(text)
    target = 1e3 * tuning.TARGET
    at: dict[str, dict[str, Any]] = {}
    for r in front if tuning_ == "matched" else []:
        # only points that reached their t50, within 10% of the target, and did not diverge
        status = str(r.get("status", ""))
        if (math.isfinite(r["t50_ms"]) and math.isfinite(r["noise_std_N"])
                and abs(r["t50_ms"] - target) <= 0.1 * target
                and "diverged" not in status and "off its target" not in status):
            prev = at.get(r["observer"])
            if prev is None or abs(r["t50_ms"] - target) < abs(prev["t50_ms"] - target):
                at[r["observer"]] = r
    if observer in at and len(at) > 1:
        me = at[observer]
        rival = min((r for o, r in at.items() if o != observer),
                    key=lambda r: r["noise_std_N"])
        text = (f"noise at t50 ≈ {me['t50_ms']:.0f} ms: std {me['noise_std_N']:.3g} N against "
                f"{rival['observer']}'s {rival['noise_std_N']:.3g} N (t50 "
                f"{rival['t50_ms']:.0f} ms, bias {rival['bias_N']:.2g} N)")
        out["wins" if me["noise_std_N"] < rival["noise_std_N"] else "losses"].append(text)
    return out


def accuracy(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The open-loop accuracy checks per observer and tuning, as sentences: the step's bias
    below `BIAS_LIMIT` and the zero-force run's |f̂| below `ZERO_LIMIT`."""
    out = []
    for r in rows:
        if r["loop"] != "open" or r["case"] not in ("step", "zero"):
            continue
        if r["case"] == "step":
            ok = math.isfinite(r["bias_N"]) and r["bias_N"] < BIAS_LIMIT
            out.append(f"{r['observer']} ({r['tuning']}): step bias {_g(r['bias_N'], 2)} N, "
                       f"{'below' if ok else 'NOT below'} {BIAS_LIMIT:g} N")
        else:
            ok = math.isfinite(r["max_abs_N"]) and r["max_abs_N"] < ZERO_LIMIT
            out.append(f"{r['observer']} ({r['tuning']}): zero-force max |f̂| "
                       f"{_g(r['max_abs_N'], 2)} N, {'below' if ok else 'NOT below'} "
                       f"{ZERO_LIMIT:g} N")
    return out


def _ul(items: Sequence[str]) -> str:
    if not items:
        return "<p>None.</p>"
    return "<ul>" + "".join(f"<li>{html.escape(i)}</li>" for i in items) + "</ul>"


def write(out: Path, res: dict[str, Any], rows: list[dict[str, Any]],
          front: list[dict[str, Any]], cals: list[dict[str, Any]], command: str = "") -> None:
    """Every output file of a compare into ``out`` (a directory being written)."""
    p: Plan = res["plan"]
    (out / "compare.csv").write_text(to_csv([{k: r[k] for k in COLUMNS} for r in rows]))
    (out / "calibration.csv").write_text(to_csv(cals))
    md = ("# teleobs compare\n\n## Matched-delay calibration\n\n" + calibration_markdown(cals)
          + "\n## Results\n\n" + compare_markdown(rows))
    if front:
        (out / "front.csv").write_text(to_csv(front))
        md += "\n## Noise–delay front\n\n" + front_markdown(front)
        front_figure(out, front)
    compared = "eaob" in p.observers
    verdicts = ({t: verdict(rows, front, tuning_=t) for t in ("matched", "published")}
                if compared else {})
    titles = {"matched": "at matched delay", "published": "as published"}
    for t, v in verdicts.items():
        for key, word in (("wins", "wins"), ("losses", "loses"), ("ties", "ties")):
            md += (f"\n## Where the EAOB {word}, {titles[t]}\n\n"
                   + "".join(f"- {w}\n" for w in v[key] or ["none"]))
    if not compared:
        md += "\n## The EAOB\n\nNot among the observers compared: no verdict.\n"
    md += ("\n## Open-loop accuracy (exact model, no noise)\n\n"
           + "".join(f"- {a}\n" for a in accuracy(rows)))
    (out / "compare.md").write_text(md)
    intro = (
        f"<p>Every observer ({', '.join(p.observers)}) on the same cases under two tunings: "
        f"<b>published</b> (each preset's own tuning) and <b>matched delay</b> (its one tuning "
        f"factor bisected, per preset and per side when the sides are tuned apart, until the "
        f"noise-free open-loop force step on that preset's arm (the 2-DOF arm at q = Q0, "
        f"away from the paper's singular start) and tuning, with the exact model, reaches half "
        f"its height {tuning.TARGET * 1e3:g} ms after it, ±{tuning.TOLERANCE * 1e3:g} ms). "
        f"Open-loop cases: the 2-DOF arm at q = {openloop.Q0} with "
        f"<code>{openloop.PRESET}</code>'s tuning (the paper's for this noise; its R = 1e-5 is "
        f"read as an intensity, R_d = R/Ts = 1e-2 rad², 1000 times the true variance), one "
        f"noise-free run (t50, overshoot, bias and "
        f"drift from five time constants after the step) and {p.seeds} runs with σ² = "
        f"{openloop.SIGMA2:g} rad² (RMSE, the noise's std), seeds 0 … {p.seeds - 1}. "
        f"Closed-loop cases: the whole teleoperator; a preset without random draws runs once. "
        f"± is a 95% Student-t interval over the seeds. It took {res['seconds']:.0f} s ("
        + ", ".join(f"{k} {v:.0f} s" for k, v in res.get("phases", {}).items()) + ")."
        + (f" Command: <code>{html.escape(command)}</code>." if command else "") + "</p>")
    sections = [
        Section("verdict", "Where the EAOB wins and where it loses",
                "<p>From the results table: each case's RMSE of f̂ against the best other "
                "observer's under the same tuning, among those whose runs all completed; a "
                "tie when the two 95% intervals overlap.</p>"
                + ("" if compared else "<p>The EAOB was not among the observers compared: "
                   "no verdict.</p>") + "".join(
                    f"<h3>{titles[t].capitalize()}: {key}</h3>" + _ul(v[key])
                    for t, v in verdicts.items() for key in ("wins", "losses", "ties"))),
        Section("calibration", "Matched-delay calibration",
                markdown_table(calibration_markdown(cals), "calibration-table")),
        Section("results", "Results", "<p>Open-loop cases: " + html.escape(
            "; ".join(f"{k}: {d}" for k, d in openloop.CASES.items())) + ". RMSE f̂: f̂_e's "
            "(open loop: the one arm's, noise included); bias: open loop the largest axis's "
            "mean error from five time constants after the step (the step only: the other "
            "cases repeat), closed loop f̂_e's over the last second; drift: the step's mean "
            "error's change across that window (status drifting above 0.02 N); settled "
            "error: the noise-free RMS error over it.</p>"
            + markdown_table(compare_markdown(rows), "compare-table")),
        Section("accuracy", "Open-loop accuracy (exact model, no noise)", _ul(accuracy(rows))),
    ]
    if front:
        sections.append(Section(
            "front", "Noise–delay front",
            figure(out / "front.png", out, "noise–delay front")
            + markdown_table(front_markdown(front), "front-table")))
    (out / "compare.html").write_text(page("teleobs compare", intro, sections))


__all__ = ["BIAS_LIMIT", "ZERO_LIMIT", "accuracy", "calibration_markdown", "compare_markdown",
           "front_figure", "front_markdown", "verdict", "write"]
