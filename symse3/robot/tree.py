"""A URDF or MJCF tree reduced to the chain from its root to a tip, as Pinocchio's reduced model.

The robot of the paper is one chain, base to gripper (Section 5); the robots people have are
trees (fingers, a head, wheels, a second arm). The model of a tree here is the kinematic path
from the URDF's root to the tip frame; every other moving joint is *locked*: held at a value
(given, or its neutral value: 0 clamped into its limits) and so rigidly part of the link it
hangs from, which carries its subtree's mass and inertia. That is ``pin.buildReducedModel`` of
the full URDF with those joints locked, and that is how it is built. A joint of the path can be
locked too (a torso lift held still). A mimic joint follows its master
(``q = multiplier * q_master + offset``, as ``pin.buildModelFromUrdf(..., mimic=True)``): it is
locked with its master; a mimic joint of a free master would couple two coordinates and is
refused.

``base="planar"`` puts the paper's holonomic base under the URDF's root: base x, base y
(prismatic) and base yaw (revolute about z), one Pinocchio composite joint (PX, PY, RZ) whose
body is the URDF's root link. A URDF ``planar`` root joint is read as the same three joints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from symse3.robot import mjcf_tree, urdf

__all__ = ["PLANAR_BASE", "Reduction", "frame_id", "planar_base_joint", "reduce"]

#: The coordinates of the holonomic planar base, in order (their names start with "base": the
#: simulator's disturbances and default null-space gains recognise them).
PLANAR_BASE = ("base_x", "base_y", "base_yaw")
_BASE = "base"  # Pinocchio's name of the composite joint of base="planar"


@dataclass(frozen=True)
class Reduction:
    """The reduced model (free joints only) and the locked joints of the file with their
    values, in the full model's order."""

    model: pin.Model
    locked: dict[str, float]


def planar_base_joint() -> pin.JointModelComposite:
    """PX, PY, RZ as one Pinocchio joint: the holonomic base (x, y, yaw)."""
    joint = pin.JointModelComposite()
    for sub in (pin.JointModelPX(), pin.JointModelPY(), pin.JointModelRZ()):
        joint.addJoint(sub)
    return joint


def _frames_listing(model: pin.Model) -> str:
    names = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
    names += [f.name for f in model.frames if f.type != pin.FrameType.BODY][1:]
    return ", ".join(names[:15]) + (", ..." if len(names) > 15 else "")


def frame_id(model: pin.Model, frame: str) -> int:
    """The id of the frame named ``frame`` (a link's if a joint has the same name); ValueError
    naming the model's frames (links first) if there is none."""
    ids = [i for i, f in enumerate(model.frames) if f.name == frame]
    if not ids:
        raise ValueError(f"frame {frame!r} is not in the model: the model's frames are "
                         f"{_frames_listing(model)}")
    links = [i for i in ids if model.frames[i].type == pin.FrameType.BODY]
    return (links or ids)[0]


def _inertia(spec) -> pin.Inertia:
    """``(mass, com (3), inertia about the com (3x3))`` as a pin.Inertia; ValueError if bad."""
    try:
        mass, com, inertia = spec
        mass = float(mass)
        com = np.asarray(com, dtype=float).reshape(3)
        inertia = np.asarray(inertia, dtype=float).reshape(3, 3)
    except (TypeError, ValueError) as err:
        raise ValueError("base_inertia: expected (mass, com (3), 3x3 inertia about the com), "
                         f"got {type(spec).__name__}") from err
    ok = (np.isfinite(mass) and mass >= 0 and np.all(np.isfinite(com))
          and np.all(np.isfinite(inertia)) and np.allclose(inertia, inertia.T)
          and np.min(np.linalg.eigvalsh(0.5 * (inertia + inertia.T))) >= -1e-12)
    if not ok:
        raise ValueError("base_inertia: expected a mass >= 0, a finite com and a symmetric "
                         f"positive semi-definite inertia, got mass {mass:g}, com "
                         f"{com.tolist()}, inertia {inertia.tolist()}")
    return pin.Inertia(mass, com, 0.5 * (inertia + inertia.T))


