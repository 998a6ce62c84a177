"""The shapes of an MJCF robot for the 3D replay (:mod:`symse3.replay`): its geoms, as MuJoCo
compiled them.

MuJoCo's compiled model has every geom's type, size and pose in its body's frame, and the
meshes already read (vertices and faces, in the geom's frame). The visual geoms are those that
collide with nothing (``contype = conaffinity = 0``, Menagerie's ``visual`` class); they are
drawn when their meshes fit in :data:`symse3.replay._three.MAX_MESH_BYTES`, else the
collision geoms (often primitives), as for a URDF. A body of the file is a frame of the robot's
reduced model (``Robot.from_mjcf``: bodies fixed or locked to a moving body keep their frame
there), so every geom lands on the body of :func:`symse3.robot.algorithms.link_poses` that
carries it. Meshes beyond that size in all are left out (the primitives stay).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from symse3.replay import _three as geometry

__all__ = ["shapes"]

def _pose(pos, quat) -> np.ndarray:
    T = np.eye(4)
    w, x, y, z = (float(v) for v in quat)
    T[:3, :3] = pin.Quaternion(w, x, y, z).normalized().matrix()
    T[:3, 3] = pos
    return T


def _primitive(kind: int, size: np.ndarray) -> list[tuple[dict, np.ndarray]]:
    """Three.js geometries (and corrections in the geom's frame) of a MuJoCo primitive:
    sphere 2, capsule 3, ellipsoid 4, cylinder 5, box 6 (mjtGeom); planes and height fields
    none."""
    r = float(size[0])
    if kind == 2:
        return [(geometry.sphere(r), np.eye(4))]
    if kind == 4:   # a unit sphere scaled by the three semi-axes
        return [(geometry.sphere(1.0), np.diag([*map(float, size[:3]), 1.0]))]
    if kind in (3, 5):   # along z, half-length size[1]; a capsule has a sphere at each end
        out = [(geometry.cylinder(r, 2 * float(size[1])), geometry.Z_TO_Y)]
        if kind == 3:
            for end in (1, -1):
                cap = np.eye(4)
                cap[2, 3] = end * float(size[1])
                out.append((geometry.sphere(r), cap))
        return out
    if kind == 6:
        return [(geometry.box(*(2 * float(v) for v in size[:3])), np.eye(4))]
    return []


def _mesh(m, geom: int) -> dict:
    k = int(m.geom_dataid[geom])
    vertices = m.mesh_vert[m.mesh_vertadr[k]:m.mesh_vertadr[k] + m.mesh_vertnum[k]]
    faces = m.mesh_face[m.mesh_faceadr[k]:m.mesh_faceadr[k] + m.mesh_facenum[k]]
    return geometry.points(np.asarray(vertices, dtype=np.float32)[faces.ravel()])


def shapes(robot, path) -> list[tuple[int, dict, np.ndarray]]:
    """``(body index, three.js geometry, 4x4 pose in the body's frame)`` of the robot's MJCF
    geoms (module docstring); body -1 is the root."""
    import mujoco  # noqa: PLC0415 (a default dependency, imported where used)

    m = mujoco.MjModel.from_xml_path(str(path))
    visual = [g for g in range(m.ngeom) if m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0]
    collision = [g for g in range(m.ngeom) if g not in set(visual)]

    def mesh_bytes(geoms):
        return sum(36 * int(m.mesh_facenum[m.geom_dataid[g]]) for g in geoms
                   if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH)

    max_bytes = geometry.MAX_MESH_BYTES
    chosen = visual if visual and (mesh_bytes(visual) <= max_bytes or not collision) \
        else collision
    model, out, budget = robot.pin_model, [], max_bytes
    for g in chosen:
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g]))
        if not name or not model.existFrame(name):   # the world's own geoms (a floor)
            continue
        frame = model.frames[model.getFrameId(name)]
        body = robot.chain.body_of[int(frame.parentJoint)]
        place = frame.placement.homogeneous @ _pose(m.geom_pos[g], m.geom_quat[g])
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            k = int(m.geom_dataid[g])
            cost = 36 * int(m.mesh_facenum[k])   # 9 float32 per triangle
            if cost <= budget:
                budget -= cost
                out.append((body, _mesh(m, g), place))
            continue
        out += [(body, shape, place @ fix) for shape, fix in
                _primitive(int(m.geom_type[g]), m.geom_size[g])]
    return out
