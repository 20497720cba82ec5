"""Write the golden outputs of ``tests/simulation/test_golden.py`` (run once, from the commit
before the one-source redesign, 7581889): every paper preset with both observers and the two
URDF presets, 10 s, the reference engine, every 25th sample of every signal.

    PYTHONPATH=<checkout of 7581889>/src python tests/data/make_golden.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from teleobs.scenarios import load_scenario
from teleobs.simulation import simulate
from teleobs.simulation.trajectory import SIGNALS

EVERY = 25
CASES = [(p, o) for p in ("paper/nominal", "paper/params", "paper/noise", "paper/both")
         for o in ("eaob", "nicosia")] + [("panda/payload", "eaob"), ("panda/payload", "nicosia"),
                                          ("ur5/contact", "eaob"), ("ur5/contact", "nicosia")]


def main() -> None:
    out = Path(__file__).parent / "golden"
    out.mkdir(exist_ok=True)
    for preset, observer in CASES:
        sc = load_scenario(preset, {"observer": observer})
        traj = simulate(sc, engine="reference")
        arrays = {name: getattr(traj, name)[::EVERY] for name in SIGNALS}
        meta = {"preset": preset, "observer": observer, "status": traj.status,
                "reason": traj.reason, "t_diverged": traj.t_diverged, "every": EVERY,
                "n_steps": traj.n_steps, "covariance": traj.covariance}
        name = f"{preset.replace('/', '_')}_{observer}.npz"
        np.savez_compressed(out / name, **arrays, meta=np.array(json.dumps(meta)))
        print(name, traj.status, traj.n_steps, file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
