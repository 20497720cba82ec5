"""``python benchmarks/cluster.py [--seeds N] [--json FILE]``: a sweep's throughput on a Dask
LocalCluster against the process pool, in the same run (needs ``pip install -e ".[cluster]"``).

The same sweep (``paper/both``, N seeds, 200 by default) runs four times: the pool with 1 and 2
workers, a LocalCluster with 1 and 2 workers, in alternation. Each is timed twice: the runs
alone (from the first task submitted to the last result: `sweep`'s ``seconds``), and the whole
call (for the cluster also starting it and warming its workers). The tables of the four are
compared, byte for byte. Printed: runs per second, the cluster-to-pool ratios at equal
workers, and the scaling from 1 to 2 workers of each.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from teleobs.batch import sweep

TABLES = ("runs.csv", "summary.csv", "summary.md")


def measure(seeds: int, workers: int, cluster: str | None, where: Path) -> dict[str, float]:
    out = where / f"{cluster or 'pool'}-{workers}"
    start = time.perf_counter()
    result = sweep("paper/both", seeds, out, jobs=workers, quiet=True, cluster=cluster)
    whole = time.perf_counter() - start
    return {"runs": result["runs"], "runs_s": result["seconds"], "whole_s": whole,
            "runs_per_s": result["runs"] / result["seconds"],
            "runs_per_s_whole": result["runs"] / whole,
            "tables": "".join((out / t).read_text() for t in TABLES)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=200)
    p.add_argument("--json", type=str, default=None)
    args = p.parse_args(argv)
    figures: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            for cluster in (None, "local"):
                name = f"{'dask' if cluster else 'pool'}_{workers}"
                figures[name] = measure(args.seeds, workers, cluster, Path(tmp))
    same = len({f.pop("tables") for f in figures.values()}) == 1
    print(f"{args.seeds} seeds of paper/both (10 s runs); runs per second, the runs alone "
          "(and the whole call):")
    for name, f in figures.items():
        print(f"  {name:7s} {f['runs_per_s']:6.1f}  ({f['runs_per_s_whole']:6.1f})")
    ratios = {
        "dask_vs_pool_1": figures["dask_1"]["runs_per_s"] / figures["pool_1"]["runs_per_s"],
        "dask_vs_pool_2": figures["dask_2"]["runs_per_s"] / figures["pool_2"]["runs_per_s"],
        "dask_vs_pool_2_whole": (figures["dask_2"]["runs_per_s_whole"]
                                 / figures["pool_2"]["runs_per_s_whole"]),
        "pool_scaling": figures["pool_2"]["runs_per_s"] / figures["pool_1"]["runs_per_s"],
        "dask_scaling": figures["dask_2"]["runs_per_s"] / figures["dask_1"]["runs_per_s"],
    }
    for name, r in ratios.items():
        print(f"  {name:21s} {r:.2f}")
    print(f"  tables identical: {same}")
    if args.json:
        Path(args.json).write_text(json.dumps({"seeds": args.seeds, "figures": figures,
                                               "ratios": ratios, "tables_identical": same},
                                              indent=2) + "\n")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
