"""Write the shipped presets ``delay/<profile>-<method>`` (run once after changing the base
below; each file is complete, so that a user can copy and edit one):

    python tests/data/make_delay_presets.py

A wall contact by a person: the operator's hand (an impedance, 200 N/m, 20 N·s/m) moves the
master's end effector 22.4 cm along +x, 10 cm past a 200 N/m wall the slave meets at x = 0.95 m,
and holds; with an ideal channel the arms settle pressing the wall with 10 N. The master's
force gains are 250 and 70 times lower than the paper's (K_mc = 0.002, K_mic = 0.02: a hand
of 200 N/m closes the paper's 0.5 rad/(N·m) into a loop gain near 100; with K_mc = 0 the ideal
run keeps a 0.75 Hz oscillation of 7 mm, with K_mc = 0.001, K_mic = 0.01 the loop stays stable
up to 50 ms and the delay's problem only shows at 250 ms; tried) and the EAOB's θ is frozen
(Q_θ = P0_θ = 1e-8): in hard contact a free θ̂ soaks up the force and leaves the physical
range within 3 s (tried).
"""

from __future__ import annotations

from pathlib import Path

from teleobs.scenarios import dump_scenario, load_scenario

ROOT = Path(__file__).parents[2] / "src" / "teleobs" / "scenarios" / "presets" / "delay"
Q = [1e-10] * 4 + [0.3, 0.3, 1e-8, 1e-8]
P0 = [1e-4] * 4 + [1.0, 1.0, 1e-8, 1e-8]
BASE = {
    "duration": 12.0, "robot.q0": [0.3, 1.4], "controller.master.q_ref": [0.3, 1.4],
    "controller.master.K_mc": [0.002, 0.002], "controller.master.K_mic": [0.02, 0.02],
    "environment.kind": "wall", "environment.stiffness": 200.0,
    "environment.rest": [0.95, 0.0], "environment.normal": [1.0, 0.0],
    "operator.kind": "impedance", "operator.stiffness": 200.0, "operator.damping": 20.0,
    "operator.path": [[1.0, 0.826, 1.287], [3.0, 1.05, 1.287]],
    "eaob.master.Q": Q, "eaob.slave.Q": Q, "eaob.master.P0": P0, "eaob.slave.P0": P0,
}
#: wave impedance (N·m·s/rad): the master's force law turns the wave's b·v̂_m into a velocity
#: feedback of gain K_mic-integrated b; above ~0.2 the loop rings (tried 0.02-0.4)
WAVE_B = [0.05, 0.05]
CASES = [("intercontinental", "none"), ("intercontinental", "wave"),
         ("intercontinental", "tdpa"), ("geo", "none"), ("geo", "wave"), ("geo", "tdpa"),
         ("rs2009-max", "tdpa")]
WHAT = {"none": "the paper's signals as they are (no passivity layer)",
        "wave": "wave variables, b = 0.05 N·m·s/rad per joint, zero-fill",
        "tdpa": "the time-domain passivity approach (no damper limit)"}


def main() -> None:
    ROOT.mkdir(exist_ok=True)
    for profile, method in CASES:
        pid = f"delay/{profile}-{method}"
        over = {**BASE, "name": pid, "channel.profile": profile, "channel.method": method,
                "description": f"Wall contact by an impedance hand over {profile}, "
                               f"method {method}"}
        if method == "wave":
            over["channel.wave_impedance"] = WAVE_B
        sc = load_scenario("paper/nominal", over)
        head = (f"# teleobs preset {pid}: a wall contact over the {profile} channel profile, "
                f"coupling: {WHAT[method]}.\n"
                "# The operator is a hand (operator.kind = \"impedance\"), not a force source: "
                "it moves the master\n# 22.4 cm along +x, 10 cm past the wall the slave meets at "
                "x = 0.95 m, then holds.\n# Made by tests/data/make_delay_presets.py (README, "
                "Delay). Units: SI; `teleobs keys` lists every key.\n\n")
        (ROOT / f"{profile}-{method}.toml").write_text(head + dump_scenario(sc))
        print(pid)


if __name__ == "__main__":
    main()
