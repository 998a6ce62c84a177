"""See the robot move: a motion as one self-contained, offline HTML file (MeshCat's viewer).

:func:`replay` writes any joint trajectory of a :class:`~symse3.robot.Robot` as an interactive
3D scene: the robot drawn from its model file's geometry (a URDF's links,
:mod:`symse3.replay._urdf`, or an MJCF's geoms, :mod:`symse3.replay._mjcf`: its visual shapes
and meshes, or its collision ones where those are smaller to embed) or, for a robot with
none (the paper's), as simple shapes (a sphere at every joint, a cylinder from each joint to the
next, a disc for a planar base), the end-effector paths (reference, executed) as lines, a
goal frame as a triad, and an animation with MeshCat's controls (play, pause, reset, a time
slider, the speed ``timeScale``). The viewer is the JavaScript of the ``meshcat`` package (the
one Pinocchio's and Drake's visualisers use), inlined into the file, so nothing is loaded from
the network. The scene is a list of MeshCat commands (``set_object`` with three.js JSON,
``set_animation`` with position and quaternion tracks per body at ``fps`` frames per second),
handed to ``viewer.handle_command`` when the page loads.

The bodies' world poses come from one casadi.Function of the robot (the partial products of
eq. 23, :func:`symse3.robot.algorithms.link_poses`), mapped over the frames. The page exposes
``window.symse3Replay`` (the viewer, the body paths, the times) for tests.
"""

from __future__ import annotations

import functools
import html
import importlib.util
import itertools
import json
from pathlib import Path

import casadi as ca
import numpy as np

from symse3.replay import _mjcf, _urdf
from symse3.replay import _three as geometry
from symse3.robot import algorithms as alg

__all__ = ["replay", "viewer_script", "FPS"]

#: Frames per second of the animation.
FPS = 30
_ROOT = "/meshcat/symse3"
_IDS = itertools.count(1)       # the objects' uuids, unique within a process
_COLORS = {"link": 0x8899AA, "joint": 0x334455, "base": 0xB0B8C0, "reference": 0xE08020,
           "executed": 0x2060D0, "x": 0xD03030, "y": 0x30A030, "z": 0x3050D0}


def viewer_script() -> str:
    """The MeshCat viewer's JavaScript (``meshcat/viewer/dist/main.min.js`` of the installed
    ``meshcat`` package, found without importing it). RuntimeError if it is missing."""
    spec = importlib.util.find_spec("meshcat")
    locations = [] if spec is None else list(spec.submodule_search_locations or [])
    for folder in locations:
        path = Path(folder) / "viewer" / "dist" / "main.min.js"
        if path.is_file():
            return path.read_text(encoding="utf-8")
    raise RuntimeError("the MeshCat viewer (main.min.js of the meshcat package) is not installed:"
                       " python3 -m pip install meshcat")


@functools.cache
def _body_poses(robot) -> ca.Function:
    """``q -> (4, 4 (n + 1))``: the world poses of every body, then of the tip frame."""
    q = ca.SX.sym("q", robot.nq)
    poses = alg.link_poses(robot.chain, q) + [robot.function("fk")(q)]
    return ca.Function(f"{robot.name}_body_poses", [q], [ca.horzcat(*poses)])


def _poses(robot, q: np.ndarray) -> np.ndarray:
    """(K, n + 1, 4, 4) body and tip poses for the joints q (K, n)."""
    K = q.shape[0]
    flat = np.array(_body_poses(robot).map(K)(q.T))              # (4, 4 (n + 1) K)
    return flat.reshape(4, K, robot.nq + 1, 4).transpose(1, 2, 0, 3)


def _uuid() -> str:
    return f"00000000-0000-4000-8000-{next(_IDS):012d}"


def _mesh(geometry: dict, color: int, matrix=None, kind: str = "Mesh",
          material: str = "MeshPhongMaterial") -> dict:
    """A three.js JSON object of one geometry and material, placed by ``matrix`` (default:
    identity)."""
    matrix = np.eye(4) if matrix is None else matrix
    g, m = {"uuid": _uuid(), **geometry}, {"uuid": _uuid(), "type": material, "color": color}
    if material == "MeshPhongMaterial":
        m.update(reflectivity=0.5, side=2)
    return {"metadata": {"version": 4.5, "type": "Object"}, "geometries": [g], "materials": [m],
            "object": {"uuid": _uuid(), "type": kind, "geometry": g["uuid"], "material": m["uuid"],
                       "matrix": [float(v) for v in np.asarray(matrix).T.ravel()]}}