def _full_model(tree: urdf.UrdfTree, path, base) -> pin.Model:
    if base == "planar" and tree.planar_root is not None:
        raise ValueError(f"the URDF already has a planar root joint ({tree.planar_root.name!r}), "
                         "read as base_x, base_y, base_yaw: drop base='planar'")
    try:
        if base is None and tree.planar_root is None:
            return pin.buildModelFromXML(tree.xml)
        name = _BASE if tree.planar_root is None else tree.planar_root.name
        model = pin.buildModelFromXML(tree.xml, planar_base_joint(), name)
        if tree.planar_root is not None:  # the planar joint's origin, and its parent link
            original = pin.buildModelFromXML(tree.original)
            model.jointPlacements[1] = original.jointPlacements[
                original.getJointId(tree.planar_root.name)]
            model.addFrame(pin.Frame(tree.planar_root.parent, 0, 0, pin.SE3.Identity(),
                                     pin.FrameType.BODY))
        return model
    except (RuntimeError, ValueError) as err:
        raise ValueError(f"could not parse URDF {path}: {' '.join(str(err).split())}") from err


def _neutral(model: pin.Model, jid: int) -> float:
    """0 clamped into the joint's limits (continuous joints: 0)."""
    j = model.joints[jid]
    if j.nq != 1:
        return 0.0
    return float(np.clip(0.0, model.lowerPositionLimit[j.idx_q], model.upperPositionLimit[j.idx_q]))


def _user_locks(model: pin.Model, tree: urdf.UrdfTree, locked) -> dict[int, float]:
    """The joints the user locked (by id) and their values, checked."""
    if locked is None:
        return {}
    if not isinstance(locked, dict):
        raise ValueError(f"locked: expected a dict joint name -> value, got {locked!r}")
    out = {}
    for name, value in locked.items():
        j = tree.joints.get(name)
        if name in PLANAR_BASE or name == _BASE or (j is not None and j.type == "planar"):
            raise ValueError(f"locked: {name!r} is a joint of the planar base, which cannot be "
                             "locked; build the robot without base='planar' instead")
        if j is None or j.type not in ("revolute", "continuous", "prismatic"):
            source = "the MJCF file" if isinstance(tree, mjcf_tree.MjcfTree) else "the URDF"
            what = "a fixed joint" if j is not None else f"not a joint of {source}"
            raise ValueError(f"locked: {name!r} is {what}; the moving joints are "
                             f"{', '.join(tree.moving)}")
        if j.mimic is not None:
            m, k, o = j.mimic
            raise ValueError(f"locked: {name!r} mimics {m!r} ({name} = {k:g} * {m} + {o:g}): "
                             f"lock {m!r} instead")
        try:
            v = float(value)
        except (TypeError, ValueError):
            v = float("nan")
        jid = model.getJointId(name)
        jm = model.joints[jid]
        lo, hi = ((-np.inf, np.inf) if jm.nq != 1 else
                  (model.lowerPositionLimit[jm.idx_q], model.upperPositionLimit[jm.idx_q]))
        if not (np.isfinite(v) and lo <= v <= hi):
            raise ValueError(f"locked[{name!r}] = {value!r}: expected a finite value within the "
                             f"joint's limits [{lo:g}, {hi:g}]")
        out[jid] = v
    return out


def _lock_values(model, tree, tip_joint, locked) -> dict[int, float]:
    """Every joint to lock (id -> value): off the path to the tip, named by the user, or a mimic
    joint of a locked master. ValueError for a mimic joint of a free master."""
    path = set(int(i) for i in model.supports[tip_joint])
    values = _user_locks(model, tree, locked)
    for jid in range(1, model.njoints):
        j = tree.joints.get(model.names[jid])
        if model.joints[jid].shortname() == "JointModelComposite":
            continue  # the planar base is never locked
        if (jid in path and jid not in values) or j.mimic is not None:
            continue  # free, or a mimic joint (below)
        values.setdefault(jid, _neutral(model, jid))
    for jid in range(1, model.njoints):
        j = tree.joints.get(model.names[jid])
        if j is None or j.mimic is None:
            continue
        master, k, o = j.mimic
        if master is None:   # an MJCF joint equality to a constant
            values[jid] = o
            continue
        mid = model.getJointId(master)
        if mid not in values:
            where = "on" if jid in path else "off"
            raise ValueError(
                f"joint {j.name!r} ({where} the path to the tip) mimics {master!r} "
                f"({j.name} = {k:g} * {master} + {o:g}), which is free in this model: symse3 "
                f"gives every joint of the chain its own coordinate; lock {master!r} "
                f"(locked={{{master!r}: value}}) or choose a tip frame before it")
        values[jid] = k * values[mid] + o
    return values


