"""The shapes of a URDF robot for the 3D replay (:mod:`symse3.replay`): its links' visual
geometry, or their collision geometry where the visual one cannot be shown small.

Each ``<visual>`` (or ``<collision>``) of a link is a box, cylinder, sphere or mesh at an origin
in the link's frame. The link's frame is a frame of the robot's reduced Pinocchio model (a link
fixed or locked to a moving body keeps its frame there, with its placement in that body's
joint frame), so every shape lands on the body of :func:`symse3.robot.algorithms.link_poses`
that carries it. Meshes: STL (binary or ASCII) and OBJ, read here into three.js buffer
geometries. The visual geometry is used when all its meshes are STL or OBJ and together below
:data:`MAX_MESH_BYTES`; otherwise the collision geometry (e.g. the Panda's: 11 MB of COLLADA
visuals, 136 kB of STL collision meshes). A ``package://name/...`` file is looked for in the
ancestors of the URDF's folder (a folder named ``name``, or containing it).
"""

from __future__ import annotations

import struct
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from symse3.replay._three import MAX_MESH_BYTES, Z_TO_Y, box, cylinder, points, sphere

__all__ = ["shapes"]

_READABLE = (".stl", ".obj")


def _origin(element) -> np.ndarray:
    """The 4x4 pose of an ``<origin xyz rpy>`` (URDF's fixed-axis roll, pitch, yaw)."""
    T = np.eye(4)
    origin = element.find("origin") if element is not None else None
    if origin is None:
        return T
    xyz = [float(v) for v in origin.get("xyz", "0 0 0").split()]
    r, p, y = (float(v) for v in origin.get("rpy", "0 0 0").split())
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    T[:3, :3] = np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                          [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                          [-sp, cp * sr, cp * cr]])
    T[:3, 3] = xyz
    return T


def _resolve(filename: str, urdf: Path) -> Path | None:
    """The file of a mesh ``filename`` (``package://``, ``file://`` or relative to the URDF)."""
    if filename.startswith("file://"):
        return Path(filename[7:])
    if not filename.startswith("package://"):
        return urdf.parent / filename
    package, _, rest = filename[len("package://"):].partition("/")
    for folder in urdf.resolve().parents:
        for candidate in (folder / rest if folder.name == package else None,
                          folder / package / rest):
            if candidate is not None and candidate.is_file():
                return candidate
    return None


def read_mesh(path: Path) -> np.ndarray:
    """(3 m, 3) float32 triangle corners of an STL (binary or ASCII) or OBJ mesh."""
    data = path.read_bytes()
    if path.suffix.lower() == ".obj":
        vertices, corners = [], []
        for line in data.decode("utf-8", "replace").splitlines():
            parts = line.split()
            if parts and parts[0] == "v":
                vertices.append([float(v) for v in parts[1:4]])
            elif parts and parts[0] == "f":
                ids = [int(p.split("/")[0]) for p in parts[1:]]
                ids = [i - 1 if i > 0 else len(vertices) + i for i in ids]
                for k in range(1, len(ids) - 1):       # a polygon as a fan of triangles
                    corners += [ids[0], ids[k], ids[k + 1]]
        return np.asarray(vertices, dtype=np.float32)[corners]
    count = struct.unpack_from("<I", data, 80)[0] if len(data) >= 84 else -1
    if len(data) == 84 + 50 * count:                   # binary STL
        records = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)),
                                                      ("a", "<u2")]), count=count, offset=84)
        return records["v"].reshape(-1, 3)
    words = data.decode("ascii", "replace").split()
    return np.asarray([[float(w) for w in words[i + 1:i + 4]]
                       for i, w in enumerate(words) if w == "vertex"], dtype=np.float32)


def _geometry(element, urdf: Path):
    """(three.js geometry dict, 4x4 correction) of a URDF ``<geometry>``; None if unreadable."""
    box_, cylinder_ = element.find("box"), element.find("cylinder")
    sphere_, mesh = element.find("sphere"), element.find("mesh")
    if box_ is not None:
        return box(*(float(v) for v in box_.get("size").split())), np.eye(4)
    if cylinder_ is not None:
        return (cylinder(float(cylinder_.get("radius")), float(cylinder_.get("length"))),
                Z_TO_Y)
    if sphere_ is not None:
        return sphere(float(sphere_.get("radius"))), np.eye(4)
    if mesh is not None:
        path = _resolve(mesh.get("filename", ""), urdf)
        if path is None or path.suffix.lower() not in _READABLE or not path.is_file():
            return None
        scale = np.eye(4)
        scale[:3, :3] = np.diag([float(v) for v in mesh.get("scale", "1 1 1").split()])
        return points(read_mesh(path)), scale
    return None


def _kind(links, urdf: Path) -> str:
    """"visual" when every visual mesh is readable and they are small, else "collision"."""
    total = 0
    for link in links:
        for mesh in link.findall("visual/geometry/mesh"):
            path = _resolve(mesh.get("filename", ""), urdf)
            if path is None or path.suffix.lower() not in _READABLE or not path.is_file():
                return "collision"
            total += path.stat().st_size
    return "visual" if total <= MAX_MESH_BYTES else "collision"


def shapes(robot, urdf: Path) -> list[tuple[int, dict, np.ndarray]]:
    """The robot's URDF geometry as ``(body index, three.js geometry, 4x4 pose in the body's
    frame)`` (body -1: the root); empty when its file has no geometry."""
    links = ET.parse(urdf).getroot().findall("link")
    kind = _kind(links, urdf)
    model, out = robot.pin_model, []
    for link in links:
        name = link.get("name")
        if not model.existFrame(name):
            continue
        frame = model.frames[model.getFrameId(name)]
        body = robot.chain.body_of[int(frame.parentJoint)]
        for element in link.findall(kind):
            geometry = element.find("geometry")
            read = None if geometry is None else _geometry(geometry, urdf)
            if read is not None:
                out.append((body, read[0], frame.placement.homogeneous @ _origin(element)
                             @ read[1]))
    return out
