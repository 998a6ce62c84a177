"""An MJCF file's tree, read through MuJoCo and Pinocchio: what ``Robot.from_mjcf`` builds on.

MuJoCo compiles the file (its ``<include>``, defaults, ``<compiler angle>`` and ``meshdir`` are
resolved as MuJoCo means them), which gives the joint types, the position limits that are really
enforced (``limited``), the joint equality constraints (MJCF's mimic joints), the actuator force
limits and the gravity of ``<option>``; Pinocchio's MJCF parser builds the kinematic model, with
the file's armature, damping and frictionloss. ``tree.py`` then reduces it to the chain to the
tip, as for a URDF.

A joint coordinate is MuJoCo's ``qpos`` (the body poses of the file are at ``qpos = ref``);
its limits are MuJoCo's ``range`` (Pinocchio 4.1's parser shifts them by ``ref``, so they are
taken from MuJoCo). A joint equality ``q1 - ref1 = c0 + c1 (q2 - ref2)`` is the mimic relation
``q1 = c1 q2 + (ref1 + c0 - c1 ref2)``. A free or ball joint, a body with several joints, or a
nonlinear joint equality is refused with the way out; other equality constraints (connect, weld,
tendon) close loops that a tree does not have and are ignored with a warning naming them.
"""

from __future__ import annotations

import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

__all__ = ["MjcfJoint", "MjcfTree", "read", "robot_file"]

_TYPES = {2: "prismatic", 3: "revolute"}   # mjJNT_SLIDE, mjJNT_HINGE
_FLOATING = ("a floating base is not in the scope of symse3 (its controllers are for robots "
             "fixed at their root or on a holonomic planar base): use base='planar' for a "
             "mobile base on the floor, or remove the <freejoint> of body {body!r}")


@dataclass(frozen=True)
class MjcfJoint:
    """One hinge or slide joint: its type (revolute, continuous: a hinge without limits, or
    prismatic) and mimic relation (master or None for a constant, multiplier, offset)."""

    name: str
    type: str
    mimic: tuple[str | None, float, float] | None


@dataclass(frozen=True)
class MjcfTree:
    """The joints of an MJCF file by name, its gravity, and the file Pinocchio reads."""

    name: str
    path: Path
    joints: dict[str, MjcfJoint]
    gravity: np.ndarray
    limits: dict[str, tuple[float, float]]   # name -> (lower, upper)
    effort: dict[str, float]                 # name -> actuator force limit (inf: none)
    planar_root = None

    @property
    def moving(self) -> list[str]:
        """Names of the hinge and slide joints."""
        return list(self.joints)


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


def _compiled(path: Path):
    import mujoco  # noqa: PLC0415 (a default dependency; imported where used)

    try:
        return mujoco, mujoco.MjModel.from_xml_path(str(path))
    except ValueError as err:
        raise ValueError(f"could not compile MJCF {path} with MuJoCo: "
                         f"{' '.join(str(err).split())}") from err


def _name(mujoco, m, kind, i: int) -> str:
    return mujoco.mj_id2name(m, kind, i) or f"#{i}"   # an unnamed element: its index


def _joints(mujoco, m) -> dict[str, MjcfJoint]:
    """The hinge and slide joints in file order; ValueError for free, ball or stacked joints."""
    out, per_body = {}, {}
    for i in range(m.njnt):
        body = _name(mujoco, m, mujoco.mjtObj.mjOBJ_BODY, int(m.jnt_bodyid[i]))
        name = _name(mujoco, m, mujoco.mjtObj.mjOBJ_JOINT, i)
        kind = int(m.jnt_type[i])
        if kind == 0:
            raise ValueError(f"MJCF joint {name!r} is free: " + _FLOATING.format(body=body))
        if kind == 1:
            raise ValueError(f"MJCF joint {name!r} is a ball joint, which symse3 does not "
                             "model (one coordinate per joint): write it as three hinges in "
                             "nested bodies")
        per_body.setdefault(body, []).append(name)
        if len(per_body[body]) > 1:
            raise ValueError(f"MJCF body {body!r} has several joints "
                             f"({', '.join(per_body[body])}): symse3 reads one joint per body; "
                             "put each joint in a body of its own (nested, at the same place)")
        unlimited = _TYPES[kind] == "revolute" and not m.jnt_limited[i]
        out[name] = MjcfJoint(name, "continuous" if unlimited else _TYPES[kind], None)
    return out


def _equalities(mujoco, m, joints: dict[str, MjcfJoint]) -> dict[str, MjcfJoint]:
    """Joint equalities as mimic relations; other active equalities ignored with a warning."""
    ignored = []
    for e in range(m.neq):
        if not m.eq_active0[e]:
            continue
        if m.eq_type[e] != mujoco.mjtEq.mjEQ_JOINT:
            ignored.append(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_EQUALITY, e) or f"#{e}")
            continue
        slave = _name(mujoco, m, mujoco.mjtObj.mjOBJ_JOINT, int(m.eq_obj1id[e]))
        coef = np.asarray(m.eq_data[e, :5], dtype=float)
        if np.any(coef[2:] != 0):
            raise ValueError(f"MJCF joint equality on {slave!r} is a polynomial of degree > 1 "
                             f"(polycoef {coef.tolist()}): symse3 models linear mimic joints")
        master = (None if m.eq_obj2id[e] < 0 else
                  _name(mujoco, m, mujoco.mjtObj.mjOBJ_JOINT, int(m.eq_obj2id[e])))
        ref = m.qpos0[m.jnt_qposadr]                      # per joint
        k = float(coef[1]) if master else 0.0
        x0 = float(ref[m.eq_obj2id[e]]) if master else 0.0
        offset = float(ref[m.eq_obj1id[e]]) + float(coef[0]) - k * x0
        joints[slave] = MjcfJoint(slave, joints[slave].type, (master, k, offset))
    if ignored:
        warnings.warn(f"MJCF equality constraints {', '.join(ignored)} (connect, weld or "
                      "tendon) close kinematic loops, which symse3 does not model: ignored",
                      UserWarning, stacklevel=4)
    return joints


