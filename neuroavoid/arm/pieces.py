"""Link pieces from the arm's own collision geoms (``links = "geoms"``).

Every collision geom of a body the arm's joints move becomes one link piece, fixed in the
frame of its rigid piece's body (the jointed body it hangs from):

- a sphere: a point piece of the sphere's radius (exact);
- a capsule: a segment piece, its axis and radius (exact);
- a box, mesh, cylinder or ellipsoid: a *hull piece*.  The obstacle distance is measured to
  the geom's convex hull (the shape MuJoCo collides; a mesh's hull; a cylinder or ellipsoid by
  a circumscribed polytope within ``max_error``), by the two-sided GPNN of the compiled core
  (``_hull.c``), whose certified bound is never above the distance to the hull.  The piece's
  segment and radius are a capsule that covers the geom, used only where a cheap bound is
  enough (the broad phase of the obstacle pairs and of the self pairs, whose nearer pairs run
  the same network between the two pieces: ``neuroavoid/control/_self.c``).

:func:`neuroavoid.arm.hulls.hull_in_body` gives a hull piece's polytope in its body's frame.
"""

from __future__ import annotations

import mujoco
import numpy as np

from neuroavoid.arm.adapter import LinkSpec
from neuroavoid.arm.capsules import fit_capsule, geom_balls, rigid_pieces
from neuroavoid.errors import NeuroavoidError

__all__ = ["geom_links"]

_G = mujoco.mjtGeom


def geom_links(model: mujoco.MjModel, data: mujoco.MjData, joint_ids, exclude=()) -> list[LinkSpec]:
    """One link piece per collision geom of the moving bodies (``data``: kinematics current;
    ``exclude``: geom ids left out).  Names: the geom's name, or ``<body>_<k>`` for an unnamed
    one (k counts the body's unnamed pieces from 1); ends are points in the body's frame."""
    links: list[LinkSpec] = []
    for body, geoms in sorted(rigid_pieces(model, joint_ids, exclude).items()):
        body_name = model.body(body).name
        if not body_name:
            raise NeuroavoidError(f"body #{body} on the arm has no name; name it in the MJCF")
        Rb, xb = data.xmat[body].reshape(3, 3), data.xpos[body]

        def local(p, Rb=Rb, xb=xb, body_name=body_name):
            return body_name, tuple((Rb.T @ (np.asarray(p) - xb)).tolist())

        unnamed = 0
        for g in geoms:
            name = model.geom(g).name
            if not name:
                unnamed += 1
                name = f"{body_name}_{unnamed}"
            gtype, size = int(model.geom_type[g]), model.geom_size[g]
            centre, axis = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)[:, 2]
            geom_ref = model.geom(g).name or f"#{g}"
            if gtype == int(_G.mjGEOM_SPHERE):
                links.append(LinkSpec(name, local(centre), None, float(size[0]), body_name,
                                      geom_ref))  # fmt: skip
            elif gtype == int(_G.mjGEOM_CAPSULE):
                a, b = centre - size[1] * axis, centre + size[1] * axis
                links.append(LinkSpec(name, local(a), local(b), float(size[0]), body_name,
                                      geom_ref))  # fmt: skip
            else:
                cover = fit_capsule(*geom_balls(model, data, g), (g,))
                end = None if np.array_equal(cover.a, cover.b) else local(cover.b)
                links.append(LinkSpec(name, local(cover.a), end, cover.radius, body_name,
                                      geom_ref, hull=True))  # fmt: skip
    if not links:
        raise NeuroavoidError(
            "the arm's moving bodies have no collision geoms (contype/conaffinity 0): there is "
            "nothing to protect; give links=[LinkSpec(...)] with the capsules to avoid with"
        )
    return links
