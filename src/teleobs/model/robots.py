"""Robot descriptions: the shipped URDFs (Panda, UR5), any URDF file, and the paper's arm.

`load_urdf` reads kinematics and inertias only (no meshes). The Panda's two finger joints are
locked at 0, leaving its 7 arm joints (in a copy of its file given as ``robot.urdf`` too). A
URDF file is read with a size limit and its joint elements counted before Pinocchio parses it
(Pinocchio recurses along the kinematic chain and crashed on a chain of 4,000 joints); an arm
has at most `MAX_JOINTS` joints, all revolute, with physical inertial data
(`model.inertial`).
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from importlib import resources
from pathlib import Path
from typing import IO

import numpy as np
import pinocchio as pin

from .._files import read_bounded  # one bounded reader for every user file
from .inertial import inertial_problem
from .inertial import short_name as _short
from .registry import SHIPPED as ROBOTS  # name -> (file, tool frame, joints locked at 0)

#: a URDF file is read up to this size (the shipped Panda's is 20 kB)
MAX_URDF_BYTES = 16 << 20
#: joint elements (any type, fixed ones included) a URDF may hold before it is parsed
MAX_URDF_JOINT_ELEMENTS = 1024
#: joints of an arm (the memory of a run grows with them: 12 floats a joint and sample)
MAX_JOINTS = 64
#: Pinocchio's joint models that are revolute joints with limits
REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
#: the URDF name of other joint models, for messages
_JOINT_KINDS = (("JointModelRUB", "continuous"), ("JointModelRevoluteUnbounded", "continuous"),
                ("JointModelPlanar", "planar"), ("JointModelP", "prismatic"),
                ("JointModelFreeFlyer", "floating"), ("JointModelSpherical", "spherical"))


class RobotError(ValueError):
    """A robot description that cannot be used; ``key`` is the scenario key to blame
    (``robot.urdf``, ``robot.tool_frame`` or ``robot.name``), the message one line."""

    def __init__(self, key: str, message: str):
        super().__init__(message)
        self.key = key

def robot_file(name: str) -> Path:
    """The shipped URDF of ``name`` (see `ROBOTS`)."""
    return Path(str(resources.files("teleobs.model") / "robots" / ROBOTS[name][0]))


def load_urdf(path: str | Path, locked: tuple[str, ...] = ()) -> pin.Model:
    """A ``pinocchio.Model`` from a URDF file, with the ``locked`` joints fixed at 0.

    Raises `RobotError` (key ``robot.urdf``) for a file that is not a regular file, larger
    than `MAX_URDF_BYTES`, not UTF-8, with more than `MAX_URDF_JOINT_ELEMENTS` joint elements
    or that Pinocchio refuses (its first error line), and ``OSError`` when it cannot be read.
    """

    try:
        text = read_bounded(path, MAX_URDF_BYTES).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RobotError("robot.urdf", f"not UTF-8 (byte at offset {exc.start})") from None
    except ValueError as exc:  # not a regular file, too large
        raise RobotError("robot.urdf", str(exc)) from None
    joints = len(re.findall(r"<\s*joint[\s/>]", text))
    if joints > MAX_URDF_JOINT_ELEMENTS:
        raise RobotError("robot.urdf", f"{joints} joint elements, more than the "
                         f"{MAX_URDF_JOINT_ELEMENTS} teleobs reads")
    model = _model_from_xml(text)
    if locked:
        ids = [model.getJointId(name) for name in locked]
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    return model


def _model_from_xml(text: str) -> pin.Model:
    """Pinocchio's model of a URDF text; its parser's complaints (printed by C++ on the
    process's stderr) become the message of a `RobotError`."""
    model: pin.Model | None = None
    error = ""
    with _stderr_captured() as captured:
        try:
            model = pin.buildModelFromXML(text)
        except Exception as exc:  # noqa: BLE001 - Pinocchio raises ValueError or RuntimeError
            error = str(exc).strip() or type(exc).__name__
        lines = [line.strip().removeprefix("Error:").strip() for line in captured()
                 if line.strip().startswith("Error:")]
    if model is not None and not lines:
        return model
    # a model built despite an error (urdfdom drops an inertial element with a mass of nan):
    # the error and the element it cost
    why = "; ".join(lines[:1 if model is None else 2]) if lines else error.splitlines()[0]
    raise RobotError("robot.urdf", f"not a URDF Pinocchio can read: {why}")


@contextmanager
def _stderr_captured() -> Iterator[Callable[[], list[str]]]:
    """Send file descriptor 2 to a temporary file meanwhile; yields a function returning its
    lines. (Not thread-safe: another thread's stderr goes there too while it is active.)"""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lambda: _lines(tmp)
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def _lines(tmp: IO[bytes]) -> list[str]:
    tmp.seek(0)
    return tmp.read(1 << 16).decode("utf-8", "replace").splitlines()


def check_arm(model: pin.Model) -> None:
    """Refuse a model teleobs cannot run: no joint, more than `MAX_JOINTS`, a joint that is
    not revolute, or inertial data that are not physical (`model.inertial`; `RobotError`, key
    ``robot.urdf``)."""
    n = model.njoints - 1
    if n == 0:
        raise RobotError("robot.urdf", "the URDF has no movable joint")
    if n > MAX_JOINTS:
        raise RobotError("robot.urdf", f"{n} joints, more than the {MAX_JOINTS} an arm may have "
                         "(a run's memory grows with them)")
    for i in range(1, model.njoints):
        kind = model.joints[i].shortname()
        if kind not in REVOLUTE:
            name = next((urdf for prefix, urdf in _JOINT_KINDS if kind.startswith(prefix)), kind)
            raise RobotError("robot.urdf", f"joint {_short(model.names[i])} is {name}; only "
                             "revolute joints (type revolute, with limits) are supported "
                             "(type fixed locks it)")
    problem = inertial_problem(model)
    if problem:
        raise RobotError("robot.urdf", problem)


def load_robot(name: str) -> tuple[pin.Model, str]:
    """``(model, tool frame)`` of a shipped robot."""
    _, frame, locked = ROBOTS[name]
    return load_urdf(robot_file(name), locked), frame


def _shipped_copy(path: Path) -> str:
    """The shipped robot whose URDF ``path`` is a byte-for-byte copy of, or ""."""
    try:
        size = path.stat().st_size
        for name in ROBOTS:
            shipped = robot_file(name)
            if shipped.stat().st_size == size and read_bounded(path, size) == \
                    shipped.read_bytes():
                return name
    except (OSError, ValueError):  # not a regular file: load_urdf says so
        pass
    return ""


def urdf_arm(name: str, urdf: str | Path, tool_frame: str = "") -> tuple[pin.Model, str]:
    """``(model, tool frame)`` of a shipped robot ``name`` or of the file ``urdf``, checked by
    `check_arm`; raises `RobotError` (a ``ValueError`` naming the key to blame) or
    ``OSError``."""
    if name:
        model, frame = load_robot(name)
    else:
        path = Path(urdf)
        if not path.exists():
            raise RobotError("robot.urdf", "no such file")
        shipped = _shipped_copy(path)
        if shipped:  # e.g. the Panda's file, whose prismatic fingers its entry locks
            model, frame = load_urdf(path, ROBOTS[shipped][2]), ROBOTS[shipped][1]
        else:
            model, frame = load_urdf(path), ""
    check_arm(model)
    frame = tool_frame or frame
    if not frame:
        raise RobotError("robot.tool_frame", "set robot.tool_frame: the URDF frame of the end "
                         "effector")
    if not model.existFrame(frame):
        names = ", ".join(_short(f.name) for f in list(model.frames)[-5:])
        raise RobotError("robot.tool_frame", f"no frame {_short(frame)} in the URDF (its last "
                         f"frames: {names})")
    return model, frame


def planar_arm_urdf(link_lengths: tuple[float, float], masses: tuple[float, float]) -> str:
    """The paper's arm as URDF: two revolute joints about z in the horizontal plane, point
    masses ``masses`` (kg) at the ends of links ``link_lengths`` (m), tool frame ``tool``."""
    l1, l2 = link_lengths
    m1, m2 = masses

    def link(name: str, mass: float, x: float) -> str:
        return (f'  <link name="{name}"><inertial><origin xyz="{x!r} 0 0"/><mass value="{mass!r}"/>'
                '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>')

    return "\n".join([
        '<?xml version="1.0"?>', '<robot name="paper_planar_2r">', '  <link name="base"/>',
        link("link1", m1, l1), link("link2", m2, l2), '  <link name="tool"/>',
        '  <joint name="joint1" type="revolute"><parent link="base"/><child link="link1"/>'
        '<origin xyz="0 0 0"/><axis xyz="0 0 1"/>'
        '<limit lower="-1e9" upper="1e9" effort="1e9" velocity="1e9"/></joint>',
        f'  <joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/>'
        f'<origin xyz="{l1!r} 0 0"/><axis xyz="0 0 1"/>'
        '<limit lower="-1e9" upper="1e9" effort="1e9" velocity="1e9"/></joint>',
        f'  <joint name="tool_joint" type="fixed"><parent link="link2"/><child link="tool"/>'
        f'<origin xyz="{l2!r} 0 0"/></joint>',
        '</robot>', ""])


def planar_arm_model(link_lengths: tuple[float, float],
                     theta: tuple[float, float] = (1.0, 2.0)) -> pin.Model:
    """`planar_arm_urdf` with ``θ = [m1 l1², m2 l2²]``, as a ``pinocchio.Model``."""
    l1, l2 = link_lengths
    urdf = planar_arm_urdf(link_lengths, (theta[0] / l1**2, theta[1] / l2**2))
    return pin.buildModelFromXML(urdf)


def neutral(model: pin.Model) -> np.ndarray:
    """The model's zero configuration."""
    return pin.neutral(model)


__all__ = ["MAX_JOINTS", "MAX_URDF_BYTES", "MAX_URDF_JOINT_ELEMENTS", "REVOLUTE", "ROBOTS",
           "RobotError", "check_arm", "load_robot", "load_urdf", "neutral", "planar_arm_model",
           "planar_arm_urdf", "robot_file", "urdf_arm"]
