"""A serial kinematic chain as constant data, read from a Pinocchio model.

Pinocchio parses the URDF, merges fixed joints and locked subtrees (``tree.py``; model separated
from computation, as in Pinocchio); this module copies the constants the symbolic algorithms
(``algorithms.py``) need into plain numpy arrays in our conventions: twists and spatial inertias
in (omega, v) order, poses as 4x4 matrices. The planar base (a composite Pinocchio joint PX, PY,
RZ) becomes three joints of the chain, the base body the last of them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from symse3 import se3
from symse3.robot.tree import PLANAR_BASE, frame_id

__all__ = ["Joint", "Chain", "chain_from_pin", "frame_placement"]

# Pinocchio joint types (shortname) that are one revolute or prismatic degree of freedom.
# The RUB* ("revolute unbounded", URDF "continuous") joints have nq = 2 (cos, sin) in Pinocchio.
_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_CONTINUOUS = {"JointModelRUBX", "JointModelRUBY", "JointModelRUBZ",
               "JointModelRevoluteUnboundedUnaligned"}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}

# Pinocchio writes "no limit" as the largest double.
_NO_LIMIT = 1e300

# Placement entries this close to 0 are set to exactly 0: a URDF roll of pi/2 gives
# cos = 6e-17 where the model means 0, and exact zeros keep the generated code sparse.
_ZERO_SNAP = 1e-14


@dataclass(frozen=True)
class Joint:
    """One joint of the chain and the rigid body it moves.

    ``placement`` is the joint frame in the parent joint's frame at q = 0, ``axis`` the unit axis
    in the joint frame, ``screw`` the joint's twist (omega, v) per unit speed, ``inertia`` the
    6x6 spatial inertia of the body (with the fixed links merged into it) about the joint frame in
    (omega, v) order, ``mass`` and ``com`` its mass and centre of mass (joint frame).
    """

    name: str
    kind: str  # "revolute" or "prismatic"
    continuous: bool  # Pinocchio represents it by (cos q, sin q)
    axis: np.ndarray
    placement: np.ndarray
    inertia: np.ndarray
    mass: float
    com: np.ndarray
    armature: float
    lower: float
    upper: float
    velocity_limit: float
    effort_limit: float
    damping: float = 0.0    # viscous joint damping b (N m s/rad or N s/m)
    friction: float = 0.0   # Coulomb joint friction Tc (N m or N)

    @property
    def screw(self) -> np.ndarray:
        zero = np.zeros(3)
        return np.concatenate([self.axis, zero] if self.kind == "revolute" else [zero, self.axis])


@dataclass(frozen=True)
class Chain:
    """A serial chain: joints from the root outwards, the tip frame, gravity (world frame).

    ``body_of`` maps a Pinocchio joint id of the model to the index in ``joints`` of the body it
    moves (-1: the root), for frames (a composite base is three joints of the chain).
    """

    name: str
    joints: tuple[Joint, ...]
    tip_joint: int  # index into joints of the joint carrying the tip frame; -1 = the root
    tip_placement: np.ndarray  # tip frame in that joint's frame
    gravity: np.ndarray
    body_of: tuple[int, ...]

    @property
    def n(self) -> int:
        return len(self.joints)

    def with_armature(self, armature) -> Chain:
        """The same chain with another armature per joint; ValueError if not n finite values
        >= 0."""
        a = _checked_armature(armature, self.n)
        joints = [dataclasses.replace(j, armature=float(v)) for j, v in zip(self.joints, a,
                                                                              strict=True)]
        return dataclasses.replace(self, joints=tuple(joints))

    def with_friction(self, damping, friction) -> Chain:
        """The same chain with another viscous damping and Coulomb friction per joint;
        ValueError if either is not n finite values >= 0."""
        b = _checked_nonnegative(damping, self.n, "damping")
        c = _checked_nonnegative(friction, self.n, "friction")
        joints = [dataclasses.replace(j, damping=float(bi), friction=float(ci))
                  for j, bi, ci in zip(self.joints, b, c, strict=True)]
        return dataclasses.replace(self, joints=tuple(joints))


def _checked_nonnegative(values, n: int, name: str) -> np.ndarray:
    v = np.asarray(values, dtype=float).reshape(-1)
    if v.shape != (n,) or not np.all(np.isfinite(v)) or np.any(v < 0):
        raise ValueError(f"{name}: expected {n} finite non-negative numbers (one per free "
                         f"joint), got {values!r}")
    return v


def _snap(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a[np.abs(a) < _ZERO_SNAP] = 0.0
    return a


def _snap_relative(a: np.ndarray) -> np.ndarray:
    """Round-off (relative to the largest entry) set to 0, and exactly symmetric."""
    a = np.array(a, dtype=float)
    a[np.abs(a) < _ZERO_SNAP * max(np.max(np.abs(a)), 1e-300)] = 0.0
    return 0.5 * (a + a.T)


def _pose(m: pin.SE3) -> np.ndarray:
    return _snap(m.homogeneous)


def _joint_kind(jmodel) -> tuple[str, bool]:
    name = jmodel.shortname()
    if name in _REVOLUTE:
        return "revolute", False
    if name in _CONTINUOUS:
        return "revolute", True
    if name in _PRISMATIC:
        return "prismatic", False
    raise ValueError(f"unsupported joint type {name} (supported: revolute, continuous, prismatic "
                     "and fixed joints, and a planar base)")


def _axis(jmodel, kind: str) -> np.ndarray:
    """The joint axis from Pinocchio's motion subspace S (v, omega order) at the neutral point."""
    jdata = jmodel.createData()
    q0 = np.array([1.0, 0.0]) if jmodel.nq == 2 else np.zeros(1)
    jmodel.calc(jdata, q0)
    S = se3.from_pin(np.asarray(jdata.S).reshape(6))
    axis = S[:3] if kind == "revolute" else S[3:]
    return _snap(axis / np.linalg.norm(axis))


