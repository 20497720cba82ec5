"""Robot descriptions: the shipped URDFs (Panda, UR5), any URDF file, and the paper's arm.

`load_urdf` reads kinematics and inertias only (no meshes). The Panda's two finger joints are
locked at 0, leaving its 7 arm joints.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

#: name -> (shipped file, tool frame, joints locked at 0)
ROBOTS = {
    "panda": ("panda.urdf", "panda_hand_tcp", ("panda_finger_joint1", "panda_finger_joint2")),
    "ur5": ("ur5_robot.urdf", "tool0", ()),
}


def robot_file(name: str) -> Path:
    """The shipped URDF of ``name`` (see `ROBOTS`)."""
    return Path(str(resources.files("teleobs.model") / "robots" / ROBOTS[name][0]))


def load_urdf(path: str | Path, locked: tuple[str, ...] = ()) -> pin.Model:
    """A ``pinocchio.Model`` from a URDF file, with the ``locked`` joints fixed at 0."""
    model = pin.buildModelFromUrdf(str(path))
    if locked:
        ids = [model.getJointId(name) for name in locked]
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    return model


def load_robot(name: str) -> tuple[pin.Model, str]:
    """``(model, tool frame)`` of a shipped robot."""
    _, frame, locked = ROBOTS[name]
    return load_urdf(robot_file(name), locked), frame


def urdf_arm(name: str, urdf: str | Path, tool_frame: str = "") -> tuple[pin.Model, str]:
    """``(model, tool frame)`` of a shipped robot ``name`` or of the file ``urdf``; raises
    ``ValueError`` (with "frame" in it for a bad frame) or ``OSError``."""
    if name:
        model, frame = load_robot(name)
    else:
        path = Path(urdf)
        if not path.is_file():
            raise FileNotFoundError(f"no such file {str(path)!r}")
        model, frame = load_urdf(path), ""
    frame = tool_frame or frame
    if not frame:
        raise ValueError("set robot.tool_frame: the URDF frame of the end effector")
    if not model.existFrame(frame):
        names = [f.name for f in model.frames][-5:]
        raise ValueError(f"no frame {frame!r} in the URDF (its last frames: {names})")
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


__all__ = ["ROBOTS", "load_robot", "load_urdf", "neutral", "planar_arm_model", "planar_arm_urdf",
           "robot_file", "urdf_arm"]
