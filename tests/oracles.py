"""Independent references for the tests: MuJoCo's own distance query on the same geometry."""

from __future__ import annotations

import mujoco
import numpy as np

CORE_RADIUS = 1e-4  # [m] capsule radius standing in for a segment


def mujoco_segment_distances(vertex_sets, segments):
    """Segment-to-hull distances and closest points by ``mj_geomDistance``.

    Each hull becomes a mesh geom, each segment a capsule of radius ``CORE_RADIUS``; the capsule's
    signed distance plus the radius is the segment distance (clamped at 0 for penetration).

    Returns:
        dist (k,), obstacle points (k, 3), segment points (k, 3), and the compiled model/data (whose
        mesh geoms are the obstacles as MuJoCo sees them).
    """
    spec = mujoco.MjSpec()
    spec.option.ccd_tolerance = 1e-12
    spec.option.ccd_iterations = 500
    for i, verts in enumerate(vertex_sets):
        spec.add_mesh(name=f"m{i}", uservert=np.asarray(verts, float).ravel().tolist())
        body = spec.worldbody.add_body(name=f"b{i}", mocap=True)
        body.add_geom(name=f"obst{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"m{i}")
        p1, p2 = segments[i]
        seg = spec.worldbody.add_body(name=f"s{i}", mocap=True)
        seg.add_geom(
            name=f"seg{i}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=np.concatenate([p1, p2]).tolist(),
            size=[CORE_RADIUS, 0, 0],
        )
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)  # poses only: no broad phase over 2k geoms
    k = len(vertex_sets)
    dist, obst, segp = np.empty(k), np.empty((k, 3)), np.empty((k, 3))
    fromto = np.zeros(6)
    for i in range(k):
        g1, g2 = model.geom(f"obst{i}").id, model.geom(f"seg{i}").id
        d = mujoco.mj_geomDistance(model, data, g1, g2, 10.0, fromto)
        obst[i] = fromto[:3]
        normal = fromto[3:] - fromto[:3]
        n = np.linalg.norm(normal)
        # The capsule surface point faces the obstacle; the segment lies one radius further on.
        segp[i] = fromto[3:] + (normal / n * CORE_RADIUS if n > 0 else 0.0)
        if d < 0:
            segp[i] = fromto[3:]
        dist[i] = max(0.0, d + CORE_RADIUS)
    return dist, obst, segp, model, data
