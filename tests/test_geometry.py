"""Convex obstacles as A x <= e: construction, rigid motion, bad geometry."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from neuroavoid import GeometryError
from neuroavoid.geometry.polytope import Polytope, pad_polytopes
from neuroavoid.sim.scenes import PAPER_TETRAHEDRON


def test_hull_rows_are_unit_and_contain_the_vertices():
    """From vertices: unit rows, every vertex on or inside every facet, centroid strictly inside."""
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(20, 3))
    poly = Polytope.from_vertices(pts)
    np.testing.assert_allclose(np.linalg.norm(poly.A, axis=1), 1.0)
    assert np.all(poly.A @ pts.T <= poly.e[:, None] + 1e-12)
    assert np.all(poly.A @ pts.mean(axis=0) < poly.e)


def test_box_has_six_facets_after_merging_coplanar_triangles():
    """Qhull's triangulated box faces are merged into the 6 planes of the box."""
    assert Polytope.box([0.1, 0.2, 0.3]).n_facets == 6
    assert Polytope.from_vertices(PAPER_TETRAHEDRON).n_facets == 4


def test_rigid_motion_moves_points_consistently():
    """x in P  <=>  R x + p in P.transformed(R, p)."""
    rng = np.random.default_rng(1)
    poly = Polytope.from_vertices(PAPER_TETRAHEDRON)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    R = q * np.sign(np.linalg.det(q))
    p = rng.normal(size=3)
    moved = poly.transformed(R, p)
    for x in rng.normal(scale=0.2, size=(200, 3)) + PAPER_TETRAHEDRON.mean(axis=0):
        assert poly.contains(x) == moved.contains(R @ x + p)


def test_box_geom_matches_mujoco_geometry():
    """A MuJoCo box geom at a rotated pose: its corners (from MuJoCo's pose) lie on the polytope."""
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(pos=[0.3, -0.2, 0.5], quat=[0.9, 0.1, 0.3, 0.2])
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 0.1, 0.15])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    poly = Polytope.from_geom(model, data, 0)
    R, c = data.geom_xmat[0].reshape(3, 3), data.geom_xpos[0]
    corner = c + R @ np.array([0.05, 0.1, 0.15])
    assert np.isclose(np.max(poly.A @ corner - poly.e), 0.0, atol=1e-12)
    assert poly.contains(c) and not poly.contains(c + R @ np.array([0.06, 0, 0]))


def test_non_polytope_geom_is_rejected():
    """A sphere geom is not a polytope: the error names its type."""
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(name="ball", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0])
    model = spec.compile()
    data = mujoco.MjData(model)
    with pytest.raises(GeometryError, match="'ball'.*SPHERE"):
        Polytope.from_geom(model, data, 0)


@pytest.mark.parametrize(
    ("points", "match"),
    [
        (np.zeros((3, 3)), "at least 4"),
        (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]]), "no volume"),
        (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, np.nan]]), "NaN"),
        (np.zeros((4, 2)), "shape"),
    ],
)
def test_bad_vertices_are_rejected(points, match):
    """Fewer than 4 points, coplanar points, NaN and wrong shapes raise GeometryError."""
    with pytest.raises(GeometryError, match=match):
        Polytope.from_vertices(points)


def test_halfspaces_empty_unbounded_and_valid():
    """A x <= e: an empty set and an unbounded set are rejected; a cube is accepted."""
    cube_A = np.vstack([np.eye(3), -np.eye(3)])
    cube = Polytope.from_halfspaces(2 * cube_A, 2 * np.ones(6))  # rows get normalised
    np.testing.assert_allclose(cube.e, 1.0)
    with pytest.raises(GeometryError, match="empty"):
        Polytope.from_halfspaces([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], [-1, -1, 1, 1])
    with pytest.raises(GeometryError, match="unbounded"):
        Polytope.from_halfspaces(np.eye(3), np.ones(3))


def test_padding_rows_are_inert():
    """Padded rows read 0 . x <= 1, true everywhere."""
    A, e = pad_polytopes([Polytope.box([1, 1, 1]), Polytope.from_vertices(PAPER_TETRAHEDRON)])
    assert A.shape == (2, 6, 3)
    np.testing.assert_array_equal(A[1, 4:], 0.0)
    np.testing.assert_array_equal(e[1, 4:], 1.0)


def test_plane_deduplication_is_the_greedy_rule():
    """The k-d tree de-duplication keeps exactly the planes of the greedy rule (a plane is kept
    unless an earlier kept one is within the tolerance, inf-norm), on shuffled sets of planes
    repeated with noise around the tolerance."""
    from neuroavoid.geometry import polytope

    tol = polytope._PLANE_TOL

    def greedy(eq):
        kept = []
        for row in eq:
            if not kept or np.abs(np.array(kept) - row).max(axis=1).min() >= tol:
                kept.append(row)
        return np.array(kept)

    rng = np.random.default_rng(1)
    for _ in range(300):
        base = rng.normal(size=(rng.integers(1, 30), 4))
        eq = np.repeat(base, rng.integers(1, 4, size=len(base)), axis=0)
        eq = eq + rng.uniform(-1.5, 1.5, size=eq.shape) * tol * rng.uniform(0, 1)
        rng.shuffle(eq)
        assert np.array_equal(polytope._unique_planes(eq), greedy(eq))
