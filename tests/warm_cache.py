"""Compile teleobs's kernels into numba's on-disk cache before the test workers start
(not collected: no ``test_`` prefix; `conftest.py` runs it, one process a group, side by side).

On a fresh clone every kernel compiles once, about 3.5 minutes of one core in all, half of it
the compiled loop. Without this, the first test of each worker that needs a kernel compiles
it, and the two workers compile the same kernels at the same time. The groups are of about
the same cost (measured: 96 s and 105 s side by side), so that both cores finish together.

    python tests/warm_cache.py loop       # the compiled loop (`simulation.compiled.run`)
    python tests/warm_cache.py steps      # the readable engine's kernels, every observer
"""

from __future__ import annotations

import sys
import time


def loop() -> None:
    """`compiled.run`: the whole closed-loop sample compiled as one function."""
    from teleobs import load_scenario, simulate

    simulate(load_scenario("paper/nominal", {"duration": 0.002}), engine="fast")


def steps() -> None:
    """The kernels the readable engine calls from Python: each observer's step (the EAOB in
    both covariance forms), the plant, both master laws, Theorem 1's excitation."""
    from teleobs import load_scenario, simulate

    # the standard EAOB last: its step calls the force chain's, which the loop's group
    # compiles too (the same signature: it is then loaded, not compiled twice)
    cases = [{"eaob.form": "sqrt"}, {"observer": "eaob-ukf"},
             {"observer": "nicosia", "controller.master.law": "task"},
             *({"observer": name} for name in ("eso", "sta", "momentum", "eaob"))]
    for case in cases:
        simulate(load_scenario("paper/both", {"duration": 0.003, **case}), engine="reference")


GROUPS = {"loop": loop, "steps": steps}


if __name__ == "__main__":
    start = time.perf_counter()
    GROUPS[sys.argv[1]]()
    print(f"{sys.argv[1]}: {time.perf_counter() - start:.1f} s", file=sys.stderr)