def _configuration(model: pin.Model, values: dict[int, float]) -> np.ndarray:
    q = pin.neutral(model)
    for jid, v in values.items():
        j = model.joints[jid]
        if j.nq <= 2:   # a free or ball joint (MJCF, off the path) stays at its neutral
            q[j.idx_q:j.idx_q + j.nq] = [np.cos(v), np.sin(v)] if j.nq == 2 else [v]
    return q


def _reduced(model: pin.Model, lock: list[int], q: np.ndarray) -> pin.Model:
    """``pin.buildReducedModel``, which finds frames by name alone: a joint named as a link
    (anymal's "LF_HAA", z1's fixed "gripperStator") is renamed for the call."""
    links = {f.name for f in model.frames if f.type == pin.FrameType.BODY}
    renamed = {}
    for f in model.frames:
        if f.type != pin.FrameType.BODY and f.name in links:
            temporary = f"{f.name}#{len(renamed)}"
            renamed[temporary] = f.name
            if f.type == pin.FrameType.JOINT:
                model.names[model.getJointId(f.name)] = temporary
            f.name = temporary
    reduced = pin.buildReducedModel(model, lock, q)
    for m in (model, reduced):
        for f in m.frames:
            f.name = renamed.get(f.name, f.name)
        for i, name in enumerate(m.names):
            m.names[i] = renamed.get(name, name)
    return reduced


def reduce(path, tip_frame: str, locked=None, base=None, base_inertia=None, *,
           mjcf: bool = False) -> Reduction:
    """The model of the URDF (or, ``mjcf=True``, the MJCF file: ``mjcf_tree.py``) at ``path``
    from its root to ``tip_frame`` (module docstring).

    ``locked``: dict joint name -> value (joints of the path to lock, or values for joints off
    it); ``base``: None or "planar"; ``base_inertia``: (mass, com, 3x3 inertia about the com)
    added to the base body (the URDF's root link) with a planar base. ValueError, naming the
    way out, for anything that cannot be modelled.
    """
    if base not in (None, "planar"):
        raise ValueError(f"base: expected None or 'planar', got {base!r}")
    if mjcf:
        tree = mjcf_tree.read(path)
        model = mjcf_tree.model(tree, None if base is None else planar_base_joint(), _BASE)
    else:
        tree = urdf.read(path)
        model = _full_model(tree, path, base)
    planar = model.njoints > 1 and model.joints[1].shortname() == "JointModelComposite"
    if base_inertia is not None:
        if not planar:
            raise ValueError("base_inertia: only with base='planar' (or a planar root joint), "
                             "where it is added to the base body")
        model.appendBodyToJoint(1, _inertia(base_inertia), pin.SE3.Identity())
    tip_joint = int(model.frames[frame_id(model, tip_frame)].parentJoint)
    if tip_joint == 0:
        raise ValueError(f"no free joint between the root of the model and {tip_frame!r}: the "
                         "frame is fixed to the world; choose a tip past a moving joint")
    for jid in model.supports[tip_joint]:   # an MJCF free or ball joint on the path
        reason = getattr(tree, "refused", {}).get(model.names[jid])
        if reason is not None:
            raise ValueError(reason)
    values = _lock_values(model, tree, tip_joint, locked)
    reduced = _reduced(model, sorted(values), _configuration(model, values))
    if reduced.nv == 0:
        raise ValueError(f"no free joint between the root of the model and {tip_frame!r}: every "
                         "joint on the way is locked; unlock one, or add base='planar'")
    locked_out = {model.names[jid]: float(values[jid]) for jid in sorted(values)}
    return Reduction(reduced, locked_out)
