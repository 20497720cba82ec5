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


def compare_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """``compare.md``'s table: one row per case, observer and tuning."""
    head = ("| case | observer | tuning | factor | t50 (ms) | overshoot (%) | bias (N) | "
            "RMSE f̂ (N) | noise std (N) | RMSE f̂_h (N) | runs | status |")
    lines = [head, "|" + "---|" * 12]
    for r in rows:
        lines.append(
            f"| {r['case']} | {r['observer']} | {r['tuning']} | {_g(r['scale'])} | "
            f"{_g(r['t50_ms'])} | {_g(r['overshoot_pct'], 2)} | {_g(r['bias_N'], 2)} | "
            f"{_pm(r['rmse_N'], r['rmse_ci_N'])} | {_pm(r['noise_std_N'], r['noise_std_ci_N'])}"
            f" | {_pm(r['rmse_master_N'], r['rmse_master_ci_N'])} | {r['runs']} | "
            f"{r['status']} |")
    return "\n".join(lines) + "\n"


def calibration_markdown(cals: Sequence[dict[str, Any]]) -> str:
    lines = ["| observer | tuning factor scales | published t50 (ms) | matched factor | "
             "matched t50 (ms) | runs | matched |", "|" + "---|" * 7]
    for c in cals:
        ok = "yes" if c["matched"] else f"no: {c['reason']}"
        lines.append(f"| {c['observer']} | {c['knob']} | {_g(c['published_t50_ms'])} | "
                     f"{_g(c['scale'], 4)} | {_g(c['t50_ms'], 4)} | {c['runs']} | {ok} |")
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
    fig, ax = plt.subplots(figsize=(6.4, 4.2), constrained_layout=True)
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


def _best(rows: Sequence[dict[str, Any]], key: str) -> list[dict[str, Any]]:
    return sorted((r for r in rows if math.isfinite(r[key])), key=lambda r: r[key])


