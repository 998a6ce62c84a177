"""A URDF's tree, read before Pinocchio parses it: what the model does not keep, and clear errors.

Pinocchio builds the kinematic model (``tree.py``); this module reads the same XML for the
structure a user can get wrong and should be told about in words: a closed loop (a link with two
parents), several roots, a joint of an unsupported type, a ``floating`` joint (not in scope: a
holonomic base is ``base="planar"``), the mimic relations (``q = multiplier * q_master +
offset``), and a ``planar`` root joint. A planar root joint is taken out of the XML (with the
root link it hangs from): ``tree.py`` puts the same three joints in its place as
``base="planar"`` (base x, base y, base yaw; the paper's holonomic base, Section 5).
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["UrdfJoint", "UrdfTree", "read"]

_MOVING = ("revolute", "continuous", "prismatic")
_KNOWN = (*_MOVING, "fixed", "planar", "floating")
_FLOATING = ("a floating base is not in the scope of symse3 (its controllers are for robots "
             "fixed at their root or on a holonomic planar base): use base='planar' for a "
             "mobile base on the floor, or remove the floating joint to fix the robot at {child!r}")


#: the bound written for a joint without position limits (Pinocchio's and symse3's "none")
_DBL_MAX = float(np.finfo(float).max)

@dataclass(frozen=True)
class UrdfJoint:
    """One joint element: its type, links, axis and mimic relation (master, multiplier,
    offset), if any."""

    name: str
    type: str
    parent: str
    child: str
    axis: np.ndarray | None
    mimic: tuple[str, float, float] | None


@dataclass(frozen=True)
class UrdfTree:
    """The tree of a URDF: its name, root link, joints by name, and the XML for Pinocchio
    (without the planar root joint, if there was one: ``planar_root``; ``original``: with it)."""

    name: str
    root: str
    joints: dict[str, UrdfJoint]
    xml: str
    planar_root: UrdfJoint | None
    original: str

    @property
    def moving(self) -> list[str]:
        """Names of the revolute, continuous and prismatic joints."""
        return [n for n, j in self.joints.items() if j.type in _MOVING]


def _floats(text, default, name, what):
    if text is None:
        return np.array(default, dtype=float)
    try:
        out = np.array([float(v) for v in text.split()])
    except ValueError:
        out = np.zeros(0)
    if out.shape != (len(default),) or not np.all(np.isfinite(out)):
        raise ValueError(f"URDF joint {name!r}: {what} {text!r} is not {len(default)} numbers")
    return out


def _joint(elem) -> UrdfJoint:
    name, kind = elem.get("name"), elem.get("type")
    parent, child = elem.find("parent"), elem.find("child")
    if name is None or parent is None or child is None or None in (parent.get("link"),
                                                                   child.get("link")):
        raise ValueError(f"URDF joint {name!r}: a joint needs a name, a parent and a child link")
    if kind not in _KNOWN:
        raise ValueError(f"URDF joint {name!r} has type {kind!r}; supported: revolute, "
                         "continuous, prismatic, fixed (and planar at the root)")
    axis = elem.find("axis")
    mimic = elem.find("mimic")
    relation = None
    if mimic is not None:
        master = mimic.get("joint")
        if master is None:
            raise ValueError(f"URDF joint {name!r}: <mimic> without a joint attribute")
        relation = (master, float(mimic.get("multiplier", 1.0)), float(mimic.get("offset", 0.0)))
    return UrdfJoint(name, kind, parent.get("link"), child.get("link"),
                     None if axis is None else _floats(axis.get("xyz"), (1, 0, 0), name, "axis"),
                     relation)


def _check_mimic(joints: dict[str, UrdfJoint]) -> None:
    for j in joints.values():
        if j.mimic is None or j.type == "fixed":
            continue
        master = joints.get(j.mimic[0])
        if master is None or master.type not in _MOVING:
            raise ValueError(f"URDF joint {j.name!r} mimics {j.mimic[0]!r}, which is not a "
                             "revolute, continuous or prismatic joint of the URDF")
        if master.mimic is not None and master.type != "fixed":
            raise ValueError(f"URDF joint {j.name!r} mimics {master.name!r}, which itself mimics "
                             f"{master.mimic[0]!r}: make {j.name!r} mimic {master.mimic[0]!r}")


def _root(links: list[str], joints: dict[str, UrdfJoint]) -> str:
    parent_of: dict[str, str] = {}
    for j in joints.values():
        if j.child in parent_of:
            raise ValueError(f"closed kinematic loop at link {j.child!r}: it is the child of "
                             f"joints {parent_of[j.child]!r} and {j.name!r}; URDF describes "
                             "trees, and so does symse3: remove one of the two joints")
        parent_of[j.child] = j.name
    for j in joints.values():
        for link in (j.parent, j.child):
            if link not in links:
                raise ValueError(f"URDF joint {j.name!r} names the link {link!r}, which the "
                                 "URDF does not define")
    roots = [link for link in links if link not in parent_of]
    if len(roots) != 1:
        detail = ", ".join(map(repr, roots)) if roots else "none: every link has a parent"
        raise ValueError(f"a URDF has exactly one root link (a link no joint moves); this one "
                         f"has {detail}; connect the parts with joints")
    return roots[0]


def _without_planar_root(robot, joint: UrdfJoint) -> str:
    """The XML with the planar root joint and the root link taken out (the child is the root)."""
    for elem in list(robot):
        if (elem.tag == "joint" and elem.get("name") == joint.name) or \
                (elem.tag == "link" and elem.get("name") == joint.parent):
            robot.remove(elem)
    return ET.tostring(robot, encoding="unicode")


def _limits_as_meant(robot) -> None:
    """A revolute or prismatic joint whose ``<limit>`` has no lower or upper bound, or equal or
    inverted ones (Bullet's lower="1" upper="-1" for "none"), is unlimited: its bounds become
    +-DBL_MAX, which Pinocchio and symse3 read as none; a UserWarning names the joint. (The
    URDF's default, lower = upper = 0, would otherwise be a zero range: a joint pinned by its
    own stops.)"""
    for elem in robot.findall("joint"):
        limit = elem.find("limit")
        if elem.get("type") not in ("revolute", "prismatic") or limit is None:
            continue
        try:
            lo, hi = float(limit.get("lower", "nan")), float(limit.get("upper", "nan"))
        except ValueError:
            lo = hi = float("nan")
        if lo < hi:
            continue
        warnings.warn(f"URDF joint {elem.get('name')!r}: position limits lower="
                      f"{limit.get('lower')!r}, upper={limit.get('upper')!r} (absent, equal or "
                      "inverted) read as no limit", UserWarning, stacklevel=4)
        limit.set("lower", repr(-_DBL_MAX))
        limit.set("upper", repr(_DBL_MAX))


def read(path) -> UrdfTree:
    """The tree of the URDF file at ``path``; ValueError (naming the way out) for a file that
    symse3 cannot model: not found, not XML, a loop, several roots, an unsupported or floating
    joint, a planar joint that is not the root's, or a mimic joint of a non-moving joint.
    Whitespace before the XML declaration is accepted; limits are read as meant
    (``_limits_as_meant``)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"URDF file not found: {path}")
    try:
        robot = ET.fromstring(path.read_bytes().lstrip())
    except ET.ParseError as err:
        raise ValueError(f"could not parse URDF {path}: {err}") from err
    if robot.tag != "robot":
        raise ValueError(f"{path}: not a URDF (the root element is <{robot.tag}>, not <robot>)")
    if not robot.get("name"):
        robot.set("name", path.stem)  # Pinocchio's parser requires one
    _limits_as_meant(robot)
    links = [e.get("name") for e in robot.findall("link")]
    joints = {}
    for elem in robot.findall("joint"):
        j = _joint(elem)
        if j.name in joints:
            raise ValueError(f"URDF joint name {j.name!r} is used twice")
        joints[j.name] = j
    root = _root(links, joints)
    _check_mimic(joints)
    planar = None
    for j in joints.values():
        if j.type == "floating":
            raise ValueError(f"URDF joint {j.name!r} is floating: "
                             + _FLOATING.format(child=j.child))
        if j.type != "planar":
            continue
        others = [o.name for o in joints.values() if o.parent == root and o is not j]
        if j.parent != root or others:
            raise ValueError(f"URDF joint {j.name!r} is planar: symse3 reads a planar joint only "
                             "as the holonomic base under the whole robot (the only joint of the "
                             "root link); make it so, or use base='planar' instead")
        if j.axis is None or not np.allclose(np.abs(j.axis / np.linalg.norm(j.axis)), [0, 0, 1]):
            raise ValueError(f"URDF planar joint {j.name!r}: symse3 (as Pinocchio) moves a planar "
                             "joint in the xy plane of its origin frame: give it <axis xyz=\"0 0 "
                             "1\"/> (rotate its origin for another plane)")
        planar = j
    original = ET.tostring(robot, encoding="unicode")
    xml = original if planar is None else _without_planar_root(robot, planar)
    return UrdfTree(robot.get("name"), root, joints, xml, planar, original)