def _cylinder(a, b, radius: float, color: int) -> dict | None:
    """A cylinder from point a to point b (three.js cylinders lie along their y axis)."""
    d = np.asarray(b, float) - np.asarray(a, float)
    length = float(np.linalg.norm(d))
    if length < 1e-6:
        return None
    y = d / length
    x = np.cross(y, [0.0, 0.0, 1.0] if abs(y[2]) < 0.9 else [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = np.column_stack([x, y, np.cross(x, y)]), (np.asarray(a) + b) / 2
    return _mesh(geometry.cylinder(radius, length), color, T)


def _line(points: np.ndarray, color: int, segments: bool = False) -> dict:
    return _mesh(geometry.points(points, decimals=6), color,
                 kind="LineSegments" if segments else "Line", material="LineBasicMaterial")


def _body_shapes(robot, scale: float) -> list[list[dict]]:
    """Per body, the three.js objects in its own frame: a sphere at its joint, a cylinder to
    the next joint (or to the tip frame), and for a planar base's yaw body a disc."""
    chain = robot.chain
    shapes = []
    for i, joint in enumerate(chain.joints):
        nxt = (chain.joints[i + 1].placement[:3, 3] if i + 1 < chain.n
               else chain.tip_placement[:3, 3] if chain.tip_joint == i else np.zeros(3))
        body = [_mesh(geometry.sphere(1.6 * scale), _COLORS["joint"])]
        if joint.name == "base_yaw":         # the holonomic base: a disc up to the deck
            height = max(float(nxt[2]), 2 * scale)
            T = geometry.Z_TO_Y.copy()
            T[2, 3] = height / 2
            body.append(_mesh(geometry.cylinder(12 * scale, height), _COLORS["base"], T))
        else:
            link = _cylinder(np.zeros(3), nxt, scale, _COLORS["link"])
            if link is not None:
                body.append(link)
        shapes.append(body)
    return shapes


def _quaternions(R: np.ndarray) -> np.ndarray:
    """(K, 4) unit quaternions (x, y, z, w) of rotations R (K, 3, 3), sign-continuous: per
    rotation the one of the four standard formulas with the largest denominator (accurate at
    every angle)."""
    R = np.asarray(R, dtype=float)
    K, rows = R.shape[0], np.arange(R.shape[0])
    d = np.stack([R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], axis=1)
    tr = d.sum(axis=1)
    skew = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]],
                    axis=1)
    which = np.argmax(np.column_stack([d, tr]), axis=1)
    quat = np.empty((K, 4))
    w = which == 3                                   # from the trace
    s = 2.0 * np.sqrt(1.0 + tr[w])
    quat[w] = np.column_stack([skew[w] / s[:, None], s / 4])
    for i in range(3):                               # from the largest diagonal entry i
        m = which == i
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + d[m, i] - d[m, j] - d[m, k])
        quat[rows[m], i] = s / 4
        quat[rows[m], j] = (R[m, j, i] + R[m, i, j]) / s
        quat[rows[m], k] = (R[m, k, i] + R[m, i, k]) / s
        quat[rows[m], 3] = skew[m, i] / s
    flips = np.cumprod(np.r_[1.0, np.where(np.sum(quat[1:] * quat[:-1], axis=1) < 0, -1.0, 1.0)])
    return quat * flips[:, None]


def _tracks(poses: np.ndarray) -> dict:
    """The animation clip of one body: position and quaternion keyed at the frames."""
    frames = range(poses.shape[0])
    pos, quat = poses[:, :3, 3], _quaternions(poses[:, :3, :3])
    return {"fps": FPS, "name": "default", "tracks": [
        {"name": ".position", "type": "vector3",
         "keys": [{"time": k, "value": [round(float(v), 6) for v in pos[k]]} for k in frames]},
        {"name": ".quaternion", "type": "quaternion",
         "keys": [{"time": k, "value": [round(float(v), 7) for v in quat[k]]} for k in frames]}]}


def _resampled(times, q, fps: int):
    """The frame times (every 1 / fps s from the first) and the joints there (linear
    interpolation of each joint)."""
    times, q = np.asarray(times, float), np.asarray(q, float)
    frames = np.arange(times[0], times[-1] + 0.5 / fps, 1.0 / fps)
    frames[-1] = min(frames[-1], times[-1])
    return frames, np.column_stack([np.interp(frames, times, q[:, j]) for j in range(q.shape[1])])


def _check(robot, times, q):
    times, q = np.asarray(times, dtype=float), np.asarray(q, dtype=float)
    if times.ndim != 1 or times.size < 2 or q.shape != (times.size, robot.nq):
        raise ValueError(f"times, q: expected (K,) times and (K, {robot.nq}) joints with K >= 2, "
                         f"got {times.shape} and {q.shape}")
    if not (np.all(np.isfinite(times)) and np.all(np.isfinite(q))
            and np.all(np.diff(times) > 0)):
        raise ValueError("times, q: expected finite numbers and increasing times")
    return times, q


