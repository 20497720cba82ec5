"""Scenario files: TOML in, validated `Scenario` out, and back.

Everything a user types (a TOML file, a ``--set key=value``) is checked here once, against the
field metadata of `scenarios.config`; nothing downstream re-validates. Each failure raises
`ScenarioError` with one line naming the key and the value.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
import os
import re
import sys
import tomllib
import unicodedata
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .._files import human_bytes as _bytes
from .._files import read_bounded
from .._types import as_matrix
from ..channel.profiles import PROFILES
from ..observers.force_chain import ORDERS
from ..record import Layout
from . import rules
from .config import RobotConfig, Scenario, dimensions

#: a scenario file is read up to this size (the presets are about 4 KiB)
MAX_SCENARIO_BYTES = 1 << 20
#: containers (tables, lists) nested in a scenario document; the deepest valid value, a full
#: covariance matrix under ``eaob.master``, is 4 deep
MAX_NESTING = 8
#: dots in one dotted TOML key, looked for before tomllib parses (which takes time quadratic in
#: them: 12 s for 30,000); no scenario key has more than 2
MAX_KEY_DOTS = 64
_SEGMENT = r"""(?:[A-Za-z0-9_-]++|"[^"\n]*+"|'[^'\n]*+')"""
#: a dotted key (bare or quoted parts), matched in linear time: possessive, and starting only
#: at the start of a bare word
_DOTTED_KEY = re.compile(rf"(?<![A-Za-z0-9_-]){_SEGMENT}(?:[ \t]*+\.[ \t]*+{_SEGMENT})++")


class ScenarioError(ValueError):
    """A scenario value or file that cannot be used; the message is one line."""


# -- presets -------------------------------------------------------------------------------


def _preset_root() -> Path:
    return Path(str(resources.files("teleobs.scenarios") / "presets"))


def preset_ids() -> list[str]:
    """Ids of the shipped presets, e.g. ``paper/nominal``, sorted."""
    root = _preset_root()
    return sorted(p.relative_to(root).with_suffix("").as_posix() for p in root.rglob("*.toml"))


def preset_path(preset_id: str) -> Path:
    """The TOML file of a preset (copy it to make your own)."""
    if preset_id not in preset_ids():
        raise ScenarioError(f"unknown preset {preset_id!r}{_suggest(preset_id, preset_ids())}; "
                            "`teleobs list` shows the presets")
    return _preset_root() / f"{preset_id}.toml"


# -- loading -------------------------------------------------------------------------------


