"""A mesh obstacle of 100,000 vertices: the hull is replaced by an outer polytope of support
planes within max_error (a superset: every vertex inside; its error certified, never below the
true distance from the polytope to the hull), so the Controller builds in seconds and steps on
at most 512 facets; the stated error never below MuJoCo's distance from a corner to the
mesh."""

from __future__ import annotations

import mujoco
import numpy as np

import neuroavoid
from neuroavoid.arm.pa10 import SCENE_XML
from neuroavoid.geometry.shapes import MAX_MESH_FACETS, outer_polytope

R = 0.1  # [m] the points lie on a sphere of this radius


def _sphere_points(n: int) -> np.ndarray:
    p = np.random.default_rng(0).normal(size=(n, 3))
    return p * (R / np.linalg.norm(p, axis=1)[:, None])


def test_the_outer_polytope_contains_the_hull_and_states_its_error():
    points = _sphere_points(100_000)
    shape = outer_polytope(points, 0.003)
    assert shape is not None
    poly, error = shape
    assert poly.n_facets <= MAX_MESH_FACETS
    assert np.all(points @ poly.A.T <= poly.e + 1e-12)  # every point inside: a superset
    # The hull lies in the ball of radius R, so a corner w is at least |w| - R from it: the
    # certified error may not be below that.
    corners = np.linalg.norm(poly.vertices, axis=1)
    assert error >= corners.max() - R - 1e-12
    assert 0 < error <= 0.003


def test_the_stated_error_bounds_mujocos_distance_to_the_hull():
    """A sparse cloud (2000 points: 8 mm apart on the sphere): the nearest-vertex bound cannot
    certify 3 mm, the bound on the hull's triangles can.  Oracle: MuJoCo's distance from a
    small sphere at each corner of the outer polytope to the mesh (its convex hull) is never
    above the stated error."""
    from scipy.spatial import ConvexHull

    points = _sphere_points(2000)
    assert outer_polytope(points, 0.003) is None  # vertices alone: not certified
    shape = outer_polytope(points, 0.003, ConvexHull(points).simplices)
    assert shape is not None
    poly, error = shape
    assert np.all(points @ poly.A.T <= poly.e + 1e-12) and error <= 0.003
    spec = mujoco.MjSpec()
    spec.add_mesh(name="cloud", uservert=points.ravel().tolist())
    spec.worldbody.add_geom(name="m", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="cloud")
    probe = spec.worldbody.add_body(name="p", mocap=True)
    probe.add_geom(name="s", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1e-4, 0, 0])
    model = spec.compile()
    data = mujoco.MjData(model)
    m, s = model.geom("m").id, model.geom("s").id
    worst = 0.0
    for corner in poly.vertices:
        data.mocap_pos[0] = corner
        mujoco.mj_forward(model, data)
        worst = max(worst, mujoco.mj_geomDistance(model, data, s, m, 1.0, None) + 1e-4)
    assert 0.0 < worst <= error + 1e-6, (worst, error)  # float32 mesh vertices: 1e-6 m


def test_a_controller_on_a_100000_vertex_mesh():
    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    spec.add_mesh(name="cloud", uservert=_sphere_points(100_000).ravel().tolist())
    body = spec.worldbody.add_body(name="ob", pos=[0.5, 0.3, 0.6], mocap=True)
    body.add_geom(name="cloud_geom", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="cloud")
    model = spec.compile()
    ctrl = neuroavoid.Controller(model, "ee", ["cloud_geom"])
    frame = ctrl.obstacles[0]
    assert frame.polytope.n_facets <= MAX_MESH_FACETS
    assert 0 < frame.approximation_error <= 0.003
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    out = ctrl.step(data, data.site("ee").xpos.copy(), np.zeros(3))
    assert out.status == "ok" and np.all(np.isfinite(out.distance))
