"""Limits read as meant: a revolute or prismatic joint whose URDF limits are absent, equal or
inverted (the URDF default lower = upper = 0; Bullet's lower="1" upper="-1" for "none") has no
position limit, with a warning naming it, never a zero range pinned by its own stops; and
whitespace before the XML declaration is accepted, as Pinocchio accepts it."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from symse3 import limits
from symse3.robot import Robot, to_mjcf

_LINK = ('<link name="{name}"><inertial><mass value="1"/><origin xyz="0.1 0 0"/><inertia '
         'ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>')


def _joint(name, parent, child, kind, limit):
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0.2 0 0"/><axis xyz="0 0 1"/>{limit}</joint>')


def _urdf(tmp_path, limits_by_joint, lead=""):
    links = ["root", "l1", "l2", "l3", "tip"]
    joints = [_joint(f"j{i}", links[i], links[i + 1], kind, limit)
              for i, (kind, limit) in enumerate(limits_by_joint)]
    text = (f'{lead}<?xml version="1.0"?>\n<robot name="odd">'
            + "".join(_LINK.format(name=n) for n in links) + "".join(joints) + "</robot>")
    path = tmp_path / "odd.urdf"
    path.write_text(text)
    return path


CASES = [("revolute", '<limit effort="10" velocity="2"/>'),                      # absent
         ("revolute", '<limit lower="0" upper="0" effort="10" velocity="2"/>'),  # equal
         ("prismatic", '<limit lower="1" upper="-1" effort="10" velocity="2"/>'),  # inverted
         ("revolute", '<limit lower="-1" upper="2" effort="10" velocity="2"/>')]  # as it is


def test_absent_equal_or_inverted_limits_are_no_limits(tmp_path):
    path = _urdf(tmp_path, CASES, lead="\n  \n")  # whitespace before <?xml
    with pytest.warns(UserWarning, match="read as no limit") as record:
        robot = Robot.from_urdf(path, "tip")
    named = " ".join(str(w.message) for w in record)
    assert all(f"'j{i}'" in named for i in range(3)) and "'j3'" not in named
    assert np.all(np.isinf(robot.lower[:3])) and np.all(np.isinf(robot.upper[:3]))
    assert (robot.lower[3], robot.upper[3]) == (-1.0, 2.0)
    q = np.array([0.2, -0.3, 0.4, 0.5])
    stiff = np.full(4, 1e5)
    assert np.all(limits.stop_torque(q, np.zeros(4), robot.lower, robot.upper, stiff,
                                     stiff) == 0.0)
    assert robot.random_configurations(5, rng=0).shape == (5, 4)
    model = mujoco.MjModel.from_xml_string(to_mjcf(robot))  # no range="0 0" for MuJoCo to refuse
    assert list(model.jnt_limited) == [0, 0, 0, 1]
