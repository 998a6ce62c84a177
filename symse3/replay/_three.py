"""three.js geometries for the 3D replay (:mod:`symse3.replay`): the primitives and mesh
buffers that the URDF and MJCF shapes are made of, and the budget of embedded meshes."""

from __future__ import annotations

import numpy as np

__all__ = ["MAX_MESH_BYTES", "Z_TO_Y", "box", "sphere", "cylinder", "points"]

#: The largest total size of the visual meshes the replay embeds (bytes).
MAX_MESH_BYTES = 2_000_000
#: three.js cylinders lie along y; URDF's and MuJoCo's along z
Z_TO_Y = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])


def box(x: float, y: float, z: float) -> dict:
    """A three.js box of full sides x, y, z."""
    return {"type": "BoxGeometry", "width": x, "height": y, "depth": z}


def sphere(radius: float) -> dict:
    return {"type": "SphereGeometry", "radius": radius, "widthSegments": 16,
            "heightSegments": 12}


def cylinder(radius: float, length: float) -> dict:
    """A three.js cylinder (along its y axis: turn it by :data:`Z_TO_Y`)."""
    return {"type": "CylinderGeometry", "radiusTop": radius, "radiusBottom": radius,
            "height": length, "radialSegments": 24}


def points(xyz: np.ndarray, decimals: int = 5) -> dict:
    """A three.js buffer geometry of (n, 3) points: triangle corners for a mesh, the vertices
    of a line."""
    return {"type": "BufferGeometry", "data": {"attributes": {"position": {
        "itemSize": 3, "type": "Float32Array", "normalized": False,
        "array": [round(float(v), decimals) for v in np.ravel(xyz)]}}}}
