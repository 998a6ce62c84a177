"""The parameters of the Puma 560 on a Nomad XR4000 base: the one place where the numbers live.

The shipped URDF (``data/mobile_manipulator.urdf``) is generated from this module by
``python -m symse3.robot.build_urdf``; the armature, which URDF cannot carry, is read from here by
:func:`symse3.robot.mobile_manipulator`.

Sources (``shared/reference/mobile-manipulator-parameters.md``):

* Puma 560 arm: Peter Corke's Robotics Toolbox for Python 1.5.0,
  ``roboticstoolbox/models/DH/Puma560.py`` (standard Denavit-Hartenberg, after Corke &
  Armstrong-Helouvry, "A search for consensus among model parameters reported for the PUMA 560
  robot", ICRA 1994, adjusted to agree with Armstrong, Khatib & Burdick 1986). Kinematics, joint
  zero positions and positive directions, masses, centres of mass (in DH frame j), inertias about
  the COM (products of inertia zero), motor inertias Jm, gear ratios G and joint limits.
* Nomad XR4000 base: no public specification was found. Every base number below is an
  ASSUMPTION (named ``BASE_*``), as are all velocity and effort limits (``*_LIMIT``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

__all__ = ["DHLink", "PUMA560", "PUMA560_CORKE", "LINK1_CORRECTION", "LINK3_CORRECTION",
           "PUMA560_ARMATURE", "PUMA560_MOTOR_FRICTION", "PUMA560_DAMPING", "PUMA560_FRICTION",
           "PUMA560_CONFIGURATIONS", "BASE_MASS",
           "BASE_RADIUS", "BASE_HEIGHT", "BASE_DECK_HEIGHT", "BASE_ARMATURE", "BASE_XY_LIMIT",
           "BASE_YAW_LIMIT", "BASE_VELOCITY_LIMIT", "BASE_EFFORT_LIMIT", "ARM_VELOCITY_LIMIT",
           "ARM_EFFORT_LIMIT", "ARMATURE", "JOINT_NAMES", "TIP_FRAME"]


@dataclass(frozen=True)
class DHLink:
    """One row of a standard-DH table: ``T_j = Rz(theta_j) Tz(d) Tx(a) Rx(alpha)``.

    ``com`` is the centre of mass in DH frame j, ``inertia`` the principal moments (Ixx, Iyy, Izz)
    about the COM along the axes of frame j, ``jm`` the motor inertia (kg m^2, motor side), ``gear``
    the gear ratio G, ``limits_deg`` the joint range in degrees.
    """

    d: float
    a: float
    alpha: float
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float]
    jm: float
    gear: float
    limits_deg: tuple[float, float]

    @property
    def armature(self) -> float:
        """Reflected motor inertia ``Jm G^2`` at the joint (kg m^2)."""
        return self.jm * self.gear**2


_PI2 = math.pi / 2

#: Corke's standard-DH Puma 560 (Robotics Toolbox for Python 1.5.0), as published. Link 1's
#: pedestal height d1 = 0.6718 m (mounting surface to shoulder axis) is in the DH table, as Corke
#: has it; link 1's mass is 0 because Armstrong et al. give none (only Iyy = 0.35 about the
#: joint-1 axis). Two of these inertias are no rigid body's: see PUMA560 below.
PUMA560_CORKE = (
    DHLink(0.6718, 0.0, +_PI2, 0.0, (0.0, 0.0, 0.0), (0.0, 0.35, 0.0),
           200e-6, -62.6111, (-160.0, 160.0)),
    DHLink(0.0, 0.4318, 0.0, 17.4, (-0.3638, 0.006, 0.2275), (0.13, 0.524, 0.539),
           200e-6, 107.815, (-45.0, 225.0)),
    DHLink(0.15005, 0.0203, -_PI2, 4.8, (-0.0203, -0.0141, 0.070), (0.066, 0.086, 0.0125),
           200e-6, -53.7063, (-225.0, 45.0)),
    DHLink(0.4318, 0.0, +_PI2, 0.82, (0.0, 0.019, 0.0), (1.8e-3, 1.3e-3, 1.8e-3),
           33e-6, 76.0364, (-110.0, 170.0)),
    DHLink(0.0, 0.0, -_PI2, 0.34, (0.0, 0.0, 0.0), (0.3e-3, 0.4e-3, 0.3e-3),
           33e-6, 71.923, (-100.0, 100.0)),
    DHLink(0.0, 0.0, 0.0, 0.09, (0.0, 0.0, 0.032), (0.15e-3, 0.15e-3, 0.04e-3),
           33e-6, 76.686, (-266.0, 266.0)),
)

# --- Physical corrections of Corke's table (docs/robot.md#physical-corrections-of-corkes-table)
#: Link 1: mass 0 with principal moments (0, 0.35, 0) is no rigid body (a body with inertia has
#: mass; MuJoCo refuses it). Corrected to a 1 g point on the joint-1 axis with moments
#: (0.175, 0.35, 0.175), the smallest that make a rigid body with Iyy = 0.35 (a thin disc). Link 1
#: only ever turns about that axis (base yaw and joint 1 are coaxial) and its COM is on it, so
#: the moments about the other axes never enter the dynamics; the 1 g adds 1e-3 kg to the base's
#: translational inertia (173 kg), nothing else.
LINK1_CORRECTION = dict(mass=1e-3, inertia=(0.175, 0.35, 0.175))
#: Link 3: the moments (0.066, 0.086, 0.0125) violate the triangle inequality
#: (0.066 + 0.0125 < 0.086). Corrected to the closest (Euclidean) moments that satisfy it, each
#: moved by 0.0025 kg m^2: (0.0685, 0.0835, 0.015), on the boundary Ixx + Izz = Iyy.
LINK3_CORRECTION = dict(inertia=(0.0685, 0.0835, 0.015))

#: The arm of the shipped model: Corke's table with the two corrections above.
PUMA560 = (replace(PUMA560_CORKE[0], **LINK1_CORRECTION), PUMA560_CORKE[1],
           replace(PUMA560_CORKE[2], **LINK3_CORRECTION), *PUMA560_CORKE[3:])

#: Reflected motor inertia Jm G^2 of the six arm joints: (0.784, 2.325, 0.577, 0.191, 0.171,
#: 0.194) kg m^2 rounded. Without it the wrist accelerations reach about 1e5 rad/s^2.
PUMA560_ARMATURE = tuple(link.armature for link in PUMA560)

#: Corke's motor-side friction of the six arm joints (same file): viscous B (N m s/rad) and
#: Coulomb Tc for positive and negative motion (N m), measured at the motor.
PUMA560_MOTOR_FRICTION = (
    (1.48e-3, (0.395, -0.435)), (0.817e-3, (0.126, -0.071)), (1.38e-3, (0.132, -0.105)),
    (71.2e-6, (11.2e-3, -16.9e-3)), (82.6e-6, (9.26e-3, -14.5e-3)),
    (36.7e-6, (3.96e-3, -10.5e-3)))
#: At the joints: damping ``B G^2`` (5.80, 9.50, 3.98, 0.412, 0.427, 0.216 N m s/rad) and a
#: symmetric Coulomb friction ``|G| (|Tc+| + |Tc-|) / 2`` (26.0, 10.6, 6.36, 1.07, 0.854,
#: 0.554 N m: our model has one magnitude per joint, the mean of Corke's two directions).
PUMA560_DAMPING = tuple(B * link.gear**2 for (B, _), link in zip(PUMA560_MOTOR_FRICTION,
                                                                   PUMA560_CORKE, strict=True))
PUMA560_FRICTION = tuple(abs(link.gear) * (abs(tc[0]) + abs(tc[1])) / 2
                         for (_, tc), link in zip(PUMA560_MOTOR_FRICTION, PUMA560_CORKE,
                                                  strict=True))

#: Corke's named arm configurations (rad): zero ('L' shape), ready (arm up), stretched, nominal.
PUMA560_CONFIGURATIONS = {
    "qz": (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    "qr": (0.0, _PI2, -_PI2, 0.0, 0.0, 0.0),
    "qs": (0.0, 0.0, -_PI2, 0.0, 0.0, 0.0),
    "qn": (0.0, math.pi / 4, math.pi, 0.0, math.pi / 4, 0.0),
}

# --- Nomad XR4000 base: ASSUMPTIONS (no public specification found) -----------------------------
#: Base mass (kg), modelled as a solid cylinder of this radius and height (m), standing on the
#: floor: COM at half the height, Izz = m r^2 / 2, Ixx = Iyy = m (3 r^2 + h^2) / 12.
BASE_MASS = 150.0
BASE_RADIUS = 0.3
BASE_HEIGHT = 0.6
#: The arm's DH frame 0 (its mounting surface) sits on the deck, on the base's rotation axis
#: (coaxial with arm joint 1, as in the paper).
BASE_DECK_HEIGHT = 0.6
#: No reflected drive inertia is modelled on the base joints (the 150 kg body dominates).
BASE_ARMATURE = (0.0, 0.0, 0.0)
#: Base position range (m) and yaw range (rad): wide enough never to bind in the paper's motions.
BASE_XY_LIMIT = 10.0
BASE_YAW_LIMIT = 2 * math.pi
#: Base speed limits (m/s, m/s, rad/s) and effort limits (N, N, N m): assumed.
BASE_VELOCITY_LIMIT = (1.0, 1.0, 2.0)
BASE_EFFORT_LIMIT = (1000.0, 1000.0, 300.0)

# --- Arm speed and torque limits: ASSUMPTIONS ----------------------------------------------------
#: Corke's model has no speed or torque limits. Assumed joint speed limits (rad/s) of the order of
#: the Puma 560's and joint torque limits (N m) well above the static gravity torques of the model
#: (at most about 46 N m, at joint 2; checked in tests/test_robot.py).
ARM_VELOCITY_LIMIT = (2.5, 2.5, 2.5, 5.0, 5.0, 5.0)
ARM_EFFORT_LIMIT = (100.0, 200.0, 100.0, 25.0, 25.0, 25.0)

#: Joint order of the mobile manipulator: base x, base y, base yaw, then the Puma's six joints.
JOINT_NAMES = ("base_x", "base_y", "base_yaw") + tuple(f"puma_joint{j}" for j in range(1, 7))
#: Armature of all nine joints, in joint order.
ARMATURE = BASE_ARMATURE + PUMA560_ARMATURE
#: The end-effector frame: at the Puma's flange (DH frame 6), identity tool transform.
TIP_FRAME = "ee"
