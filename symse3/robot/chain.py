"""A serial kinematic chain as constant data, read from a Pinocchio model.

Pinocchio parses the URDF and merges fixed joints (model separated from computation, as in
Pinocchio); this module copies the constants the symbolic algorithms (``algorithms.py``) need into
plain numpy arrays in our conventions: twists and spatial inertias in (omega, v) order
(docs/conventions.md), poses as 4x4 matrices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from symse3 import se3

__all__ = ["Joint", "Chain", "chain_from_pin", "frame_placement"]

# Pinocchio joint types (shortname) that are one revolute or prismatic degree of freedom.
# The RUB* ("revolute unbounded", URDF "continuous") joints have nq = 2 (cos, sin) in Pinocchio.
_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_CONTINUOUS = {"JointModelRUBX", "JointModelRUBY", "JointModelRUBZ",
               "JointModelRevoluteUnboundedUnaligned"}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}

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

    @property
    def screw(self) -> np.ndarray:
        zero = np.zeros(3)
        return np.concatenate([self.axis, zero] if self.kind == "revolute" else [zero, self.axis])


@dataclass(frozen=True)
class Chain:
    """A serial chain: joints from the root outwards, the tip frame, gravity (world frame)."""

    name: str
    joints: tuple[Joint, ...]
    tip_joint: int  # index into joints of the joint carrying the tip frame; -1 = the root
    tip_placement: np.ndarray  # tip frame in that joint's frame
    gravity: np.ndarray

    @property
    def n(self) -> int:
        return len(self.joints)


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
                     "and fixed joints)")


def _axis(jmodel, kind: str) -> np.ndarray:
    """The joint axis from Pinocchio's motion subspace S (v, omega order) at the neutral point."""
    jdata = jmodel.createData()
    q0 = np.array([1.0, 0.0]) if jmodel.nq == 2 else np.zeros(1)
    jmodel.calc(jdata, q0)
    S = se3.from_pin(np.asarray(jdata.S).reshape(6))
    axis = S[:3] if kind == "revolute" else S[3:]
    return _snap(axis / np.linalg.norm(axis))


def chain_from_pin(model: pin.Model, tip_frame: str, armature=None, name: str = "robot") -> Chain:
    """The serial chain of a Pinocchio model, ending at the frame ``tip_frame``.

    Raises ValueError if the moving joints do not form one serial chain, if a joint type is not
    supported, or if ``tip_frame`` is not a frame of the model.
    """
    for i in range(1, model.njoints):
        if model.parents[i] != i - 1:
            raise ValueError(
                f"not a serial chain: joint {model.names[i]!r} hangs from "
                f"{model.names[model.parents[i]]!r}, not from {model.names[i - 1]!r} "
                "(branching robots are not supported)")
    tip_joint, tip_placement = frame_placement(model, tip_frame)
    nv = model.nv
    if armature is None:
        armature = np.asarray(model.armature, dtype=float)
    armature = np.asarray(armature, dtype=float).reshape(-1)
    if armature.shape != (nv,) or not np.all(np.isfinite(armature)) or np.any(armature < 0):
        raise ValueError(f"armature: expected {nv} finite non-negative numbers, got {armature}")
    joints = []
    for i in range(1, model.njoints):
        jmodel = model.joints[i]
        kind, continuous = _joint_kind(jmodel)
        iq, iv = jmodel.idx_q, jmodel.idx_v
        Y = model.inertias[i]
        inertia = se3.operator_from_pin(np.asarray(Y.matrix()))
        lower, upper = ((-np.inf, np.inf) if continuous
                        else (model.lowerPositionLimit[iq], model.upperPositionLimit[iq]))
        joints.append(Joint(
            name=model.names[i], kind=kind, continuous=continuous, axis=_axis(jmodel, kind),
            placement=_pose(model.jointPlacements[i]), inertia=_snap_relative(inertia),
            mass=float(Y.mass), com=np.asarray(Y.lever, dtype=float).copy(),
            armature=float(armature[iv]), lower=float(lower), upper=float(upper),
            velocity_limit=float(model.velocityLimit[iv]),
            effort_limit=float(model.effortLimit[iv])))
    g = np.asarray(model.gravity.linear, dtype=float).copy()
    return Chain(name=name, joints=tuple(joints), tip_joint=tip_joint, tip_placement=tip_placement,
                 gravity=g)


def frame_placement(model: pin.Model, frame: str) -> tuple[int, np.ndarray]:
    """The index (into ``Chain.joints``; -1 = the root) of the joint carrying a frame of the
    model, and the frame's placement in that joint's frame. ValueError for an unknown name."""
    if not model.existFrame(frame):
        names = [f.name for f in model.frames][1:]
        listed = ", ".join(names[:12]) + (", ..." if len(names) > 12 else "")
        raise ValueError(f"unknown frame {frame!r}; the model's frames are: {listed}")
    f = model.frames[model.getFrameId(frame)]
    return int(f.parentJoint) - 1, _pose(f.placement)
