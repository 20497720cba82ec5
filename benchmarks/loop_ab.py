"""``python benchmarks/loop_ab.py OTHER_SRC [--rounds N] [--json FILE]``: the compiled loop and
the readable EAOB steps of this checkout against another (``OTHER_SRC``: the ``src`` folder of
a checkout of the previous main, say), timed side by side in one run.

Each round starts one process for the other checkout, then one for this, pinned to one core
(the last; `os.sched_setaffinity`), so that a slow minute of a shared machine falls on both.
A process measures µs a sample of `simulation.compiled.run` on 1 s runs of several cases (the
best of repeated calls) and µs a call of the readable EAOB steps (`bench._eaob_call`). Printed:
a Markdown table of the best of the rounds for each, and the median (range) of the per-round
ratios this / other. A first round, not counted, loads both checkouts' numba caches (or
compiles them: minutes).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1] / "src"

#: name -> (preset, overrides, seconds simulated, repeats)
CASES = {
    "loop, EAOB, `paper/both`": ("paper/both", {}, 1.0, 12),
    "loop, EAOB, `paper/nominal`": ("paper/nominal", {}, 1.0, 12),
    "loop, EAOB of order 2": ("paper/both", {"eaob.order": 2}, 1.0, 12),
    "loop, task law": ("paper/both", {"controller.master.law": "task"}, 1.0, 12),
    "loop, Nicosia": ("paper/nominal", {"observer": "nicosia"}, 1.0, 12),
    "loop, ESO (diverges at 62 ms)": ("paper/nominal", {"observer": "eso"}, 1.0, 300),
    "loop, super-twisting (diverges at 118 ms)": ("paper/nominal", {"observer": "sta"}, 1.0,
                                                  300),
    "loop, momentum (diverges at 16 ms)": ("paper/nominal", {"observer": "momentum"}, 1.0,
                                           1000),
}


def one_round() -> dict[str, float]:
    """The figures of the teleobs on ``sys.path`` (run in a child process)."""
    import time

    import numpy as np

    from teleobs import bench, load_scenario, simulate
    from teleobs.simulation import compiled, engines

    simulate(load_scenario("paper/nominal", {"duration": 0.002}), engine="fast")
    engine = engines.CompiledEngine()
    out = {}
    for name, (preset, changes, duration, repeats) in CASES.items():
        scenario = load_scenario(preset, {"duration": duration, **changes})
        params, draws, net, _, layout = engine.params(scenario)
        steps = engines.n_steps(scenario)
        rec = np.empty((steps, layout.width))
        ctrl, cov = np.zeros(2, dtype=np.int64), np.empty((2, 2))
        best = float("inf")
        for _ in range(repeats):
            start = time.perf_counter()
            last = compiled.run(rec, ctrl, steps, params, draws, net, cov)[0]
            best = min(best, (time.perf_counter() - start) / (last + 1))
        out[name] = best * 1e6
    scenario = load_scenario("paper/both")
    for name, sqrt in (("readable EAOB step", False), ("readable square-root step", True)):
        call = bench._eaob_call(scenario, sqrt=sqrt)
        out[name] = min(bench._median_us(call, 5000, 5) for _ in range(3))
    return out


def _child(src: Path) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(src), "PYTHONWARNINGS": "ignore"}
    core = max(os.sched_getaffinity(0))
    res = subprocess.run([sys.executable, __file__, "--child"], env=env, capture_output=True,
                         text=True, preexec_fn=lambda: os.sched_setaffinity(0, {core}))
    if res.returncode != 0:
        sys.exit(f"loop_ab: the round for {src} failed: {res.stderr.strip().splitlines()[-1:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("other", nargs="?", type=Path, help="the other checkout's src folder")
    ap.add_argument("--rounds", type=int, default=12)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(one_round()))
        return 0
    if args.other is None or not (args.other / "teleobs").is_dir():
        ap.error(f"OTHER_SRC: no teleobs package under {args.other}")
    if args.rounds < 1:
        ap.error(f"--rounds: {args.rounds} is not a positive count")
    rows: dict[str, list[dict[str, float]]] = {"other": [], "this": []}
    _child(args.other), _child(HERE)  # a round that loads (or compiles) the caches: dropped
    for i in range(args.rounds):
        rows["other"].append(_child(args.other))
        rows["this"].append(_child(HERE))
        print(f"round {i + 1} of {args.rounds}", file=sys.stderr)
    print(f"{args.rounds} interleaved rounds on one core; the best of the rounds (µs), and the "
          "median (range) of the per-round ratios this / other\n")
    print("| case | other | this | ratio |\n|---|---|---|---|")
    table = {}
    for name in rows["other"][0]:
        a = [r[name] for r in rows["other"]]
        b = [r[name] for r in rows["this"]]
        ratios = [y / x for x, y in zip(a, b, strict=True)]
        table[name] = {"other_us": min(a), "this_us": min(b),
                       "ratio": statistics.median(ratios), "ratio_range": [min(ratios),
                                                                           max(ratios)]}
        print(f"| {name} | {min(a):.2f} | {min(b):.2f} | {statistics.median(ratios):.3f} "
              f"({min(ratios):.2f}–{max(ratios):.2f}) |")
    if args.json:
        args.json.write_text(json.dumps({"rounds": rows, "table": table}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