def load_scenario(ref: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """A preset id or a path to a TOML file, with optional ``{"dotted.key": value}`` overrides."""
    path = _scenario_path(ref)
    try:
        raw = read_bounded(path, MAX_SCENARIO_BYTES)
    except OSError as exc:
        raise ScenarioError(f"{_show_path(path)}: cannot be read: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise ScenarioError(f"{_show_path(path)}: {exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{_show_path(path)}: cannot be read: not UTF-8 (byte "
                            f"0x{raw[exc.start]:02x} at offset {exc.start})") from None
    dots = _key_dots(text)
    if dots > MAX_KEY_DOTS:
        raise ScenarioError(f"{_show_path(path)}: a dotted key with {dots} dots, more than the "
                            f"{MAX_KEY_DOTS} teleobs reads (no scenario key has more than 2)")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{_show_path(path)}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{_show_path(path)}: nested too deeply (a scenario value is at "
                            f"most {MAX_NESTING} levels deep)") from None
    except ValueError as exc:  # an integer beyond Python's int-string limit
        raise ScenarioError(f"{_show_path(path)}: {_toml_value_error(exc)}") from None
    if isinstance(data, dict):
        # the file's own keys first, so that the message can name the file (this recurses only
        # into known sections, so the nesting of unknown values does not matter)
        try:
            _reject_unknown(data, Scenario, "")
        except ScenarioError as exc:
            raise ScenarioError(f"{_show_path(path)}: {exc}") from None
    return scenario_from_dict(data, overrides)


def _key_dots(text: str) -> int:
    """The dots of the first dotted key in ``text`` with more than `MAX_KEY_DOTS` of them, or 0
    (a quoted string that looks like one counts too: harmless, no scenario value is one)."""
    for match in _DOTTED_KEY.finditer(text):
        dots = match.group().count(".")
        if dots > MAX_KEY_DOTS:
            return dots
    return 0


def _scenario_path(ref: str | Path) -> Path:
    """The file a scenario reference names: a ``.toml`` path, any other existing non-directory
    path, or a preset id."""
    path = Path(ref)
    try:
        exists, is_dir = path.exists(), path.is_dir()
    except (OSError, ValueError):  # e.g. a NUL byte or a too-long name
        exists = is_dir = False
    if str(ref).endswith(".toml") or (exists and not is_dir):
        if not exists:
            raise ScenarioError(f"scenario file {str(ref)!r} does not exist")
        return path
    return preset_path(str(ref))


def _toml_value_error(exc: ValueError) -> str:
    """Python's words for an integer beyond its int-string limit, without the advice to raise
    the limit."""
    text = str(exc).split(";")[0]
    if "integer string conversion" in text:
        return (f"an integer has more than {sys.get_int_max_str_digits()} digits "
                "(no scenario value is that large)")
    return text


def scenario_from_dict(data: dict[str, Any], overrides: dict[str, Any] | None = None) -> Scenario:
    """Validate a nested dict (as read from TOML) over the defaults and build a `Scenario`.

    Nothing here recurses into user data before its nesting is known to be bounded, and a
    dotted override key is checked against the known keys before any table is made for it.
    """
    overrides = overrides or {}
    for key, value in overrides.items():
        _check_key(key, value)
        _check_nesting(value, key, key.count("."))
    if not isinstance(data, dict):
        raise ScenarioError(f"scenario = {_show(data)}: expected a table of keys")
    _reject_unknown(data, Scenario, "")
    _check_nesting(data, "", 0)
    data = _deep_copy(data)
    for key, value in overrides.items():
        _set_dotted(data, key, value)
    _reject_unknown(data, Scenario, "")
    _absolute_urdf(data)
    _apply_profile(data)
    robot_data = data.get("robot", {})
    sc = _build(Scenario, data, "", _robot_dimensions(robot_data if isinstance(robot_data, dict)
                                                      else {}))
    _cross_check(sc)
    check_resources(sc)
    return sc


def _urdf_identity(robot: dict[str, Any], urdf: str, sha: str) -> None:
    """``robot.urdf_sha256``: the SHA-256 of the URDF as read now, checked against the value
    given (a file edited since its scenario.toml was written is refused) or recorded, so that
    the scenario a run writes names the content it ran, not only the path."""
    from ..model.robots import MAX_URDF_BYTES

    if sha and not re.fullmatch(r"[0-9a-f]{64}", sha):
        raise ScenarioError(f"robot.urdf_sha256 = {_show(sha)}: not a SHA-256 (64 lower-case "
                            "hexadecimal digits)")
    try:
        now = hashlib.sha256(read_bounded(urdf, MAX_URDF_BYTES)).hexdigest()
    except (OSError, ValueError) as exc:
        raise ScenarioError(f"robot.urdf = {_show(urdf)}: cannot be read: {exc}") from None
    if sha and sha != now:
        raise ScenarioError(f"robot.urdf_sha256 = {_show(sha)}: robot.urdf = {_show(urdf)} now "
                            f"has SHA-256 {now!r}; the file changed since the scenario was "
                            "written (remove the key to run the file as it is)")
    robot["urdf_sha256"] = now


def _absolute_urdf(data: dict[str, Any]) -> None:
    """A relative ``robot.urdf`` is read from the working directory: held absolute, so that
    the scenario.toml a run writes re-runs from anywhere (a bad value is left to the checks)."""
    robot = data.get("robot")
    if not (isinstance(robot, dict) and robot.get("kind") == "urdf"):
        return
    path = robot.get("urdf")
    if isinstance(path, str) and path and bad_character(path) is None:
        robot["urdf"] = os.path.abspath(path)


def _apply_profile(data: dict[str, Any]) -> None:
    """Fill the channel keys not given from ``channel.profile`` (an unknown profile is left for
    the validation to name)."""
    channel = data.get("channel")
    if not isinstance(channel, dict):
        return
    profile = PROFILES.get(channel.get("profile", "ideal")) if isinstance(
        channel.get("profile", "ideal"), str) else None
    if profile is not None:
        for key, value in profile[1].items():
            channel.setdefault(key, value)
    # waves zero-fill by default: holding a wave is not passive (README, Delay)
    if channel.get("method") == "wave":
        channel.setdefault("missing", "zero")


def profile_values(profile: str) -> dict[str, Any]:
    """Every channel key's value under ``profile`` (its own, else the default), canonical."""
    sc = scenario_from_dict({"channel": {"profile": profile}})
    return scenario_to_dict(sc)["channel"]


def _robot_dimensions(robot: dict[str, Any]) -> dict[str, int]:
    """The length symbols for the robot a scenario names (a URDF robot is loaded here, once, so
    that every vector is checked against its real size)."""
    fields = {f.name: f for f in dataclasses.fields(RobotConfig)}
    defaults = RobotConfig()

    def get(name: str) -> Any:
        if name not in robot:
            return getattr(defaults, name)
        return check_value(f"robot.{name}", robot[name], fields[name].metadata, {}, None)

    sha = get("urdf_sha256")
    if sha and not (get("kind") == "urdf" and get("urdf")):
        raise ScenarioError(f"robot.urdf_sha256 = {_show(sha)}: only with robot.urdf (the "
                            "SHA-256 of that file's content)")
    if get("kind") == "planar2r":
        return {**dimensions(2, 2, 2, 2), "theta>0": 1}
    name, urdf, frame, axes = get("name"), get("urdf"), get("tool_frame"), get("task_axes")
    if bool(name) == bool(urdf):
        raise ScenarioError(f"robot.kind = 'urdf': give exactly one of robot.name (panda, ur5) "
                            f"and robot.urdf (a file), got name = {name!r}, urdf = {urdf!r}")
    from ..model.robots import RobotError, urdf_arm  # Pinocchio only for URDF robots

    try:
        model, _ = urdf_arm(name, urdf, frame)
    except RobotError as exc:
        value = {"robot.tool_frame": frame, "robot.name": name}.get(exc.key, urdf)
        raise ScenarioError(f"{exc.key} = {_show(value)}: {_first_line(exc)}") from None
    except OSError as exc:
        raise ScenarioError(f"robot.urdf = {_show(urdf)}: cannot be read: "
                            f"{exc.strerror or exc}") from None
    except Exception as exc:  # noqa: BLE001 - Pinocchio's own errors, whatever their type
        raise ScenarioError(f"{'robot.urdf' if urdf else 'robot.name'} = {_show(urdf or name)}: "
                            f"{_first_line(exc)}") from None
    if urdf:
        _urdf_identity(robot, urdf, sha)
    return dimensions(model.nv, len(axes), 1, 3)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _cross_check(sc: Scenario) -> None:
    """Rules between keys (each message names the first key involved, then the other)."""
    if sc.duration < sc.dt:
        raise ScenarioError(f"duration = {sc.duration:g}: shorter than one sample period "
                            f"(dt = {sc.dt:g} s)")
    rules.windows_check(sc)
    rules.joint_check(sc)
    _robot_cross_check(sc)
    _environment_cross_check(sc)
    if sc.eaob.order not in ORDERS:
        raise ScenarioError(f"eaob.order = {sc.eaob.order}: must be 1, 2 or 3")
    if sc.eaob.order > 1:
        _chain_check(sc)
    if sc.eaob.form == "sqrt":
        _definite_prior(sc, "eaob.form = 'sqrt' needs it positive definite")
    if sc.eaob.theta_min or sc.eaob.theta_max:
        _theta_box_check(sc)
    if sc.observer == "eaob-ukf":
        _ukf_check(sc)
        _definite_prior(sc, "observer 'eaob-ukf' needs it positive definite (its sigma points)")
    if sc.eso.order not in (1, 2):
        raise ScenarioError(f"eso.order = {sc.eso.order}: must be 1 or 2")
    if sc.momentum.order not in (1, 2):
        raise ScenarioError(f"momentum.order = {sc.momentum.order}: must be 1 or 2")
    _channel_cross_check(sc)
    rules.unused_keys_check(sc)
    if sc.sensor.outlier_probability > 0 and sc.sensor.noise_variance == 0:
        raise ScenarioError(f"sensor.outlier_probability = {sc.sensor.outlier_probability:g}: "
                            "outliers are measured in noise standard deviations; set "
                            "sensor.noise_variance > 0")


def _theta_box_check(sc: Scenario) -> None:
    """Bounds the initial θ̂ meets, on an observer that keeps them."""
    theta0 = [sc.model.theta_scale * t for t in sc.robot.theta]
    lo, hi = list(sc.eaob.theta_min), list(sc.eaob.theta_max)
    key, value = ("eaob.theta_min", lo) if lo else ("eaob.theta_max", hi)
    if lo and any(a > b for a, b in zip(lo, theta0, strict=True)):
        raise ScenarioError(f"eaob.theta_min = {_show(lo)}: above the initial θ̂ "
                            f"{_show(theta0)} (model.theta_scale × robot.theta)")
    if hi and any(a < b for a, b in zip(hi, theta0, strict=True)):
        raise ScenarioError(f"eaob.theta_max = {_show(hi)}: below the initial θ̂ "
                            f"{_show(theta0)} (model.theta_scale × robot.theta)")
    if sc.observer == "eaob-ukf":
        raise ScenarioError(f"{key} = {_show(value)}: observer 'eaob-ukf' keeps no bounds (it "
                            "estimates log θ where θ̂(0) > 0); use observer 'eaob'")


def _chain_check(sc: Scenario) -> None:
    """A force chain's derivatives have no correlation with the other states: neither may its
    force (`observers.force_chain.expand`)."""
    for side in ("master", "slave"):
        cfg = getattr(sc.eaob, side)
        n, m = as_matrix(cfg.R).shape[0], len(cfg.f0)
        f = slice(2 * n, 2 * n + m)
        for name in ("Q", "P0"):
            M = as_matrix(getattr(cfg, name))
            rows = M[f].copy()
            rows[:, f] = 0.0
            if np.any(rows != 0.0):
                raise ScenarioError(f"eaob.{side}.{name} = {_show(getattr(cfg, name))}: with "
                                    f"eaob.order = {sc.eaob.order} its force rows must be "
                                    "uncorrelated with the other states")


def _ukf_check(sc: Scenario) -> None:
    """What the unscented EAOB has of the EAOB's variants, and a sigma-point set that exists."""
    from ..observers.ukf import DISCRETISATIONS as UKF_DISCRETISATIONS

    e = sc.eaob
    if e.discretisation not in UKF_DISCRETISATIONS:
        raise ScenarioError(f"eaob.discretisation = {e.discretisation!r}: observer 'eaob-ukf' "
                            f"runs {' or '.join(UKF_DISCRETISATIONS)}")
    if e.order != 1:
        raise ScenarioError(f"eaob.order = {e.order}: observer 'eaob-ukf' runs order 1 only")
    if e.form != "standard":
        raise ScenarioError(f"eaob.form = {e.form!r}: for observer 'eaob' (the unscented one "
                            "carries its covariance as it is)")
    nx = 2 * len(as_matrix(e.master.R)) + len(e.master.f0) + len(sc.robot.theta)
    if not sc.ukf.alpha ** 2 * (nx + sc.ukf.kappa) > 0.0:
        raise ScenarioError(f"ukf.kappa = {sc.ukf.kappa:g}: α²(nx + κ) must be > 0 "
                            f"(nx = {nx} states)")


def _definite_prior(sc: Scenario, why: str) -> None:
    """The square-root EAOB carries P0's Cholesky factor, the unscented one its sigma points:
    P0 must be positive definite."""
    for side in ("master", "slave"):
        P0 = getattr(sc.eaob, side).P0
        try:
            np.linalg.cholesky(as_matrix(P0))
        except np.linalg.LinAlgError:
            raise ScenarioError(f"eaob.{side}.P0 = {_show(P0)}: {why}") from None


def _channel_cross_check(sc: Scenario) -> None:
    """A burst is at least one packet, the Gilbert–Elliott chain must exist, and the wave
    integrals belong to the wave method, corrected over at least a sample."""
    ch = sc.channel
    if ch.drift_correction > 0.0 and ch.method != "wave":
        raise ScenarioError(f"channel.drift_correction = {ch.drift_correction:g}: only for "
                            f"channel.method = 'wave' (it is {ch.method!r})")
    if 0.0 < ch.drift_correction < sc.dt:
        raise ScenarioError(f"channel.drift_correction = {ch.drift_correction:g}: shorter than "
                            f"one sample period (dt = {sc.dt:g} s); 0 turns it off")
    law = sc.controller.master.law
    if law == "task" and ch.method != "none":
        raise ScenarioError(f"controller.master.law = {law!r}: needs the slave's f̂_e, "
                            f"channel.method = 'none' (it is {ch.method!r})")
    if ch.burst_length < 1.0:
        raise ScenarioError(f"channel.burst_length = {ch.burst_length:g}: must be >= 1 packet")
    if ch.loss_model == "gilbert-elliott" and ch.loss > ch.burst_length / (ch.burst_length + 1):
        raise ScenarioError(f"channel.loss = {ch.loss:g}: more than bursts of "
                            f"{ch.burst_length:g} packets allow (at most "
                            f"{ch.burst_length / (ch.burst_length + 1):.4g}; "
                            "channel.burst_length)")


def _only_for(key: str, value: Any, kind: str) -> ScenarioError:
    return ScenarioError(f"{key} = {_show(value)}: only for robot.kind = {kind!r}")


def _robot_cross_check(sc: Scenario) -> None:
    """Keys of one robot kind given for the other."""
    r, default = sc.robot, RobotConfig()
    if r.kind == "urdf":
        if r.link_lengths != default.link_lengths:
            raise _only_for("robot.link_lengths", list(r.link_lengths), "planar2r")
        if sc.model.backend != "closed-form":
            raise ScenarioError(f"model.backend = {sc.model.backend!r}: only for robot.kind = "
                                "'planar2r' (URDF robots always use Pinocchio)")
        return
    for key in ("name", "urdf", "tool_frame"):
        if getattr(r, key):
            raise _only_for(f"robot.{key}", getattr(r, key), "urdf")
    if r.task_axes != default.task_axes:
        raise _only_for("robot.task_axes", list(r.task_axes), "urdf")
    if any(r.payload_offset):
        raise _only_for("robot.payload_offset", list(r.payload_offset), "urdf")
    for key, values in (("robot.theta", r.theta), ("robot.slave_theta", r.slave_theta)):
        if any(v <= 0 for v in values):
            raise ScenarioError(f"{key} = {_show(list(values))}: planar2r inertial "
                                "parameters must be > 0")
    if sc.model.theta_scale <= 0:
        raise ScenarioError(f"model.theta_scale = {sc.model.theta_scale:g}: must be > 0 for "
                            "planar2r (θ̂ = 0 makes the mass matrix singular)")


def _environment_cross_check(sc: Scenario) -> None:
    """A wall needs a usable normal; a spring has none."""
    e = sc.environment
    if e.kind == "wall":
        with np.errstate(over="ignore"):
            norm = float(np.linalg.norm(e.normal)) if e.normal else 0.0
        if not 0.0 < norm < math.inf:
            raise ScenarioError(f"environment.normal = {_show(list(e.normal))}: a wall needs a "
                                "non-zero, finite normal")
    elif e.normal:
        raise ScenarioError(f"environment.normal = {_show(list(e.normal))}: only for "
                            "environment.kind = 'wall' (environment.kind = 'spring' acts on "
                            "every axis)")


# -- resources -----------------------------------------------------------------------------

#: a teleobs process at its peak apart from the record (measured: 214 MB, the peak of a 10 ms
#: `teleobs run paper/both`; with a margin, as it varies from run to run)
BASE_BYTES = 240e6
FLOAT_BYTES = 8


@dataclasses.dataclass(frozen=True)
class RunEstimate:
    """What a run of a scenario needs: ``samples`` (``duration / dt`` + 1), ``floats`` per
    sample in memory at the peak, ``memory_bytes`` at the peak (process included) and
    ``output_bytes``, the uncompressed size of ``trajectory.npz`` (compression saves 20-60%)."""

    samples: float
    record_width: int
    floats: int
    memory_bytes: float
    output_bytes: float


def record_width(n: int, m: int, p: int) -> int:
    """Floats a sample in the record of a run with ``n`` joints, ``m`` task axes and ``p``
    inertial parameters (`teleobs.record.Layout`)."""
    return Layout(n, m, p).width


def n_samples(sc: Scenario) -> float:
    """Samples of a run, ``t = 0, dt, …, duration`` (inf for a ratio beyond the floats)."""
    ratio = sc.duration / sc.dt
    return float(math.floor(ratio + 1e-9) + 1) if math.isfinite(ratio) else math.inf


def estimate_run(sc: Scenario, samples: float | None = None) -> RunEstimate:
    """The memory and output size of a run of ``sc`` (of ``samples`` samples if given).

    Both engines hold the record (`record_width` floats a sample) and, at the end, the
    trajectory's copy of it: ``2 · record_width`` floats. The compiled loop's noise and fault
    draws (at most 4n + 2 a sample) are freed before the copy is made and are smaller than
    the record. Measured: 86.2 floats a sample for `paper/both` with dropout (86 predicted;
    `tests/scenarios/test_limits.py`).
    """
    n, m, p = len(sc.robot.q0), len(sc.operator.amplitude), len(sc.robot.theta)
    if samples is None:
        samples = n_samples(sc)
    width = record_width(n, m, p)
    floats = 2 * width
    return RunEstimate(samples, width, floats, BASE_BYTES + samples * floats * FLOAT_BYTES,
                       samples * width * FLOAT_BYTES)


def check_resources(sc: Scenario) -> None:
    """Refuse a run longer than ``limits.max_samples`` samples, or one whose estimated memory
    (`estimate_run`) is more than this machine has, before it starts."""
    need = estimate_run(sc)
    limit = sc.limits.max_samples
    where = (f"duration = {sc.duration:g}: {need.samples:.3g} samples at dt = {sc.dt:g} s need "
             f"about {_bytes(need.memory_bytes)} of memory")
    if need.samples > limit:
        allowed = estimate_run(sc, float(limit)).memory_bytes
        raise ScenarioError(f"{where} (limits.max_samples = {limit} allows about "
                            f"{_bytes(allowed)})")
    total = _physical_memory()
    if total is not None and need.memory_bytes > total:
        raise ScenarioError(f"{where}, more than this machine's {_bytes(total)}")
    rules.work_check(sc, need.samples)


def _physical_memory() -> float | None:
    """Bytes of RAM of this machine, or None where the system does not say."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return None


def parse_override(text: str) -> tuple[str, Any]:
    """``"a.b=VALUE"``, VALUE in TOML syntax (``[1.5, 1.0]``, ``2e-3``, ``true``) or bare text.

    One ``--set`` holds one key: text with a control character (a newline could smuggle in a
    second TOML line) or a byte that is not UTF-8 is refused, and so is a key that is not a
    scenario key."""
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key:
        raise ScenarioError(f"--set {_show(text)}: expected KEY=VALUE, e.g. "
                            "environment.stiffness=10")
    bad = bad_character(text)
    if bad is not None:
        hint = " (one --set holds one KEY=VALUE)" if any(c in text for c in _LINE_BREAKS) else ""
        raise ScenarioError(f"{_key_text(key)} = {_show(raw)}: {bad}{hint}")
    dots = _key_dots(raw)
    if dots > MAX_KEY_DOTS:
        raise ScenarioError(f"{_key_text(key)} = {_show(raw)}: a dotted key with {dots} dots, "
                            f"more than the {MAX_KEY_DOTS} teleobs reads")
    try:
        doc = tomllib.loads(f"v = {raw}")
    except tomllib.TOMLDecodeError:
        doc = {"v": raw}  # a bare word is a string
    except RecursionError:
        raise ScenarioError(f"{_key_text(key)} = {_show(raw)}: nested too deeply (a scenario "
                            f"value is at most {MAX_NESTING} levels deep)") from None
    except ValueError as exc:  # an integer beyond Python's int-string limit
        raise ScenarioError(f"{_key_text(key)} = {_show(raw)}: {_toml_value_error(exc)}"
                            ) from None
    if list(doc) != ["v"]:
        raise ScenarioError(f"{_key_text(key)} = {_show(raw)}: holds more than one value (one "
                            "--set holds one KEY=VALUE)")
    _check_key(key, doc["v"])
    return key, doc["v"]


def group_overrides(texts: list[str]) -> dict[str, list[Any]]:
    """Each key's ``--set`` values in the order given (`parse_override`). A key inside another
    key given (``robot.q0`` and ``robot``) is refused by name: one would silently replace the
    other, whichever came last."""
    values: dict[str, list[Any]] = {}
    for text in texts:
        key, value = parse_override(text)
        values.setdefault(key, []).append(value)
    for key in values:
        parts = key.split(".")
        for i in range(1, len(parts)):
            outer = ".".join(parts[:i])
            if outer in values:
                raise ScenarioError(f"{_key_text(key)} = {_show(values[key][0])}: given also "
                                    f"within --set {_key_text(outer)} = ...; give it one way")
    return values


def bad_character(text: str) -> str | None:
    """Why ``text`` cannot be a scenario string, or None: a control character (Unicode
    category Cc: newline, tab, DEL, ESC, NUL ...), a line or paragraph separator, or a lone
    surrogate (how Python hands over a command-line byte that is not UTF-8)."""
    for ch in text:
        category = unicodedata.category(ch)
        if category == "Cs":
            code = ord(ch)
            if 0xDC80 <= code <= 0xDCFF:  # surrogateescape's stand-in for a byte
                return f"byte 0x{code - 0xDC00:02x} is not valid UTF-8"
            return f"lone surrogate U+{code:04X} is not a character"
        if category in ("Zl", "Zp"):
            return f"{unicodedata.name(ch).lower()} U+{ord(ch):04X} is not allowed"
        if category == "Cc":
            name = _CONTROL_NAMES.get(ch, "")
            return f"control character U+{ord(ch):04X}{f' ({name})' if name else ''} is not allowed"
    return None


_LINE_BREAKS = "\n\r\v\f\x1c\x1d\x1e\x85\u2028\u2029"  # where str.splitlines breaks
_CONTROL_NAMES = {"\n": "line feed", "\r": "carriage return", "\t": "tab", "\x00": "NUL",
                  "\x1b": "escape", "\x7f": "delete"}


# -- writing -------------------------------------------------------------------------------


def scenario_to_dict(sc: Scenario) -> dict[str, Any]:
    """Nested plain dict (tuples as lists) of every field, for TOML."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(sc):
        value = getattr(sc, f.name)
        if dataclasses.is_dataclass(value):
            out[f.name] = scenario_to_dict(value)  # type: ignore[arg-type]
        elif isinstance(value, tuple):
            out[f.name] = [list(v) if isinstance(v, tuple) else v for v in value]
        else:
            out[f.name] = value
    return out


def dump_scenario(sc: Scenario) -> str:
    """The fully resolved scenario as TOML; loading it gives an equal `Scenario`.

    Written by hand rather than with a TOML library so that vectors stay on one line; floats
    use ``repr``, which round-trips exactly.
    """
    lines: list[str] = []

    def emit(table: dict[str, Any], name: str) -> None:
        scalars = {k: v for k, v in table.items() if not isinstance(v, dict)}
        if name and scalars:
            lines.append(f"\n[{name}]")
        if name == "channel":
            # a key that its profile sets is a comment, so that another profile may replace it
            given = profile_values(table["profile"])
            for k, v in scalars.items():
                mark = "# " if k != "profile" and v == given[k] else ""
                note = f"  (profile {table['profile']})" if mark else ""
                lines.append(f"{mark}{k} = {_toml_value(v)}{note}")
            return
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in scalars.items())
        for k, v in table.items():
            if isinstance(v, dict):
                emit(v, f"{name}.{k}" if name else k)

    emit(scenario_to_dict(sc), "")
    return "\n".join(lines) + "\n"


def _toml_value(v: Any) -> str:
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


def override(sc: Scenario, **changes: Any) -> Scenario:
    """A new scenario with dotted-key changes validated: ``override(sc, **{"sensor.noise_variance":
    1e-5})``."""
    return scenario_from_dict(scenario_to_dict(sc), changes)


# -- the reference ---------------------------------------------------------------------------


def scenario_keys(cls: type = Scenario, prefix: str = "") -> list[tuple[str, str, Any, str]]:
    """``(dotted key, unit, default, doc)`` for every field, in file order."""
    rows: list[tuple[str, str, Any, str]] = []
    inst = cls()
    for f in dataclasses.fields(cls):
        default = getattr(inst, f.name)
        if dataclasses.is_dataclass(default):
            rows += scenario_keys(type(default), f"{prefix}{f.name}.")
        else:
            rows.append((prefix + f.name, f.metadata["unit"], default, f.metadata["doc"]))
    return rows


# -- validation ------------------------------------------------------------------------------


def _build(cls: type, data: dict[str, Any], prefix: str, dims: dict[str, int]) -> Any:
    kwargs: dict[str, Any] = {}
    defaults = cls()
    for f in dataclasses.fields(cls):
        key = prefix + f.name
        default = getattr(defaults, f.name)
        if dataclasses.is_dataclass(default):
            sub = data.get(f.name, {})
            if not isinstance(sub, dict):
                raise ScenarioError(f"{key} = {_show(sub)}: expected a table of keys")
            kwargs[f.name] = _build(type(default), sub, key + ".", dims)
        elif f.name in data:
            kwargs[f.name] = check_value(key, data[f.name], f.metadata, dims, default)
        else:
            _default_fits(key, default, f.metadata, dims)
            kwargs[f.name] = default
    return cls(**kwargs)


def check_value(key: str, value: Any, meta: Any, dims: dict[str, int], default: Any) -> Any:
    """Validate one value against its field metadata and return it in canonical form."""
    check, length = meta["check"], meta["length"]

    def fail(msg: str) -> ScenarioError:
        return ScenarioError(f"{key} = {_show(value)}: {msg}")

    if check in ("text", "choice"):
        if not isinstance(value, str):
            raise fail("expected a string")
        bad = bad_character(value)
        if bad is not None:  # it would break a line of output, or scenario.toml
            raise fail(bad)
        if check == "choice" and value not in meta["choices"]:
            raise fail(f"expected one of {', '.join(meta['choices'])}"
                       f"{_suggest(value, list(meta['choices']))}")
        return value
    if check in ("int>0", "int>=0"):
        if isinstance(value, bool) or not isinstance(value, int):
            raise fail("expected an integer")
        if value < (1 if check == "int>0" else 0):
            raise fail("must be > 0" if check == "int>0" else "must be >= 0")
        if value > 10**9:
            raise fail("too large")
        return value
    if check == "path":  # waypoints [t, z_1 … z_m], times increasing
        if not isinstance(value, list | tuple) or any(not isinstance(r, list | tuple)
                                                      for r in value):
            raise fail("expected a list of waypoints [t, z…]")
        width = dims["m"] + 1
        rows = []
        for row in value:
            if len(row) != width:
                raise fail(f"expected waypoints of {width} numbers [t, z…] (m = {dims['m']}), "
                           f"got {len(row)}")
            rows.append(tuple(_number(v, "any", fail) for v in row))
        times = [r[0] for r in rows]
        if any(t < 0 for t in times) or any(b <= a for a, b in zip(times, times[1:],
                                                                   strict=False)):
            raise fail("waypoint times must be >= 0 and increasing")
        return tuple(rows)
    if check == "delay":  # one number for both directions, or [forward, backward]
        pair = list(value) if isinstance(value, list | tuple) else [value, value]
        if len(pair) != 2:
            raise fail("expected a number or [forward, backward]")
        return tuple(_number(v, "nonneg", fail) for v in pair)
    if check == "axes":
        if (not isinstance(value, list | tuple) or not value or len(set(value)) != len(value)
                or any(isinstance(a, bool) or a not in (0, 1, 2) for a in value)):
            raise fail("expected distinct world axes among 0, 1, 2 (x, y, z)")
        return tuple(int(a) for a in value)
    if check == "qref":  # "start", or a vector as "any"
        if isinstance(value, str):
            if value != "start":
                raise fail('expected "start" or a list of numbers')
            return value
        check = "any"
    if length is None:
        return _number(value, check, fail)
    optional = length.endswith("?")
    length = length.rstrip("?")
    size = dims[length]
    if check in ("psd", "pd"):
        return _covariance(value, size, length, check, fail)
    if not isinstance(value, list | tuple):
        raise fail(f"expected a list of {size} numbers ({length} = {size})")
    if len(value) != size and not (optional and len(value) == 0):
        raise fail(f"expected {size} numbers ({length} = {size}), got {len(value)}"
                   + (" (or an empty list)" if optional else ""))
    if check == "theta":  # the paper's inertial parameters are > 0, a payload mass >= 0
        check = "positive" if dims.get("theta>0") else "nonneg"
    return tuple(_number(v, check, fail) for v in value)


def _default_fits(key: str, default: Any, meta: Any, dims: dict[str, int]) -> None:
    """A key left out keeps its default only if the default fits this robot's sizes."""
    length = meta["length"]
    if length is None or meta["check"] == "axes":
        return
    size = dims[length.rstrip("?")]
    if length.endswith("?") and len(default) == 0:
        return
    if len(default) != size:
        raise ScenarioError(f"{key} = (not set): this robot needs {size} entries "
                            f"({length.rstrip('?')} = {size}); the default has {len(default)}")


def _number(value: Any, check: str, fail: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise fail("expected a number")
    try:
        x = float(value)
    except OverflowError:  # an integer beyond the float range, e.g. 10**400
        raise fail("too large: an integer beyond the range of a number (1.8e308)") from None
    if not math.isfinite(x):
        raise fail("must be finite")
    if check == "positive" and not x > 0:
        raise fail("must be > 0")
    if check in ("nonneg", "psd") and x < 0:
        raise fail("must be >= 0")
    if check == "pd" and not x > 0:
        raise fail("must be > 0")
    if check == "probability" and not 0.0 <= x < 1.0:
        raise fail("must be a probability in [0, 1)")
    if check == "gate" and not 0.0 < x <= 1.0:
        raise fail("must be a probability in (0, 1]")
    return x


def _covariance(value: Any, size: int, sym: str, check: str, fail: Any) -> Any:
    if not isinstance(value, list | tuple) or not value:
        raise fail(f"expected {size} diagonal entries or a {size}×{size} matrix")
    if all(isinstance(row, list | tuple) for row in value):
        if len(value) != size or any(len(row) != size for row in value):
            raise fail(f"expected a {size}×{size} matrix ({sym} = {size})")
        rows = tuple(tuple(_number(v, "any", fail) for v in row) for row in value)
        mat = np.array(rows)
        if not np.allclose(mat, mat.T, rtol=1e-12, atol=0.0):
            raise fail("matrix is not symmetric")
        eig = np.linalg.eigvalsh(mat)
        tol = 1e-12 * max(1.0, float(np.abs(eig).max()))
        if check == "pd" and eig.min() <= 0:
            raise fail(f"matrix is not positive definite (smallest eigenvalue {eig.min():.3g})")
        if check == "psd" and eig.min() < -tol:
            raise fail(f"matrix is not positive semi-definite (smallest eigenvalue "
                       f"{eig.min():.3g})")
        return rows
    if len(value) != size:
        raise fail(f"expected {size} diagonal entries ({sym} = {size}), got {len(value)}")
    return tuple(_number(v, check, fail) for v in value)


#: keys that moved, and where to (a scenario file of an older teleobs names the new key)
MOVED = {"nicosia.singular_threshold": "cartesian.singular_threshold",
         "nicosia.damping": "cartesian.damping"}


def _moved(key: str, value: Any) -> None:
    if key in MOVED:
        raise ScenarioError(f"{key} = {_show(value)}: moved to {MOVED[key]} (shared by every "
                            "observer that maps joint torques to forces)")


def _reject_unknown(data: dict[str, Any], cls: type, prefix: str) -> None:
    """Refuse keys that are not fields (recursing only into known sections)."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    defaults = cls()
    for key, value in data.items():
        if key not in fields:
            _moved(prefix + str(key), value)
            valid = [prefix + k for k in fields]
            if isinstance(value, dict):  # a whole section: name it, not its contents
                raise ScenarioError(f"[{_key_text(prefix + str(key))}]: unknown section"
                                    f"{_suggest(prefix + str(key), valid)}")
            raise ScenarioError(f"{_key_text(prefix + str(key))} = {_show(value)}: unknown key"
                                f"{_suggest(prefix + str(key), valid)}")
        default = getattr(defaults, key)
        if dataclasses.is_dataclass(default) and isinstance(value, dict):
            _reject_unknown(value, type(default), f"{prefix}{key}.")


def _check_key(key: str, value: Any) -> None:
    """Refuse a dotted key that is not a scenario key, segment by segment, so that a key of
    any length costs no more than the few levels a scenario has."""
    _moved(key, value)
    cls: type | None = Scenario
    for i, part in enumerate(key.split(".")):
        prefix = ".".join(key.split(".", i)[:i])
        if cls is None:  # a value was reached, and the key goes on
            raise ScenarioError(f"{_key_text(key)} = {_show(value)}: unknown key ({prefix} is "
                                "a value, not a section)")
        fields = {f.name: f for f in dataclasses.fields(cls)}
        if part not in fields:
            here = f"{prefix}.{part}" if prefix else part
            valid = [f"{prefix}.{k}" if prefix else k for k in fields]
            where = "" if here == key else f": no section {_key_text(here)!r}"
            raise ScenarioError(f"{_key_text(key)} = {_show(value)}: unknown key{where}"
                                f"{_suggest(here, valid)}")
        default = getattr(cls(), part)
        cls = type(default) if dataclasses.is_dataclass(default) else None


def _section_of(key: str) -> type | None:
    """The dataclass of section ``key`` ("" for the whole scenario), or None for a value or an
    unknown key."""
    cls: type = Scenario
    for part in key.split(".") if key else []:
        names = {f.name for f in dataclasses.fields(cls)}
        default = getattr(cls(), part) if part in names else None
        if not dataclasses.is_dataclass(default):
            return None
        cls = type(default)
    return cls


def _check_nesting(value: Any, key: str, level: int) -> None:
    """Refuse a value nested deeper than `MAX_NESTING` containers in all (``level``: the tables
    above it), naming the deepest known key on the way; iterative, so that no depth of user
    data can exhaust the stack."""
    if isinstance(value, dict) and _section_of(key) is not None:
        for k, v in value.items():
            _check_nesting(v, f"{key}.{k}" if key else str(k), level + (1 if key else 0))
        return
    if level + _depth(value, MAX_NESTING) > MAX_NESTING:
        raise ScenarioError(f"{_key_text(key)} = (nested more than {MAX_NESTING} levels): no "
                            "scenario value is nested that deeply")


def _depth(value: Any, limit: int) -> int:
    """How many containers (dicts, lists, tuples) are nested in ``value``, counted up to
    ``limit + 1``."""
    deepest, stack = 0, [(value, 0)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict | list | tuple):
            depth += 1
            deepest = max(deepest, depth)
            if deepest > limit:
                return deepest
            stack.extend((child, depth) for child in
                         (item.values() if isinstance(item, dict) else item))
    return deepest


def _set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    node = data
    for i, part in enumerate(parts[:-1]):
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ScenarioError(f"{'.'.join(parts[:i + 1])} = {_show(child)}: not a section, "
                                f"cannot set {key}")
        node = child
    node[parts[-1]] = value


def _deep_copy(data: Any) -> Any:
    if isinstance(data, dict):
        return {k: _deep_copy(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_deep_copy(v) for v in data]
    return data


def _suggest(word: str, options: list[str]) -> str:
    """`` (did you mean 'x'?)``: the closest option, or else the key whose last part the word
    is (or is close to: ``stiffness`` → ``environment.stiffness``)."""
    close = difflib.get_close_matches(word, options, n=1, cutoff=0.5)
    if not close and "." not in word:
        keys = [k for k, *_ in scenario_keys()]
        tails: dict[str, list[str]] = {}
        for k in keys:
            tails.setdefault(k.rsplit(".", 1)[-1], []).append(k)
        tail = difflib.get_close_matches(word, list(tails), n=1, cutoff=0.8)
        if tail:
            close = tails[tail[0]][:1]
            more = tails[tail[0]][1:]
            if more:
                return f" (did you mean {close[0]!r}, or {', '.join(map(repr, more))}?)"
    return f" (did you mean {close[0]!r}?)" if close else ""


def _show(value: Any) -> str:
    """``value`` for a one-line message: at most 60 characters, strings quoted and escaped,
    and no attempt to print what cannot be (very deep nesting, a huge integer)."""
    if _depth(value, MAX_NESTING) > MAX_NESTING:
        return f"(nested more than {MAX_NESTING} levels)"
    if isinstance(value, int) and value.bit_length() > 256:
        return f"(an integer of about {int(value.bit_length() * math.log10(2)) + 1} digits)"
    try:
        text = repr(value) if isinstance(value, str) else str(value)
    except ValueError:  # an integer inside a list beyond the int-string limit
        return "(a value holding an integer too large to print)"
    return text if len(text) <= 60 else text[:57] + "..."


def _key_text(key: str) -> str:
    """A dotted key for a message: as typed when it is plain, escaped when it holds anything
    unprintable, and at most 60 characters."""
    text = key if key.isascii() and key.isprintable() else repr(key)[1:-1]
    return text if len(text) <= 60 else text[:57] + "..."


def _show_path(path: Path) -> str:
    """A file path for a message (escaped when unprintable)."""
    text = str(path)
    return text if text.isprintable() else repr(text)


__all__ = ["MAX_NESTING", "MAX_SCENARIO_BYTES", "RunEstimate", "ScenarioError",
           "bad_character", "check_resources", "check_value", "dump_scenario", "estimate_run",
           "load_scenario", "override", "parse_override", "preset_ids", "preset_path",
           "n_samples", "read_bounded", "record_width", "scenario_from_dict", "scenario_keys",
           "scenario_to_dict"]
