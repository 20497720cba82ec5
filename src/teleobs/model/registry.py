"""The registry of robots (`robot.kind`) and shipped URDFs (`robot.name`): the one list that the
scenario's validation, `build` and `teleobs keys` read. Pinocchio is imported only by the
builders that need it."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .base import ManipulatorModel
from .planar2r import Planar2R

#: shipped URDF name -> (file under model/robots, tool frame, joints locked at 0)
SHIPPED = {
    "panda": ("panda.urdf", "panda_hand_tcp", ("panda_finger_joint1", "panda_finger_joint2")),
    "ur5": ("ur5_robot.urdf", "tool0", ()),
}


def _planar2r(robot: Any, backend: str) -> ManipulatorModel:
    """The paper's arm: closed form, or through Pinocchio (``model.backend = "pinocchio"``)."""
    lengths = tuple(float(x) for x in robot.link_lengths)
    if backend == "closed-form":
        return Planar2R(link_lengths=lengths,  # type: ignore[arg-type]
                        gravity_vector=tuple(float(g) for g in robot.gravity))  # type: ignore[arg-type]
    from .pinocchio_arm import PinocchioArm, planar_point_masses
    from .robots import planar_arm_model

    B, pi0 = planar_point_masses(lengths)  # type: ignore[arg-type]
    return PinocchioArm(planar_arm_model(lengths), "tool", (0, 1), B, pi0,  # type: ignore[arg-type]
                        (*robot.gravity, 0.0))


def _urdf(robot: Any, backend: str) -> ManipulatorModel:
    """Any serial arm with revolute joints from a URDF, through Pinocchio."""
    from .pinocchio_arm import PinocchioArm, payload_parameters
    from .robots import urdf_arm

    model, frame = urdf_arm(robot.name, robot.urdf, robot.tool_frame)
    B, pi0 = payload_parameters(model, frame, robot.payload_offset)
    return PinocchioArm(model, frame, robot.task_axes, B, pi0, robot.gravity)


#: robot.kind -> builder ``(robot config, model.backend) -> model``
ROBOTS: dict[str, Callable[[Any, str], ManipulatorModel]] = {"planar2r": _planar2r,
                                                            "urdf": _urdf}
#: model.backend values (the closed form exists for planar2r only)
BACKENDS = ("closed-form", "pinocchio")

__all__ = ["BACKENDS", "ROBOTS", "SHIPPED"]