def _file_shapes(robot) -> list[tuple[int, dict, np.ndarray]]:
    """The shapes of the robot's model file (URDF or MJCF), ``(body index, three.js geometry,
    4x4 pose in the body's frame)``; empty when it has no file or the file no geometry."""
    source = getattr(robot, "source", None)
    suffix = "" if source is None else Path(source).suffix.lower()
    if suffix == ".xml":
        return _mjcf.shapes(robot, source)
    return _urdf.shapes(robot, Path(source)) if suffix == ".urdf" else []


def replay(robot, times, q, path, *, reference=None, executed=None, goal=None,
           title: str | None = None, fps: int = FPS, scale: float = 0.025) -> Path:
    """Write the motion ``q(times)`` of ``robot`` as an offline interactive 3D replay.

    Parameters
    ----------
    robot : symse3.robot.Robot
    times : (K,) array
        Increasing times (s).
    q : (K, n) array
        The joints at those times (resampled to ``fps`` frames per second).
    path : str or Path
        The HTML file to write.
    reference, executed : (M, 4, 4) or (M, 3) array, optional
        End-effector paths drawn as lines (poses or positions): orange and blue.
    goal : (4, 4) array, optional
        A frame drawn as a red-green-blue triad.
    title : str, optional
        The page title.
    fps : int
        Frames per second of the animation.
    scale : float
        The radius of the links (m); joints and the base disc scale with it.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        Joints or times of the wrong shape, non-finite, or not increasing.
    RuntimeError
        The MeshCat viewer is not installed.
    """
    times, q = _check(robot, times, q)
    frames, qf = _resampled(times, q, int(fps))
    poses = _poses(robot, qf)
    commands = []
    from_urdf = _file_shapes(robot)
    if from_urdf:                # the model's own shapes on their bodies (-1: the root)
        for j, (body, shape, pose) in enumerate(from_urdf):
            where = "root" if body < 0 else f"body{body}"
            commands.append({"type": "set_object", "path": f"{_ROOT}/{where}/shape{j}",
                             "object": _mesh(shape, _COLORS["link"], pose)})
    else:
        for i, body in enumerate(_body_shapes(robot, scale)):
            for j, obj in enumerate(body):
                commands.append({"type": "set_object", "path": f"{_ROOT}/body{i}/shape{j}",
                                 "object": obj})
    size = 6 * scale
    for name, curve in (("reference", reference), ("executed", executed)):
        if curve is not None:
            pts = np.asarray(curve, dtype=float)
            pts = pts[:, :3, 3] if pts.ndim == 3 else pts.reshape(-1, 3)
            commands.append({"type": "set_object", "path": f"{_ROOT}/{name}",
                             "object": _line(pts, _COLORS[name])})
    if goal is not None:
        g = np.asarray(goal, dtype=float)
        for axis, name in enumerate("xyz"):
            commands.append({"type": "set_object", "path": f"{_ROOT}/goal/{name}", "object":
                             _line([g[:3, 3], g[:3, 3] + size * g[:3, axis]], _COLORS[name],
                                   segments=True)})
    # the camera (MeshCat's frame of it is y up): in front of the motion, looking at it
    centre = poses[:, -1, :3, 3].mean(axis=0)
    commands.append({"type": "set_property", "path": "/Cameras/default/rotated/<object>",
                     "property": "position",
                     "value": [float(centre[0] + 1.7), float(centre[2] + 0.8),
                               float(-centre[1] + 1.2)]})
    bodies = [f"{_ROOT}/body{i}" for i in range(robot.nq)]
    commands.append({"type": "set_animation", "path": "", "options": {"play": True,
                                                                       "repetitions": 1},
                     "animations": [{"path": b, "clip": _tracks(poses[:, i])}
                                    for i, b in enumerate(bodies)]})
    data = {"times": [round(float(t), 6) for t in frames], "bodies": bodies}
    page = _PAGE % {"title": html.escape(title or f"{robot.name}: replay"),
                    "viewer": viewer_script(), "commands": json.dumps(commands),
                    "data": json.dumps(data)}
    out = Path(path)
    out.write_text(page, encoding="utf-8")
    return out


_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>%(title)s</title>
<style>body { margin: 0; } #meshcat-pane { width: 100vw; height: 100vh; overflow: hidden; }
#caption { position: absolute; left: 8px; bottom: 8px; font: 13px sans-serif; color: #333; }</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="caption">%(title)s</div>
<script>%(viewer)s</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var commands = %(commands)s;
for (var i = 0; i < commands.length; i++) { viewer.handle_command(commands[i]); }
window.symse3Replay = Object.assign({viewer: viewer}, %(data)s);
</script>
</body>
</html>
"""