def _checked_armature(armature, n: int) -> np.ndarray:
    try:
        a = np.asarray(armature, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        a = np.full(0, np.nan)
    if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ValueError(f"armature: expected {n} finite non-negative numbers (one per free "
                         f"joint), got {armature!r}")
    return a


def _limit(x: float) -> float:
    return float(x) if abs(x) < _NO_LIMIT else float(np.copysign(np.inf, x))


def _one_dof_joints(model: pin.Model, i: int) -> list:
    """(joint model, placement, inertia, name, idx_q, idx_v) of each one-degree-of-freedom joint
    of Pinocchio joint i: itself, or base x, y, yaw for the planar base (its body is the yaw's)."""
    jmodel = model.joints[i]
    if jmodel.shortname() != "JointModelComposite":
        return [(jmodel, model.jointPlacements[i], model.inertias[i], model.names[i],
                 jmodel.idx_q, jmodel.idx_v)]
    comp = jmodel.extract()
    if [j.shortname() for j in comp.joints] != ["JointModelPX", "JointModelPY", "JointModelRZ"]:
        raise ValueError(f"joint {model.names[i]!r}: the only composite joint supported is the "
                         "planar base (PX, PY, RZ)")
    out = []
    for k, sub in enumerate(comp.joints):
        placement = comp.jointPlacements[k]
        if k == 0:
            placement = model.jointPlacements[i] * placement
        inertia = model.inertias[i] if k == 2 else pin.Inertia.Zero()
        out.append((sub, placement, inertia, PLANAR_BASE[k], jmodel.idx_q + k, jmodel.idx_v + k))
    return out


def chain_from_pin(model: pin.Model, tip_frame: str, armature=None, name: str = "robot") -> Chain:
    """The serial chain of a Pinocchio model (a reduced model, ``tree.py``), ending at the frame
    ``tip_frame``.

    Raises ValueError if the moving joints do not form one serial chain, if a joint type is not
    supported, or if ``tip_frame`` is not a frame of the model.
    """
    for i in range(1, model.njoints):
        if model.parents[i] != i - 1:
            raise ValueError(
                f"not a serial chain: joint {model.names[i]!r} hangs from "
                f"{model.names[model.parents[i]]!r}, not from {model.names[i - 1]!r}; reduce the "
                "tree to the chain to its tip first (symse3.robot.tree.reduce, Robot.from_urdf)")
    armature = _checked_armature(model.armature if armature is None else armature, model.nv)
    joints, body_of = [], [-1]
    for i in range(1, model.njoints):
        for jmodel, placement, Y, jname, iq, iv in _one_dof_joints(model, i):
            kind, continuous = _joint_kind(jmodel)
            inertia = se3.operator_from_pin(np.asarray(Y.matrix()))
            lower, upper = ((-np.inf, np.inf) if continuous
                            else (model.lowerPositionLimit[iq], model.upperPositionLimit[iq]))
            joints.append(Joint(
                name=jname, kind=kind, continuous=continuous, axis=_axis(jmodel, kind),
                placement=_pose(placement), inertia=_snap_relative(inertia),
                mass=float(Y.mass), com=np.asarray(Y.lever, dtype=float).copy(),
                armature=float(armature[iv]), lower=_limit(lower), upper=_limit(upper),
                velocity_limit=_limit(model.velocityLimit[iv]),
                effort_limit=_limit(model.effortLimit[iv]),
                damping=float(model.damping[iv]), friction=float(model.friction[iv])))
        body_of.append(len(joints) - 1)
    g = np.asarray(model.gravity.linear, dtype=float).copy()
    chain = Chain(name=name, joints=tuple(joints), tip_joint=-1, tip_placement=np.eye(4),
                  gravity=g, body_of=tuple(body_of))
    tip_joint, tip_placement = frame_placement(chain, model, tip_frame)
    return dataclasses.replace(chain, tip_joint=tip_joint, tip_placement=tip_placement)


def frame_placement(chain: Chain, model: pin.Model, frame: str) -> tuple[int, np.ndarray]:
    """The index (into ``chain.joints``; -1 = the root) of the joint carrying a frame of the
    model, and the frame's placement in that joint's frame. ValueError for an unknown name."""
    f = model.frames[frame_id(model, frame)]
    return chain.body_of[int(f.parentJoint)], _pose(f.placement)
