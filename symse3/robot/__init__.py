"""Robot models with symbolic kinematics and dynamics (paper Sections 5 and 6).

``Robot.from_urdf(path, tip_frame)`` loads a URDF through Pinocchio as its chain from the root
to the tip (a tree's other joints locked; ``base="planar"`` adds a holonomic base),
``Robot.from_mjcf(path, tip_frame)`` an MJCF file or MuJoCo Menagerie folder the same way;
:func:`mobile_manipulator` returns the shipped Puma 560 on a Nomad XR4000 base (docs/robot.md);
:func:`to_mjcf` writes any of them as a MuJoCo model.
"""

from __future__ import annotations

import functools

from symse3.robot import parameters
from symse3.robot.build_urdf import URDF_PATH
from symse3.robot.mjcf import to_mjcf
from symse3.robot.model import Robot

__all__ = ["Robot", "mobile_manipulator", "URDF_PATH", "parameters", "to_mjcf"]


@functools.cache
def _mobile_manipulator(gravity: tuple[float, float, float], friction: bool) -> Robot:
    robot = Robot.from_urdf(URDF_PATH, parameters.TIP_FRAME, armature=parameters.ARMATURE,
                            gravity=gravity)
    if not friction:
        return robot
    base = (0.0,) * 3
    return robot.with_friction(base + parameters.PUMA560_DAMPING,
                               base + parameters.PUMA560_FRICTION)


def mobile_manipulator(gravity=(0.0, 0.0, -9.81), friction: bool = False) -> Robot:
    """The Puma 560 on the Nomad XR4000 holonomic base (paper Section 5), tip frame ``"ee"``.

    Joints: base_x, base_y (prismatic), base_yaw, puma_joint1..6 (revolute); armature
    ``parameters.ARMATURE``. The same object is returned for the same arguments, so its
    casadi.Functions are built once. ``friction``: Corke's joint friction on the arm
    (``parameters.PUMA560_DAMPING``, ``PUMA560_FRICTION``; the base has none); the paper's
    setting is frictionless (the default).
    """
    return _mobile_manipulator(tuple(float(v) for v in gravity), bool(friction))
