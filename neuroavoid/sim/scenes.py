"""Scene building: the PA10 scene with mocap polytope obstacles, and the paper's obstacle path."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.arm.pa10 import SCENE_XML
from neuroavoid.errors import GeometryError
from neuroavoid.geometry.polytope import Polytope
from neuroavoid.geometry.shapes import MAX_MESH_FACETS

__all__ = [
    "OBSTACLE_GEOM",
    "PAPER_TETRAHEDRON",
    "add_mocap_polytope",
    "pa10_scene_with_obstacle",
    "ends_in_body",
]

#: Tetrahedron vertices at t = 0 in the paper's frame, in [m].
PAPER_TETRAHEDRON = np.array(
    [[-0.4, 0.0, 0.2], [-0.3, 0.0, 0.2], [-0.35, -0.1, 0.2], [-0.35, -0.05, 0.4]]
)


#: Collision and look of obstacle geoms: they collide with the arm (contype 1, conaffinity 2,
#: like the floor).
OBSTACLE_GEOM = {"contype": 1, "conaffinity": 2, "rgba": [0.9, 0.4, 0.1, 0.8]}


def add_mocap_polytope(
    spec: mujoco.MjSpec,
    name: str,
    vertices: ArrayLike,
    pos: ArrayLike = (0, 0, 0),
    quat: ArrayLike = (1, 0, 0, 0),
) -> Polytope:
    """Add a mocap body ``name`` holding the convex hull of ``vertices`` (body frame) as a mesh.

    The geom's collision and look are :data:`OBSTACLE_GEOM`.  Returns the polytope in the body
    frame; move it with ``Polytope.transformed(R, data.mocap_pos[...])``.
    """
    pts = np.asarray(vertices, dtype=float)
    if pts.ndim == 2 and len(pts) > MAX_MESH_FACETS and np.isfinite(pts).all():
        poly = _hull_of_many(pts)  # the geom's polytope is built from the model (reduced)
    else:
        poly = Polytope.from_vertices(pts)
    spec.add_mesh(name=f"{name}_mesh", uservert=np.asarray(poly.vertices).ravel().tolist())
    body = spec.worldbody.add_body(
        name=name,
        mocap=True,
        pos=np.asarray(pos, dtype=float).tolist(),
        quat=np.asarray(quat, dtype=float).tolist(),
    )
    body.add_geom(
        name=f"{name}_geom",
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname=f"{name}_mesh",
        **OBSTACLE_GEOM,
    )
    return poly


def pa10_scene_with_obstacle(
    vertices: ArrayLike, pos: ArrayLike = (0, 0, 0), scene: Path = SCENE_XML
) -> tuple[mujoco.MjModel, Polytope]:
    """The PA10 scene plus one mocap polytope named ``obstacle`` at ``pos``."""
    spec = mujoco.MjSpec.from_file(str(scene))
    poly = add_mocap_polytope(spec, "obstacle", vertices, pos)
    return spec.compile(), poly


def ends_in_body(prepared) -> list[tuple[list[float], list[float]]]:
    """Each link's two ends in the frame of its body (for its probe geom), whatever they are
    given as (sites or bodies anywhere, or points in a body's frame)."""
    model = prepared.spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    arm = prepared.adapter(model)
    out = []
    for seg, body in zip(arm.segments(data), arm.link_body_ids, strict=True):
        R, x = data.xmat[body].reshape(3, 3), data.xpos[body]
        out.append(((R.T @ (seg[0] - x)).tolist(), (R.T @ (seg[1] - x)).tolist()))
    return out


def _hull_of_many(points: NDArray[np.float64]) -> Polytope:
    """The hull of a large point cloud as its triangles' planes and its vertices (no merging of
    coplanar triangles: seconds for 100,000 points), or a GeometryError for a flat cloud."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points)
    except QhullError as exc:
        raise GeometryError(f"obstacle vertices are flat or degenerate: {exc}") from None
    return Polytope(
        A=hull.equations[:, :3], e=-hull.equations[:, 3], vertices=points[hull.vertices]
    )