def verdict(rows: Sequence[dict[str, Any]], front: Sequence[dict[str, Any]],
            observer: str = "eaob", tuning_: str = "matched") -> dict[str, list[str]]:
    """Where ``observer`` wins and where it loses under ``tuning_``, from the numbers: per case,
    its RMSE against the best other observer's (naming those without one: diverged); the bias
    under the wrong inertia; at matched delay also the noise at the front's point nearest
    50 ms."""
    wins: list[str] = []
    losses: list[str] = []
    cases = list(dict.fromkeys(r["case"] for r in rows))
    for c in cases:
        here = [r for r in rows if r["case"] == c and r["tuning"] == tuning_]
        mine = [r for r in here if r["observer"] == observer]
        others = _best([r for r in here if r["observer"] != observer], "rmse_N")
        without = [r["observer"] for r in here if r["observer"] != observer
                   and not math.isfinite(r["rmse_N"])]
        note = f"; {', '.join(without)}: no RMSE (diverged)" if without else ""
        if not mine or not others:
            if mine and math.isfinite(mine[0]["rmse_N"]) and without:
                wins.append(f"{c}: RMSE {mine[0]['rmse_N']:.3g} N, the only one{note}")
            continue
        me, rival = mine[0], others[0]
        if not math.isfinite(me["rmse_N"]):
            losses.append(f"{c}: no RMSE ({me['status']}); best {rival['observer']} "
                          f"{rival['rmse_N']:.3g} N{note}")
            continue
        ratio = me["rmse_N"] / rival["rmse_N"] if rival["rmse_N"] > 0 else math.inf
        text = (f"{c}: RMSE {me['rmse_N']:.3g} N against {rival['observer']}'s "
                f"{rival['rmse_N']:.3g} N, the best of the others ({ratio:.2f}×){note}")
        (wins if ratio < 1.0 else losses).append(text)
    inertia = [r for r in rows if r["case"] == "inertia" and r["tuning"] == tuning_]
    mine_i = [r for r in inertia if r["observer"] == observer]
    if mine_i and math.isfinite(mine_i[0]["bias_N"]):
        rivals = _best([r for r in inertia if r["observer"] != observer], "bias_N")
        if rivals:
            me, rival = mine_i[0], rivals[0]
            text = (f"bias under a 20% inertia error: {me['bias_N']:.2g} N against "
                    f"{rival['observer']}'s {rival['bias_N']:.2g} N")
            (wins if me["bias_N"] < rival["bias_N"] else losses).append(text)
    at50: dict[str, dict[str, Any]] = {}
    for r in front if tuning_ == "matched" else []:
        if math.isfinite(r["t50_ms"]) and math.isfinite(r["noise_std_N"]):
            prev = at50.get(r["observer"])
            if prev is None or abs(r["t50_ms"] - 50) < abs(prev["t50_ms"] - 50):
                at50[r["observer"]] = r
    if observer in at50 and len(at50) > 1:
        me = at50[observer]
        rival = min((r for o, r in at50.items() if o != observer),
                    key=lambda r: r["noise_std_N"])
        text = (f"noise at t50 ≈ {me['t50_ms']:.0f} ms: std {me['noise_std_N']:.3g} N against "
                f"{rival['observer']}'s {rival['noise_std_N']:.3g} N (t50 "
                f"{rival['t50_ms']:.0f} ms)")
        (wins if me["noise_std_N"] < rival["noise_std_N"] else losses).append(text)
    return {"wins": wins, "losses": losses}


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
    verdicts = {t: verdict(rows, front, tuning_=t) for t in ("matched", "published")}
    titles = {"matched": "at matched delay", "published": "as published"}
    for t, v in verdicts.items():
        md += (f"\n## Where the EAOB wins, {titles[t]}\n\n"
               + "".join(f"- {w}\n" for w in v["wins"] or ["none"])
               + f"\n## Where the EAOB loses, {titles[t]}\n\n"
               + "".join(f"- {w}\n" for w in v["losses"] or ["none"]))
    md += ("\n## Open-loop accuracy (exact model, no noise)\n\n"
           + "".join(f"- {a}\n" for a in accuracy(rows)))
    (out / "compare.md").write_text(md)
    intro = (
        f"<p>Every observer ({', '.join(p.observers)}) on the same cases under two tunings: "
        f"<b>published</b> (its scenario defaults) and <b>matched delay</b> (its one tuning "
        f"factor bisected until the noise-free open-loop force step reaches half its height "
        f"{tuning.TARGET * 1e3:g} ms after it, ±{tuning.TOLERANCE * 1e3:g} ms). Open-loop "
        f"cases: the 2-DOF arm at q = {openloop.Q0}, one noise-free run (t50, overshoot, bias "
        f"from five time constants after the step) and {p.seeds} runs with σ² = "
        f"{openloop.SIGMA2:g} rad² (RMSE, the noise's std), seeds 0 … {p.seeds - 1}. "
        f"Closed-loop cases: the whole teleoperator; a preset without random draws runs once. "
        f"± is a 95% Student-t interval over the seeds. It took {res['seconds']:.0f} s ("
        + ", ".join(f"{k} {v:.0f} s" for k, v in res.get("phases", {}).items()) + ")."
        + (f" Command: <code>{html.escape(command)}</code>." if command else "") + "</p>")
    sections = [
        Section("verdict", "Where the EAOB wins and where it loses",
                "<p>From the results table: each case's RMSE of f̂ against the best other "
                "observer's under the same tuning.</p>" + "".join(
                    f"<h3>{titles[t].capitalize()}: wins</h3>" + _ul(v["wins"])
                    + f"<h3>{titles[t].capitalize()}: losses</h3>" + _ul(v["losses"])
                    for t, v in verdicts.items())),
        Section("calibration", "Matched-delay calibration",
                markdown_table(calibration_markdown(cals), "calibration-table")),
        Section("results", "Results", "<p>Open-loop cases: " + html.escape(
            "; ".join(f"{k}: {d}" for k, d in openloop.CASES.items())) + ". RMSE f̂: f̂_e's "
            "(open loop: the one arm's); bias: open loop the largest axis's mean error after "
            "five time constants, closed loop f̂_e's over the last second.</p>"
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
