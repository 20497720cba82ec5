"""Scenario files: TOML in, validated `Scenario` out, and back.

Everything a user types (a TOML file, a ``--set key=value``) is checked here once, against the
field metadata of `scenarios.config`; nothing downstream re-validates. Each failure raises
`ScenarioError` with one line naming the key and the value.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .config import RobotConfig, Scenario, dimensions

MAX_SAMPLES = 1e8  # a run's arrays must fit in memory (~21 signals × 2 × 8 bytes a sample)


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
    path = Path(ref)
    if str(ref).endswith(".toml") or path.is_file():
        if not path.is_file():
            raise ScenarioError(f"scenario file {str(ref)!r} does not exist")
    else:
        path = preset_path(str(ref))
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot be read: {exc}") from None
    return scenario_from_dict(data, overrides)


def scenario_from_dict(data: dict[str, Any], overrides: dict[str, Any] | None = None) -> Scenario:
    """Validate a nested dict (as read from TOML) over the defaults and build a `Scenario`."""
    data = _deep_copy(data)
    for key, value in (overrides or {}).items():
        _set_dotted(data, key, value)
    _reject_unknown(data, Scenario, "")
    robot_data = data.get("robot", {})
    sc = _build(Scenario, data, "", _robot_dimensions(robot_data if isinstance(robot_data, dict)
                                                      else {}))
    _cross_check(sc)
    if sc.duration / sc.dt > MAX_SAMPLES:
        raise ScenarioError(f"duration = {sc.duration:g}: {sc.duration / sc.dt:.3g} samples at "
                            f"dt = {sc.dt:g} s, more than the {MAX_SAMPLES:.0e} a run may hold")
    return sc


def _robot_dimensions(robot: dict[str, Any]) -> dict[str, int]:
    """The length symbols for the robot a scenario names (a URDF robot is loaded here, once, so
    that every vector is checked against its real size)."""
    fields = {f.name: f for f in dataclasses.fields(RobotConfig)}
    defaults = RobotConfig()

    def get(name: str) -> Any:
        if name not in robot:
            return getattr(defaults, name)
        return check_value(f"robot.{name}", robot[name], fields[name].metadata, {}, None)

    if get("kind") == "planar2r":
        return {**dimensions(2, 2, 2, 2), "theta>0": 1}
    name, urdf, frame, axes = get("name"), get("urdf"), get("tool_frame"), get("task_axes")
    if bool(name) == bool(urdf):
        raise ScenarioError(f"robot.kind = 'urdf': give exactly one of robot.name (panda, ur5) "
                            f"and robot.urdf (a file), got name = {name!r}, urdf = {urdf!r}")
    from ..model.robots import urdf_arm  # Pinocchio is imported only for URDF robots

    try:
        model, _ = urdf_arm(name, urdf, frame)
    except (OSError, ValueError, RuntimeError) as exc:
        key, value = ("robot.tool_frame", frame) if "frame" in str(exc) else ("robot.urdf", urdf)
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ScenarioError(f"{key} = {_show(value)}: {first}") from None
    return dimensions(model.nv, len(axes), 1, 3)


def _cross_check(sc: Scenario) -> None:
    """Rules between keys (each message names the first key involved)."""
    if sc.robot.kind == "planar2r":
        for key, values in (("robot.theta", sc.robot.theta),
                            ("robot.slave_theta", sc.robot.slave_theta)):
            if any(v <= 0 for v in values):
                raise ScenarioError(f"{key} = {_show(list(values))}: planar2r inertial "
                                    "parameters must be > 0")
        if sc.model.theta_scale <= 0:
            raise ScenarioError(f"model.theta_scale = {sc.model.theta_scale:g}: must be > 0 for "
                                "planar2r (θ̂ = 0 makes the mass matrix singular)")
    elif sc.model.backend != "closed-form":
        raise ScenarioError(f"model.backend = {sc.model.backend!r}: only for robot.kind = "
                            "'planar2r' (URDF robots always use Pinocchio)")
    if sc.environment.kind == "wall" and not np.linalg.norm(sc.environment.normal) > 0:
        raise ScenarioError(f"environment.normal = {_show(list(sc.environment.normal))}: a "
                            "wall needs a non-zero normal")
    if sc.sensor.outlier_probability > 0 and sc.sensor.noise_variance == 0:
        raise ScenarioError(f"sensor.outlier_probability = {sc.sensor.outlier_probability:g}: "
                            "outliers are measured in noise standard deviations; set "
                            "sensor.noise_variance > 0")


def parse_override(text: str) -> tuple[str, Any]:
    """``"a.b=VALUE"``, VALUE in TOML syntax (``[1.5, 1.0]``, ``2e-3``, ``true``) or bare text."""
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key:
        raise ScenarioError(f"--set {text!r}: expected KEY=VALUE, e.g. environment.stiffness=10")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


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
    if check == "axes":
        if (not isinstance(value, list | tuple) or not value or len(set(value)) != len(value)
                or any(isinstance(a, bool) or a not in (0, 1, 2) for a in value)):
            raise fail("expected distinct world axes among 0, 1, 2 (x, y, z)")
        return tuple(int(a) for a in value)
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
    x = float(value)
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


def _reject_unknown(data: dict[str, Any], cls: type, prefix: str) -> None:
    fields = {f.name: f for f in dataclasses.fields(cls)}
    defaults = cls()
    for key, value in data.items():
        if key not in fields:
            valid = [prefix + k for k in fields]
            raise ScenarioError(f"{prefix}{key} = {_show(value)}: unknown key"
                                f"{_suggest(prefix + key, valid)}")
        default = getattr(defaults, key)
        if dataclasses.is_dataclass(default) and isinstance(value, dict):
            _reject_unknown(value, type(default), f"{prefix}{key}.")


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
    close = difflib.get_close_matches(word, options, n=1, cutoff=0.5)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _show(value: Any) -> str:
    text = repr(value) if isinstance(value, str) else str(value)
    return text if len(text) <= 60 else text[:57] + "..."


__all__ = ["ScenarioError", "check_value", "dump_scenario", "load_scenario", "override",
           "parse_override", "preset_ids", "preset_path", "scenario_from_dict",
           "scenario_keys", "scenario_to_dict"]
