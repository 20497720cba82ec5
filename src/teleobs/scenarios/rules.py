"""Rules on values, after the fields' own checks (`scenarios.io`): keys that change nothing for
the method, kind, law or source chosen, joint values no arm has, windows that fit the run,
and the work a run may take. Each failure is a `ScenarioError` of one line naming the key."""

from __future__ import annotations

from typing import Any

from ..channel.profiles import PROFILES
from . import io
from .config import LimitsConfig, Scenario

#: the largest joint angle teleobs reads, rad (about 160 turns); a larger one is no arm's,
#: and its sine has lost digits for nothing (at 1e300 the excitation overflows)
MAX_ANGLE = 1e3

#: keys that one kind, law or source reads: (key, the key that chooses, the choice)
ONLY_FOR = (*((f"operator.{k}", "operator.kind", "impedance")
              for k in ("stiffness", "damping", "mass", "path")),
            *((f"controller.master.{k}", "controller.master.law", "task")
              for k in ("K_tc", "K_tic", "dls_damping", "task_speed")),
            ("momentum.velocity_cutoff", "momentum.velocity_source", "difference"))


def unused_keys_check(sc: Scenario) -> None:
    """Refuse a key set where it changes nothing, as ``channel.drift_correction`` without
    waves. Observer sections are not judged: a sweep or `teleobs compare` runs one scenario
    with several observers."""
    ch = sc.channel
    _unused(sc, "channel.burst_length", ch.loss_model != "gilbert-elliott",
            f"channel.loss_model = 'gilbert-elliott' (it is {ch.loss_model!r})")
    _unused(sc, "channel.jitter_model", ch.jitter == 0.0, "channel.jitter > 0 (it is 0)")
    _unused(sc, "channel.wave_impedance", ch.method != "wave",
            f"channel.method = 'wave' (it is {ch.method!r})")
    _unused(sc, "channel.max_damping", ch.method != "tdpa",
            f"channel.method = 'tdpa' (it is {ch.method!r})")
    for key, chooser, choice in ONLY_FOR:
        actual = _get(sc, chooser)
        _unused(sc, key, actual != choice, f"{chooser} = {choice!r} (it is {actual!r})")


def _get(obj: Any, key: str) -> Any:
    for part in key.split("."):
        obj = getattr(obj, part)
    return obj


def _plain(value: Any) -> Any:
    """Tuples as lists, for a message."""
    return [_plain(v) for v in value] if isinstance(value, tuple) else value


def _unused(sc: Scenario, key: str, unused: bool, needs: str) -> None:
    """Refuse ``key`` where it is ``unused`` unless at its default (or its channel profile's
    value): every key is in a run's scenario.toml, so a default must pass anywhere."""
    if not unused:
        return
    section, name = key.rsplit(".", 1)
    value = _get(sc, key)
    allowed = [getattr(type(_get(sc, section))(), name)]
    if section == "channel":
        allowed.append(PROFILES[sc.channel.profile][1].get(name))
    if value not in allowed:
        raise io.ScenarioError(f"{key} = {io._show(_plain(value))}: only for {needs}")


def joint_check(sc: Scenario) -> None:
    """Joint values an arm can have: angles within `MAX_ANGLE`, a start below the speed that
    stops a run."""
    q_ref = sc.controller.master.q_ref
    for key, values in (("robot.q0", sc.robot.q0), ("controller.master.q_ref",
                                                    () if isinstance(q_ref, str) else q_ref)):
        if any(abs(v) > MAX_ANGLE for v in values):
            raise io.ScenarioError(f"{key} = {io._show(list(values))}: beyond "
                                   f"±{MAX_ANGLE:g} rad (about 160 turns)")
    limit = sc.limits.max_speed
    if any(abs(v) > limit for v in sc.robot.v0):
        raise io.ScenarioError(f"robot.v0 = {io._show(list(sc.robot.v0))}: faster than "
                               f"limits.max_speed = {limit:g} rad/s (the run would stop at t "
                               "= 0)")


def windows_check(sc: Scenario) -> None:
    """A window of ``limits`` asked for holds at least one sample and fits in the run (the
    default judges the whole of a shorter run)."""
    for name in ("settle_window", "excitation_window"):
        window = getattr(sc.limits, name)
        if window == getattr(LimitsConfig(), name):
            continue
        if window < sc.dt:
            raise io.ScenarioError(f"limits.{name} = {window:g}: shorter than one sample "
                                   f"period (dt = {sc.dt:g} s)")
        if window > sc.duration:
            raise io.ScenarioError(f"limits.{name} = {window:g}: longer than the run "
                                   f"(duration = {sc.duration:g} s)")


def observer_substeps(sc: Scenario) -> tuple[str, int]:
    """The key and value of the substeps of the integrator the observer runs (0: none)."""
    section = {"eaob-ukf": "eaob", "momentum": sc.momentum.velocity_source}.get(sc.observer,
                                                                                 sc.observer)
    if section == "difference":
        return "", 0
    return f"{section}.substeps", int(getattr(sc, section).substeps)


def work_check(sc: Scenario, samples: float) -> None:
    """Refuse a run of more than ``limits.max_steps`` integration steps, samples × (the
    plant's substeps + the observer's), naming the larger substeps."""
    key, sub = observer_substeps(sc)
    steps = samples * (sc.plant.substeps + sub)
    limit = sc.limits.max_steps
    if steps > limit:
        name, value = ((key, sub) if sub > sc.plant.substeps else
                       ("plant.substeps", sc.plant.substeps))
        terms = f"plant.substeps + {key}" if key else "plant.substeps"
        raise io.ScenarioError(f"{name} = {value}: {steps:.3g} integration steps "
                               f"({samples:.3g} samples × ({terms})), more than "
                               f"limits.max_steps = {limit}")


__all__ = ["MAX_ANGLE", "ONLY_FOR", "joint_check", "observer_substeps", "unused_keys_check",
           "windows_check", "work_check"]
