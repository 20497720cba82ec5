"""A URDF's inertial data must be physical: each case is refused by name when the model is
built; massless fixed and dummy links stay legal; the shipped Panda's file loads as robot.urdf."""

import shutil

import pytest

from teleobs.model.robots import RobotError, robot_file, urdf_arm

INERTIA = 'ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"'
NONE = 'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"'


def arm(links, fixed=None):
    """A planar chain of revolute joints 0.5 m apart; ``links``: (mass, inertia) per moving
    link; ``fixed``: (mass, inertia) of a fixed link on the last one, or None for none."""
    parts = ['<?xml version="1.0"?>', '<robot name="arm">', '<link name="base"/>']
    parent = "base"
    for i, (mass, inertia) in enumerate(links):
        parts.append(f'<link name="l{i}"><inertial><origin xyz="0.25 0 0"/>'
                     f'<mass value="{mass}"/><inertia {inertia}/></inertial></link>')
        parts.append(f'<joint name="j{i}" type="revolute"><parent link="{parent}"/>'
                     f'<child link="l{i}"/><origin xyz="{0.5 if i else 0} 0 0"/>'
                     '<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="100" '
                     'velocity="10"/></joint>')
        parent = f"l{i}"
    tool = ("<link name=\"tool\"/>" if fixed is None else
            f'<link name="tool"><inertial><mass value="{fixed[0]}"/><inertia {fixed[1]}/>'
            "</inertial></link>")
    parts += [tool, f'<joint name="tool_joint" type="fixed"><parent link="{parent}"/>'
              '<child link="tool"/><origin xyz="0.5 0 0"/></joint>', "</robot>", ""]
    return "\n".join(parts)


def _refused(tmp_path, text):
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    with pytest.raises(RobotError) as err:
        urdf_arm("", path, "tool")
    assert err.value.key == "robot.urdf" and "\n" not in str(err.value)
    return str(err.value)


@pytest.mark.parametrize("links, fixed, words", [
    ([(1, INERTIA), ("nan", INERTIA)], None, "mass [nan] is not a float; Could not parse "
                                             "inertial element for Link [l1]"),
    ([(1, INERTIA), (0, INERTIA)], None, "link 'l1': mass 0 with a rotational inertia"),
    ([(1, INERTIA), (-1, INERTIA)], None, "link 'l1': mass -1 kg, below 0"),
    ([(1, INERTIA), (1, 'ixx="-0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"')], None,
     "link 'l1': inertia not positive semi-definite"),
    ([(1, INERTIA), (1, 'ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.05"')], None,
     "link 'l1': principal moments 0.01, 0.01, 0.05 kg·m² break the triangle inequality"),
    ([(1, INERTIA), (1, INERTIA)], (-1, NONE), "link 'tool': mass -1 kg, below 0"),
    # a massless last link: its joint moves nothing, M(q) is singular
    ([(1, INERTIA), (0, NONE)], None, "the mass matrix at q = 0 is singular (smallest "
                                      "eigenvalue 0): joint 'j1' moves no inertia"),
], ids=["nan", "zero", "negative", "indefinite", "triangle", "negative fixed", "massless end"])
def test_inertial_data_that_are_not_physical_are_refused(tmp_path, links, fixed, words):
    assert words in _refused(tmp_path, arm(links, fixed))


def test_massless_fixed_and_dummy_links_are_legal(tmp_path):
    path = tmp_path / "arm.urdf"
    # a massless dummy link between two joints (the next link still gives j1 inertia) and a
    # massless fixed tool link
    path.write_text(arm([(1, INERTIA), (0, NONE), (1, INERTIA)], (0, NONE)))
    model, frame = urdf_arm("", path, "tool")
    assert model.nv == 3 and frame == "tool"


def test_the_shipped_panda_file_loads_as_robot_urdf_with_its_fingers_locked(tmp_path):
    path = tmp_path / "panda.urdf"
    shutil.copy(robot_file("panda"), path)
    model, frame = urdf_arm("", path)
    assert model.nv == 7 and frame == "panda_hand_tcp"
    # an edited copy is any URDF: its prismatic fingers are refused with the way out
    path.write_text(path.read_text().replace("<robot ", "<robot  ", 1))
    with pytest.raises(RobotError, match="is prismatic; only revolute joints .* are "
                                         r"supported \(type fixed locks it\)"):
        urdf_arm("", path, "panda_hand_tcp")
