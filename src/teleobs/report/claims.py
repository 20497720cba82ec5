"""The paper's claims as measured pass/fail (Section 4.3.2-4.3.3, as listed in the reproduction
issue). Second half of each 10 s run unless said otherwise; noisy cases are judged on the mean
over the seeds, shown with its 95% interval.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ..batch.stats import Summary, get, summarise

TRUE_THETA = np.array([1.0, 2.0])
Group = Callable[[str, str], list[dict[str, Any]]]


@dataclass
class Claim:
    """One claim: what the paper says, what was measured against which threshold, the verdict."""

    id: str
    case: str
    claim: str
    measured: list[str] = field(default_factory=list)
    threshold: list[str] = field(default_factory=list)
    checks: list[bool] = field(default_factory=list)
    note: str = ""
    uses: list[str] = field(default_factory=list)  # "preset observer" groups it reads

    @property
    def passed(self) -> bool:
        """All checks hold (and there was something to check)."""
        return bool(self.checks) and all(self.checks)

    def check(self, what: str, value: str, threshold: str, ok: bool) -> None:
        """Record one measured figure and its verdict."""
        self.measured.append(f"{what}: {value}")
        self.threshold.append(f"{what} {threshold}")
        self.checks.append(bool(ok))

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        d = asdict(self)
        d["passed"] = self.passed
        return d


def _below(s: Summary, limit: float) -> bool:
    return s.mean is not None and s.missing == 0 and all(m < limit for m in s.mean)


def _theta_within(s: Summary, rel: float) -> bool:
    return (s.mean is not None and s.missing == 0
            and bool(np.all(np.abs(np.array(s.mean) / TRUE_THETA - 1.0) < rel)))


def _status(runs: list[dict[str, Any]]) -> str:
    counts: dict[str, int] = {}
    for m in runs:
        counts[m["status"]] = counts.get(m["status"], 0) + 1
    return ", ".join(f"{n}× {s}" for s, n in sorted(counts.items()))


def _force_and_position(c: Claim, runs: list[dict[str, Any]], force: float, pos_mm: float) -> None:
    ft = summarise(runs, "force_tracking_rms.second_half")
    c.check("force-tracking RMS f_h − f̂_e", ft.text("N"), f"< {force:g} N per axis",
            _below(ft, force))
    pos = summarise(runs, "position_tracking_rms.second_half")
    c.check("position RMS Z_m − Z_s", pos.text("mm", 1e3), f"< {pos_mm:g} mm per axis",
            _below(pos, pos_mm * 1e-3))


def _final_theta(c: Claim, runs: list[dict[str, Any]], rel: float = 0.05) -> None:
    for side in ("m", "s"):
        th = summarise(runs, f"final_theta_{side}_hat")
        name = "master" if side == "m" else "slave"
        c.check(f"final θ̂ {name}", th.text(), f"within {rel:.0%} of (1.0, 2.0)",
                _theta_within(th, rel))


def _estimation_better(c: Claim, eaob: list[dict[str, Any]], nic: list[dict[str, Any]],
                       label: str) -> None:
    if nic and all(m["status"] == "diverged" for m in nic):
        t = min(m["t_diverged"] for m in nic)
        c.check(f"{label}: Nicosia", f"diverged in every run (first at {t:.3g} s)",
                "diverges, or has a higher estimation RMS", True)
        return
    for which in ("f_h", "f_e"):
        path = f"{which}_estimation_rms.second_half"
        e, n = summarise(eaob, path), summarise(nic, path)
        ok = (e.mean is not None and e.missing == 0 and n.mean is not None
              and all(a < b for a, b in zip(e.mean, n.mean, strict=True)))
        c.check(f"{label}: {which} estimation RMS EAOB vs Nicosia",
                f"{e.text('N')} vs {n.text('N')}", "EAOB lower on each axis", ok)


def evaluate(group: Group, c2_long: dict[str, Any], c2_duration: float,
             duration: float = 10.0) -> list[Claim]:
    """Every claim, from the 10 s runs (``group(preset, observer)``: one metrics dict per seed)
    and the longer ``paper/params`` EAOB run for C2's parameter convergence."""
    claims: list[Claim] = []
    used: list[str] = []

    def runs_of(pid: str, obs: str) -> list[dict[str, Any]]:
        used.append(f"{pid} {obs}")
        return group(pid, obs)

    def done(claim: Claim) -> None:
        claim.uses = sorted(set(used))
        used.clear()
        notes = [f"{key}: {_status(group(*key.split()))}" for key in claim.uses
                 if any(m["status"] != "ok" for m in group(*key.split()))]
        claim.note = "; ".join(([claim.note] if claim.note else []) + notes)
        claims.append(claim)

    c = Claim("C1", "paper/nominal, EAOB", "accurate force tracking and position tracking; θ̂ "
              "stays at (1.0, 2.0)")
    runs = runs_of("paper/nominal", "eaob")
    _force_and_position(c, runs, 0.1, 1.0)
    _final_theta(c, runs)
    done(c)

    c = Claim("C2", "paper/params, EAOB", "θ̂ of both sides converges from (1.2, 2.4) to "
              "(1.0, 2.0); force tracking still accurate",
              note=f"θ̂ judged at the end of a {c2_duration:g} s run; force tracking over the "
                   f"second half of the {duration:g} s run")
    for side in ("m", "s"):
        name = "master" if side == "m" else "slave"
        start = c2_long.get(f"initial_theta_{side}_hat")
        c.check(f"initial θ̂ {name}", _vec(start), "= (1.2, 2.4)",
                start is not None and np.allclose(start, 1.2 * TRUE_THETA, rtol=1e-12))
        end = summarise([c2_long], f"final_theta_{side}_hat")
        c.check(f"θ̂ {name} at {c2_duration:g} s", end.text(), "within 5% of (1.0, 2.0)",
                _theta_within(end, 0.05))
    ft = summarise(runs_of("paper/params", "eaob"), "force_tracking_rms.second_half")
    c.check("force-tracking RMS f_h − f̂_e", ft.text("N"), "< 0.2 N per axis", _below(ft, 0.2))
    done(c)

    c = Claim("C3", "paper/noise, EAOB", "force and position tracking stay good with "
              "measurement noise")
    _force_and_position(c, runs_of("paper/noise", "eaob"), 0.3, 5.0)
    done(c)

    c = Claim("C4", "paper/both, EAOB", "as C3 with parameter variation too, and θ̂ converges")
    runs = runs_of("paper/both", "eaob")
    _force_and_position(c, runs, 0.3, 5.0)
    _final_theta(c, runs)
    done(c)

    c = Claim("C5", "paper/nominal, Nicosia", "force estimation and position tracking work",
              note="'work' read as: estimation RMS of f_h and f_e < 0.1 N and position RMS < 5 mm "
                   "(the thresholds of C1 and C8)")
    runs = runs_of("paper/nominal", "nicosia")
    for which in ("f_h", "f_e"):
        s = summarise(runs, f"{which}_estimation_rms.second_half")
        c.check(f"{which} estimation RMS", s.text("N"), "< 0.1 N per axis", _below(s, 0.1))
    pos = summarise(runs, "position_tracking_rms.second_half")
    c.check("position RMS Z_m − Z_s", pos.text("mm", 1e3), "< 5 mm per axis",
            _below(pos, 5e-3))
    if not c.checks[-1]:
        c.note += ("; why: at rest (20) settles with a phantom velocity v̂ = −K1 e that differs "
                   "between the sides, and the slave law (14) then holds "
                   "K_sp (q̂_m − q̂_s) = −K_sd (v̂_m − v̂_s), an offset")
    done(c)

    c = Claim("C6", "paper/params, Nicosia", "θ stays at (1.2, 2.4) and force estimation is "
              "worse than the EAOB's, or the run diverges")
    runs = runs_of("paper/params", "nicosia")
    for side in ("m", "s"):
        th = [get(m, f"final_theta_{side}_hat") for m in runs]
        ok = all(t is not None and np.allclose(t, 1.2 * TRUE_THETA, rtol=1e-12) for t in th)
        c.check(f"θ {'master' if side == 'm' else 'slave'} used", _vec(th[0] if th else None),
                "= (1.2, 2.4) throughout", ok)
    _estimation_better(c, runs_of("paper/params", "eaob"), runs, "paper/params")
    done(c)

    c = Claim("C7", "paper/noise and paper/both", "the EAOB estimates f_h and f_e better than "
              "Nicosia under noise, or Nicosia diverges")
    for pid in ("paper/noise", "paper/both"):
        _estimation_better(c, runs_of(pid, "eaob"), runs_of(pid, "nicosia"), pid)
    done(c)

    c = Claim("C8", "every preset, EAOB", "position tracking at the slave is accurate")
    for pid in ("paper/nominal", "paper/params", "paper/noise", "paper/both"):
        pos = summarise(runs_of(pid, "eaob"), "position_tracking_rms.second_half")
        c.check(f"{pid} position RMS", pos.text("mm", 1e3), "< 5 mm per axis",
                _below(pos, 5e-3))
    done(c)

    return claims


def _vec(v: Any) -> str:
    return "–" if v is None else "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def claims_markdown(claims: list[Claim]) -> str:
    """``claims.md``."""
    lines = ["| claim | case | the paper says | measured | threshold | verdict | note |",
             "|---|---|---|---|---|---|---|"]
    for c in claims:
        verdict = "**pass**" if c.passed else "**FAIL**"
        lines.append(f"| {c.id} | {c.case} | {c.claim} | {'<br>'.join(c.measured)} | "
                     f"{'<br>'.join(c.threshold)} | {verdict} | {c.note} |")
    return "\n".join(lines) + "\n"


__all__ = ["Claim", "claims_markdown", "evaluate"]