def _limits(mujoco, m) -> dict[str, tuple[float, float]]:
    """(lower, upper) of each limited joint; others: none (MuJoCo refuses an empty or inverted
    range itself)."""
    out = {}
    for i in range(m.njnt):
        name = _name(mujoco, m, mujoco.mjtObj.mjOBJ_JOINT, i)
        lo, hi = (float(v) for v in m.jnt_range[i])
        out[name] = (lo, hi) if m.jnt_limited[i] else (-np.inf, np.inf)
    return out


def _efforts(mujoco, m) -> dict[str, float]:
    """The force limit of each joint: its ``actuatorfrcrange``, else that of the one actuator
    driving it (``forcerange`` times its gear); inf where none is given."""
    out = {}
    for i in range(m.njnt):
        name = _name(mujoco, m, mujoco.mjtObj.mjOBJ_JOINT, i)
        limit = np.inf
        if m.jnt_actfrclimited[i]:
            limit = float(np.max(np.abs(m.jnt_actfrcrange[i])))
        drives = [a for a in range(m.nu) if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
                  and m.actuator_trnid[a, 0] == i]
        if len(drives) == 1 and m.actuator_forcelimited[drives[0]]:
            a = drives[0]
            limit = min(limit, float(np.max(np.abs(m.actuator_forcerange[a]))
                                     * abs(float(m.actuator_gear[a, 0]))))
        out[name] = limit
    return out


def read(path) -> MjcfTree:
    """The tree of the MJCF file (or Menagerie folder) at ``path`` (module docstring);
    ValueError, naming the way out, for a file symse3 cannot model."""
    path = robot_file(path)
    mujoco, m = _compiled(path)
    joints = _equalities(mujoco, m, _joints(mujoco, m))
    name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_MODEL, 0) or path.stem
    return MjcfTree(name if name != "MuJoCo Model" else path.stem, path, joints,
                    np.array(m.opt.gravity, dtype=float), _limits(mujoco, m), _efforts(mujoco, m))


def _without_keyframes(path: Path, tmp: Path) -> Path:
    """The file without its ``<keyframe>`` (Pinocchio checks a keyframe's size against the
    model with its root joint, three coordinates more): MuJoCo's own rewrite of it, asset
    folders made absolute; the file itself when it has none."""
    import mujoco  # noqa: PLC0415

    spec = mujoco.MjSpec.from_file(str(path))
    if not spec.keys:
        return path
    for key in list(spec.keys):
        spec.delete(key)
    spec.meshdir = str(path.parent / spec.meshdir)
    spec.texturedir = str(path.parent / spec.texturedir)
    out = tmp / path.name
    out.write_text(spec.to_xml())
    return out


def model(tree: MjcfTree, root_joint=None, root_name: str = "base") -> pin.Model:
    """Pinocchio's model of the file, with ``root_joint`` (the planar base) under its root if
    given, and the limits and force limits of :func:`read` (Pinocchio's parser reads ranges
    of unlimited joints too, and no actuators)."""
    with warnings.catch_warnings(), tempfile.TemporaryDirectory() as tmp:
        warnings.simplefilter("ignore", DeprecationWarning)   # the root-joint overload's
        try:
            if root_joint is None:
                out = pin.buildModelFromMJCF(str(tree.path))
            else:
                path = _without_keyframes(tree.path, Path(tmp))
                out = pin.buildModelFromMJCF(str(path), root_joint, root_name)[0]
        except (RuntimeError, ValueError) as err:
            raise ValueError(f"Pinocchio could not read MJCF {tree.path}: "
                             f"{' '.join(str(err).split())}") from err
    for name in tree.joints:
        if name.startswith("#"):
            raise ValueError(f"MJCF joint {name} of {tree.path} has no name: give every joint "
                             "a name (the robot's coordinates are named after them)")
        if not out.existJointName(name):
            raise ValueError(f"MJCF joint {name!r} is not in Pinocchio's model of {tree.path}: "
                             "Pinocchio's parser reads the first body of <worldbody> and what "
                             "hangs from it; pass the robot's own file rather than a scene, or "
                             "put its bodies under one root body")
        j = out.joints[out.getJointId(name)]
        lo, hi = tree.limits[name]
        out.lowerPositionLimit[j.idx_q], out.upperPositionLimit[j.idx_q] = lo, hi
        out.effortLimit[j.idx_v] = tree.effort[name]
    out.gravity = pin.Motion(tree.gravity, np.zeros(3))
    return out
