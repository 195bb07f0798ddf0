"""A hull piece's polytope: the convex hull of one of the arm's collision geoms in the frame
of its body (:mod:`neuroavoid.arm.pieces` makes the pieces)."""

from __future__ import annotations

import mujoco

from neuroavoid.errors import NeuroavoidError
from neuroavoid.geometry.polytope import Polytope

__all__ = ["hull_in_body", "HULL_MAX_ERROR"]

#: [m] largest distance from a circumscribed polytope's point to a cylinder or ellipsoid piece.
HULL_MAX_ERROR = 5e-4

_G = mujoco.mjtGeom


def _geom_hull(model: mujoco.MjModel, geom: int) -> Polytope:
    """The polytope of geom ``geom`` in its own frame: a box or a mesh's convex hull exactly, a
    cylinder or ellipsoid circumscribed within :data:`HULL_MAX_ERROR`."""
    from neuroavoid.geometry.shapes import shape_polytope

    gtype = int(model.geom_type[geom])
    if gtype in (int(_G.mjGEOM_BOX), int(_G.mjGEOM_MESH)):
        return Polytope.from_geom_frame(model, geom)
    kind = {int(_G.mjGEOM_CYLINDER): "cylinder", int(_G.mjGEOM_ELLIPSOID): "ellipsoid"}.get(gtype)
    if kind is None:
        name = model.geom(geom).name or f"#{geom}"
        raise NeuroavoidError(
            f"geom {name!r} of type {_G(gtype).name} cannot be a hull piece (box, mesh, "
            "cylinder, ellipsoid); spheres and capsules are exact pieces"
        )
    size = model.geom_size[geom][: 2 if kind == "cylinder" else 3]
    return shape_polytope(kind, size, HULL_MAX_ERROR).polytope


def hull_in_body(model: mujoco.MjModel, data: mujoco.MjData, geom: int, body: int) -> Polytope:
    """The convex hull of ``geom`` in the frame of ``body`` (a rigid ancestor of the geom's
    body, or that body; ``data``: kinematics current)."""
    local = _geom_hull(model, geom)
    Rb, xb = data.xmat[body].reshape(3, 3), data.xpos[body]
    Rg, xg = data.geom_xmat[geom].reshape(3, 3), data.geom_xpos[geom]
    return local.transformed(Rb.T @ Rg, Rb.T @ (xg - xb))
