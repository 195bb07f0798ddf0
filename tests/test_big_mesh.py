"""A mesh obstacle of 100,000 vertices: the hull is replaced by an outer polytope of support
planes within max_error (a superset: every vertex inside; its error certified, never below the
true distance from the polytope to the hull), so the Controller builds in seconds and steps on
at most 512 facets; a sparse mesh, where the bound cannot certify max_error, keeps its exact
hull."""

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


def test_a_sparse_cloud_keeps_its_exact_hull():
    assert outer_polytope(_sphere_points(2000), 0.003) is None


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
