"""An MJCF file as MuJoCo compiles it, turned into a Pinocchio model for ``Robot.from_mjcf``.

MuJoCo compiles the file (its ``<include>``, defaults, ``<compiler angle>``, ``meshdir`` and the
inertias it infers from geoms are resolved as MuJoCo means them). The Pinocchio model is built
from that compiled model, body by body, not by Pinocchio's own MJCF parser (which reads only the
first body of ``<worldbody>`` and shifts the limits of a joint with a ``ref``), so that it is
MuJoCo's model exactly: kinematics, inertias, limits that are enforced (``limited``), armature,
damping, frictionloss, the actuators' force limits and the gravity of ``<option>``. ``tree.py``
then reduces it to the chain to the tip, as for a URDF.

MuJoCo's joint semantics, and how they are written in Pinocchio. A body's pose in the file is at
``qpos = ref`` (``qpos0``); its joints, in order, each turn (hinge) or slide about an axis
through an anchor fixed in the body: ``pose = P J1(q1) J2(q2) ...`` with ``Ji = Tr(ai) A(qi -
refi) Tr(-ai)``. Each joint is one Pinocchio joint of placement ``Tr(a_(i-1))^-1 Tr(ai)
A(-refi)`` (the first also after the body's placement ``P``), a body with several joints a chain
of such joints with the body's inertia on the last, and a body without a joint is welded to its
parent. A joint coordinate is therefore MuJoCo's ``qpos`` of the joint. A joint equality
``q1 - ref1 = c0 + c1 (q2 - ref2)`` is the mimic relation ``q1 = c1 q2 + (ref1 + c0 - c1 ref2)``.

A free or ball joint is kept in the model (an object of the scene, say, locked off the path to
the tip, where it does not matter) but refused on the path to the tip; a nonlinear joint
equality is refused; other equality constraints (connect, weld, tendon) close loops that a tree
does not have and are ignored with a warning naming them.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

__all__ = ["MjcfJoint", "MjcfTree", "model", "read", "robot_file"]

_TYPES = {0: "free", 1: "ball", 2: "prismatic", 3: "revolute"}   # mjtJoint
_FLOATING = ("a floating base is not in the scope of symse3 (its controllers are for robots "
             "fixed at their root or on a holonomic planar base): use base='planar' for a "
             "mobile base on the floor, or remove the <freejoint> of body {body!r}")
_BALL = ("a ball joint, which symse3 does not model on the chain (one coordinate per joint): "
         "write it as three hinges in nested bodies")


@dataclass(frozen=True)
class MjcfJoint:
    """One joint: its type (revolute, continuous: a hinge without limits, prismatic, free or
    ball) and mimic relation (master or None for a constant, multiplier, offset)."""

    name: str
    type: str
    mimic: tuple[str | None, float, float] | None


@dataclass(frozen=True)
class MjcfTree:
    """MuJoCo's compiled model of the file, its joints by name, and the joints that may not be
    on the chain (name -> reason)."""

    name: str
    path: Path
    mj: object = field(repr=False)
    joints: dict[str, MjcfJoint]
    refused: dict[str, str]
    planar_root = None

    @property
    def moving(self) -> list[str]:
        """Names of the hinge and slide joints."""
        return [n for n, j in self.joints.items() if j.type not in ("free", "ball")]


def robot_file(path) -> Path:
    """The MJCF file at ``path``, or the robot's file of a MuJoCo Menagerie folder (the one
    ``.xml`` that is not a ``scene*`` or ``mjx_*`` variant); ValueError naming the candidates
    when there is none or more than one."""
    path = Path(path).expanduser()
    if path.is_file():
        return path
    if not path.is_dir():
        raise ValueError(f"MJCF file not found: {path}")
    found = sorted(p for p in path.glob("*.xml")
                   if not p.name.startswith(("scene", "mjx_")))
    if len(found) != 1:
        listing = ", ".join(p.name for p in found) or "no robot .xml file"
        raise ValueError(f"{path}: expected one robot MJCF file in the folder (Menagerie's "
                         f"layout: <robot>.xml beside scene.xml), found {listing}; pass the "
                         "file itself")
    return found[0]


def _mujoco():
    import mujoco  # noqa: PLC0415 (a default dependency, imported where used)

    return mujoco


def _compiled(path: Path):
    try:
        return _mujoco().MjModel.from_xml_path(str(path))
    except Exception as err:  # MuJoCo raises ValueError, or its own error for some files
        raise ValueError(f"could not compile MJCF {path} with MuJoCo: "
                         f"{' '.join(str(err).split())}") from err


def _name(m, kind: str, i: int) -> str:
    """The element's name; an unnamed joint is named after its body (``<body>_joint``, then
    ``_joint2`` ...), another unnamed element after its index."""
    mujoco = _mujoco()
    obj = {"joint": mujoco.mjtObj.mjOBJ_JOINT, "body": mujoco.mjtObj.mjOBJ_BODY,
           "site": mujoco.mjtObj.mjOBJ_SITE}[kind]
    name = mujoco.mj_id2name(m, obj, i)
    if name:
        return name
    if kind != "joint":
        return f"{kind}#{i}"
    b = int(m.jnt_bodyid[i])
    k = i - int(m.body_jntadr[b])
    return f"{_name(m, 'body', b)}_joint{k + 1 if k else ''}"


def _joints(m) -> tuple[dict[str, MjcfJoint], dict[str, str]]:
    """The joints in file order, and the reasons a free or ball joint cannot be on the chain."""
    joints, refused = {}, {}
    for i in range(m.njnt):
        name, kind = _name(m, "joint", i), _TYPES[int(m.jnt_type[i])]
        if name in joints:
            raise ValueError(f"MJCF joint name {name!r} is used twice")
        if kind == "free":
            refused[name] = (f"MJCF joint {name!r} is free: "
                             + _FLOATING.format(body=_name(m, "body", int(m.jnt_bodyid[i]))))
        elif kind == "ball":
            refused[name] = f"MJCF joint {name!r} is {_BALL}"
        elif kind == "revolute" and not m.jnt_limited[i]:
            kind = "continuous"
        joints[name] = MjcfJoint(name, kind, None)
    return joints, refused


def _equalities(m, joints: dict[str, MjcfJoint]) -> dict[str, MjcfJoint]:
    """Joint equalities as mimic relations; other active equalities ignored with a warning."""
    mujoco, ignored = _mujoco(), []
    ref = m.qpos0[m.jnt_qposadr]   # per joint (the first coordinate of a free or ball joint)
    for e in range(m.neq):
        if not m.eq_active0[e]:
            continue
        if m.eq_type[e] != mujoco.mjtEq.mjEQ_JOINT:
            ignored.append(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_EQUALITY, e) or f"#{e}")
            continue
        i1, i2 = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
        slave, coef = _name(m, "joint", i1), np.asarray(m.eq_data[e, :5], dtype=float)
        if np.any(coef[2:] != 0):
            raise ValueError(f"MJCF joint equality on {slave!r} is a polynomial of degree > 1 "
                             f"(polycoef {coef.tolist()}): symse3 models linear mimic joints")
        master = None if i2 < 0 else _name(m, "joint", i2)
        k, x0 = (float(coef[1]), float(ref[i2])) if master else (0.0, 0.0)
        joints[slave] = MjcfJoint(slave, joints[slave].type,
                                  (master, k, float(ref[i1]) + float(coef[0]) - k * x0))
    if ignored:
        warnings.warn(f"MJCF equality constraints {', '.join(ignored)} (connect, weld or "
                      "tendon) close kinematic loops, which symse3 does not model: ignored",
                      UserWarning, stacklevel=4)
    return joints


def read(path) -> MjcfTree:
    """The tree of the MJCF file (or Menagerie folder) at ``path`` (module docstring);
    ValueError, naming the way out, for a file symse3 cannot model."""
    path = robot_file(path)
    m = _compiled(path)
    joints, refused = _joints(m)
    joints = _equalities(m, joints)
    name = _mujoco().mj_id2name(m, _mujoco().mjtObj.mjOBJ_MODEL, 0) or path.stem
    return MjcfTree(name if name != "MuJoCo Model" else path.stem, path, m, joints, refused)


# ------------------------------------------------------------------------- the Pinocchio model


def _se3(pos, quat=(1.0, 0.0, 0.0, 0.0)) -> pin.SE3:
    w, x, y, z = (float(v) for v in quat)
    return pin.SE3(pin.Quaternion(w, x, y, z).normalized().matrix(),
                   np.asarray(pos, dtype=float).copy())


def _pin_joint(kind: str, axis: np.ndarray):
    if kind == "free":
        return pin.JointModelFreeFlyer()
    if kind == "ball":
        return pin.JointModelSpherical()
    if kind == "prismatic":
        return pin.JointModelPrismaticUnaligned(axis)
    return pin.JointModelRevoluteUnaligned(axis)


def _effort(m, i: int) -> float:
    """Joint i's force limit: its ``actuatorfrcrange``, else that of the one actuator driving
    it (``forcerange`` times its gear); inf where none is given."""
    mujoco, limit = _mujoco(), np.inf
    if m.jnt_actfrclimited[i]:
        limit = float(np.max(np.abs(m.jnt_actfrcrange[i])))
    drives = [a for a in range(m.nu) if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
              and m.actuator_trnid[a, 0] == i]
    if len(drives) == 1 and m.actuator_forcelimited[drives[0]]:
        a = drives[0]
        limit = min(limit, float(np.max(np.abs(m.actuator_forcerange[a])))
                    * abs(float(m.actuator_gear[a, 0])))
    return limit


def _add_joint(out: pin.Model, m, i: int, parent: int, placement: pin.SE3, kind: str) -> int:
    """Joint i of the MuJoCo model as a Pinocchio joint, with its limits and drive data."""
    axis = np.asarray(m.jnt_axis[i], dtype=float)
    lo, hi = (m.jnt_range[i] if m.jnt_limited[i] and kind in ("revolute", "prismatic")
              else (-np.inf, np.inf))
    jmodel = _pin_joint(kind, axis)
    one = np.ones(jmodel.nv)
    jid = out.addJoint(parent, jmodel, placement, _name(m, "joint", i),
                       _effort(m, i) * one, np.inf * one,
                       np.full(jmodel.nq, -np.inf) if jmodel.nq > 1 else np.array([lo]),
                       np.full(jmodel.nq, np.inf) if jmodel.nq > 1 else np.array([hi]))
    v = slice(out.joints[jid].idx_v, out.joints[jid].idx_v + jmodel.nv)
    d = slice(int(m.jnt_dofadr[i]), int(m.jnt_dofadr[i]) + jmodel.nv)
    for attribute, values in (("armature", m.dof_armature), ("damping", m.dof_damping),
                              ("friction", m.dof_frictionloss)):
        column = np.array(getattr(out, attribute), dtype=float)   # Pinocchio's copy
        column[v] = values[d]
        setattr(out, attribute, column)
    return jid


def _reference_motion(m, i: int, kind: str) -> pin.SE3:
    """``A(-ref)`` of a hinge or slide (the file's pose is at q = ref); identity otherwise."""
    ref = float(m.qpos0[m.jnt_qposadr[i]])
    axis = np.asarray(m.jnt_axis[i], dtype=float)
    if kind in ("revolute", "continuous"):
        return pin.SE3(pin.exp3(-ref * axis), np.zeros(3))
    if kind == "prismatic":
        return pin.SE3(np.eye(3), -ref * axis)
    return pin.SE3.Identity()


def _add_body(out: pin.Model, tree: MjcfTree, b: int, frame_of: dict) -> None:
    """Body b: its joints (in order), its inertia, its body frame and its sites."""
    m = tree.mj
    parent_joint, parent_frame, parent_pose = frame_of[int(m.body_parentid[b])]
    pose = parent_pose * _se3(m.body_pos[b], m.body_quat[b])   # in the parent joint's frame
    joint, frame = parent_joint, parent_frame
    first, count = int(m.body_jntadr[b]), int(m.body_jntnum[b])
    for i in range(first, first + count):
        kind = tree.joints[_name(m, "joint", i)].type
        anchor = pin.SE3(np.eye(3), np.asarray(m.jnt_pos[i], dtype=float).copy())
        if kind == "free":   # qpos is the body's pose in the world
            pose, anchor = pin.SE3.Identity(), pin.SE3.Identity()
        joint = _add_joint(out, m, i, joint, pose * anchor * _reference_motion(m, i, kind),
                           kind)
        frame = out.addJointFrame(joint, frame)
        pose = anchor.inverse()                                  # the body in this joint's frame
    name = _name(m, "body", b)
    inertia = pin.Inertia(float(m.body_mass[b]), np.zeros(3),
                          np.diag(np.asarray(m.body_inertia[b], dtype=float)))
    out.appendBodyToJoint(joint, inertia, pose * _se3(m.body_ipos[b], m.body_iquat[b]))
    frame = out.addFrame(pin.Frame(name, joint, frame, pose, pin.FrameType.BODY))
    for s in range(m.nsite):
        if m.site_bodyid[s] == b:
            out.addFrame(pin.Frame(_name(m, "site", s), joint, frame,
                                   pose * _se3(m.site_pos[s], m.site_quat[s]),
                                   pin.FrameType.OP_FRAME))
    frame_of[b] = (joint, frame, pose)


def model(tree: MjcfTree, root_joint=None, root_name: str = "base") -> pin.Model:
    """The Pinocchio model of MuJoCo's compiled model (module docstring), with ``root_joint``
    (the planar base) under the world's bodies if given."""
    m, out = tree.mj, pin.Model()
    out.name = tree.name
    root = 0
    frame = 0
    if root_joint is not None:
        root = out.addJoint(0, root_joint, pin.SE3.Identity(), root_name)
        frame = out.addJointFrame(root, 0)
    frame_of = {0: (root, frame, pin.SE3.Identity())}
    for b in range(1, m.nbody):   # MuJoCo orders bodies parents first
        _add_body(out, tree, b, frame_of)
    out.gravity = pin.Motion(np.array(m.opt.gravity, dtype=float), np.zeros(3))
    return out
