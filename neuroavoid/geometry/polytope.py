"""Convex obstacles as polytopes ``A x <= e`` (rows of ``A`` of unit length).

Polytopes are plain data: built from vertices (convex hull), from half-spaces, or from a MuJoCo
box or mesh geom at its current world pose, and moved rigidly with :meth:`Polytope.transformed`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.errors import GeometryError, refuse_foreign

__all__ = ["Polytope", "checked_hull", "pad_polytopes", "pad_vertices"]

# Two hull facets closer than this in (unit normal, offset [m]) are one plane.  Qhull splits a
# face into triangles whose planes differ by rounding; with float32 vertices (MuJoCo meshes) by
# ~1e-8.  Left apart, such near-twins make the GPNN's multipliers huge and stall its residual.
_PLANE_TOL = 1e-6


@dataclass(frozen=True)
class Polytope:
    """A bounded convex polyhedron ``{x : A x <= e}`` with unit-length rows of ``A``.

    Attributes:
        A: outward facet normals, shape (q, 3).
        e: facet offsets, shape (q,), in [m].
        vertices: the vertices, shape (k, 3), in [m], when known.
    """

    A: NDArray[np.float64]
    e: NDArray[np.float64]
    vertices: NDArray[np.float64] | None = None

    @property
    def n_facets(self) -> int:
        return int(self.A.shape[0])

    @classmethod
    @refuse_foreign("Polytope.from_vertices")
    def from_vertices(cls, points: ArrayLike) -> Polytope:
        """Convex hull of points, shape (k, 3) with k >= 4 not all coplanar.

        Raises:
            GeometryError: NaN or infinite coordinates, fewer than 4 points, or a flat point set.
        """
        return cls.from_hull(*checked_hull(points))

    @classmethod
    def from_hull(cls, points: NDArray[np.float64], hull: Any) -> Polytope:
        """The polytope of ``hull`` (a ``scipy.spatial.ConvexHull`` of ``points`` (k, 3)), its
        coplanar triangles merged into one plane each."""
        eq = _unique_planes(hull.equations)
        return cls(A=eq[:, :3].copy(), e=-eq[:, 3].copy(), vertices=points[hull.vertices].copy())

    @classmethod
    @refuse_foreign("Polytope.from_halfspaces")
    def from_halfspaces(cls, A: ArrayLike, e: ArrayLike) -> Polytope:
        """Polytope from ``A x <= e``; rows are normalised.

        Raises:
            GeometryError: NaN, zero rows, an empty set, a set with no interior, an unbounded set.
        """
        from scipy.optimize import linprog

        A_arr = np.asarray(A, dtype=float)
        e_arr = np.asarray(e, dtype=float)
        if A_arr.ndim != 2 or A_arr.shape[1] != 3 or e_arr.shape != (A_arr.shape[0],):
            raise GeometryError(
                f"need A of shape (q, 3) and e of shape (q,); got A.shape={A_arr.shape} "
                f"e.shape={e_arr.shape}"
            )
        if not (np.all(np.isfinite(A_arr)) and np.all(np.isfinite(e_arr))):
            raise GeometryError("A or e contains NaN or infinite entries")
        norms = np.linalg.norm(A_arr, axis=1)
        if np.any(norms < 1e-12):
            raise GeometryError(f"rows {np.flatnonzero(norms < 1e-12).tolist()} of A are zero")
        A_arr, e_arr = A_arr / norms[:, None], e_arr / norms
        # Chebyshev ball: max r s.t. A x + r <= e.  r <= 0 means empty or flat.
        res = linprog(
            c=[0, 0, 0, -1.0],
            A_ub=np.hstack([A_arr, np.ones((len(A_arr), 1))]),
            b_ub=e_arr,
            bounds=[(None, None)] * 3 + [(None, 1e6)],
        )
        if res.status != 0 or res.x[3] <= 1e-9:
            raise GeometryError("A x <= e is empty or has no interior (Chebyshev radius <= 0)")
        for axis in range(3):
            for sign in (1.0, -1.0):
                c = np.zeros(3)
                c[axis] = -sign
                probe = linprog(c=c, A_ub=A_arr, b_ub=e_arr, bounds=[(None, None)] * 3)
                if probe.status == 3:
                    raise GeometryError(
                        f"A x <= e is unbounded along {'+-'[sign < 0]}{'xyz'[axis]}; "
                        "an obstacle must be a bounded polyhedron"
                    )
        return cls(A=A_arr, e=e_arr)

    @classmethod
    @refuse_foreign("Polytope.box")
    def box(cls, half_sizes: ArrayLike, pos: ArrayLike = (0, 0, 0), rot: ArrayLike | None = None):
        """Box with the given half sizes [m], centred at ``pos``, axes the columns of ``rot``."""
        half = np.asarray(half_sizes, dtype=float)
        if half.shape != (3,) or not np.all(np.isfinite(half)) or np.any(half <= 0):
            raise GeometryError(f"box half sizes must be 3 positive numbers, got {half}")
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        local = cls.from_vertices(corners * half)
        return local.transformed(np.eye(3) if rot is None else rot, pos)

    @classmethod
    @refuse_foreign("Polytope.from_geom_frame")
    def from_geom_frame(cls, model: mujoco.MjModel, geom: int) -> Polytope:
        """A MuJoCo ``box`` or ``mesh`` geom (a mesh: its convex hull) in the geom's own frame.

        Raises:
            GeometryError: the geom is of another type.
        """
        gtype = int(model.geom_type[geom])
        if gtype == int(mujoco.mjtGeom.mjGEOM_BOX):
            return cls.box(model.geom_size[geom])
        if gtype == int(mujoco.mjtGeom.mjGEOM_MESH):
            mesh = int(model.geom_dataid[geom])
            start, count = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
            return cls.from_vertices(model.mesh_vert[start : start + count].astype(float))
        name = model.geom(geom).name or f"#{geom}"
        raise GeometryError(
            f"geom {name!r} has type {mujoco.mjtGeom(gtype).name}; only box and mesh geoms "
            "are polytopes"
        )

    @classmethod
    @refuse_foreign("Polytope.from_geom")
    def from_geom(cls, model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> Polytope:
        """A MuJoCo ``box`` or ``mesh`` geom at its current world pose (``data.geom_x*``).

        Raises:
            GeometryError: the geom is of another type.
        """
        local = cls.from_geom_frame(model, geom)
        return local.transformed(data.geom_xmat[geom].reshape(3, 3), data.geom_xpos[geom])

    def transformed(self, rot: ArrayLike, pos: ArrayLike) -> Polytope:
        """The polytope moved rigidly: ``x_world = rot @ x + pos``."""
        R = np.asarray(rot, dtype=float).reshape(3, 3)
        t = np.asarray(pos, dtype=float).reshape(3)
        A = self.A @ R.T
        verts = None if self.vertices is None else self.vertices @ R.T + t
        return Polytope(A=A, e=self.e + A @ t, vertices=verts)

    def vertex_array(self) -> NDArray[np.float64]:
        """The vertices (k, 3) [m]: as given, or computed from ``A x <= e`` (half-space
        intersection around the Chebyshev centre)."""
        from scipy.optimize import linprog
        from scipy.spatial import HalfspaceIntersection

        if self.vertices is not None:
            return np.asarray(self.vertices, dtype=float)
        norms = np.linalg.norm(self.A, axis=1)
        c = np.zeros(4)
        c[3] = -1.0  # maximise the inscribed radius r: A x + r |a| <= e
        lp = linprog(
            c, A_ub=np.c_[self.A, norms], b_ub=self.e, bounds=[(None, None)] * 3 + [(0, None)]
        )
        if lp.status != 0 or lp.x[3] <= 0:
            raise GeometryError("A x <= e has no interior: an obstacle must have a volume")
        halfspaces = np.c_[self.A, -self.e]
        pts = HalfspaceIntersection(halfspaces, lp.x[:3]).intersections
        return np.unique(np.round(pts, 12), axis=0)

    def contains(self, point: ArrayLike, tol: float = 1e-12) -> bool:
        return bool(np.all(self.A @ np.asarray(point, dtype=float) <= self.e + tol))


def checked_hull(points: ArrayLike) -> tuple[NDArray[np.float64], Any]:
    """``(points as a (k, 3) float array, their scipy ConvexHull)``.

    Raises:
        GeometryError: NaN or infinite coordinates, fewer than 4 points, or a flat point set.
    """
    from scipy.spatial import ConvexHull, QhullError

    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise GeometryError(f"vertices must have shape (k, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise GeometryError("obstacle vertices contain NaN or infinite coordinates")
    if len(pts) < 4:
        raise GeometryError(
            f"a convex obstacle needs at least 4 non-coplanar vertices, got {len(pts)}"
        )
    try:
        hull = ConvexHull(pts)
    except QhullError as exc:
        raise GeometryError(
            "obstacle vertices span no volume (all coplanar or collinear); give at least 4 "
            "non-coplanar points"
        ) from exc
    if hull.volume < 1e-12:
        raise GeometryError(f"obstacle has no volume ({hull.volume:.3g} m^3)")
    return pts, hull


def _unique_planes(eq: NDArray[np.float64]) -> NDArray[np.float64]:
    """Drop duplicate facet planes (Qhull triangulates coplanar faces): greedy, in order, a
    row is kept unless an earlier kept row is within ``_PLANE_TOL`` of it (inf-norm).  The
    close pairs come from a k-d tree (Chebyshev metric), so this is O(n log n), not O(n^2)."""
    from scipy.spatial import cKDTree

    if len(eq) < 2:
        return eq.copy()
    pairs = cKDTree(eq).query_pairs(r=_PLANE_TOL, p=np.inf, output_type="ndarray")
    if len(pairs):
        dist = np.abs(eq[pairs[:, 0]] - eq[pairs[:, 1]]).max(axis=1)
        pairs = np.sort(pairs[dist < _PLANE_TOL], axis=1)  # (earlier, later)
    kept = np.ones(len(eq), dtype=bool)
    for i, j in sorted(map(tuple, pairs), key=lambda ij: (ij[1], ij[0])):
        if kept[i]:  # row i < j is final: the greedy pass drops j
            kept[j] = False
    return eq[kept].copy()


def pad_polytopes(polytopes: list[Polytope], n_facets: int | None = None):
    """Stack polytopes into arrays ``A (P, q, 3)``, ``e (P, q)``, padding with inert rows.

    A padding row is ``0 . x <= 1``: always satisfied, so it never acts in the GPNN.
    """
    q = max(p.n_facets for p in polytopes) if n_facets is None else n_facets
    A = np.zeros((len(polytopes), q, 3))
    e = np.ones((len(polytopes), q))
    for i, p in enumerate(polytopes):
        if p.n_facets > q:
            raise GeometryError(f"polytope {i} has {p.n_facets} facets, more than {q=}")
        A[i, : p.n_facets] = p.A
        e[i, : p.n_facets] = p.e
    return A, e


def pad_vertices(polytopes: list[Polytope], n_vertices: int | None = None) -> NDArray[np.float64]:
    """Stack the polytopes' vertices into (P, k, 3), padding by repeating each one's first
    vertex (which changes no support value)."""
    verts = [p.vertex_array() for p in polytopes]
    k = max(len(v) for v in verts) if n_vertices is None else n_vertices
    out = np.zeros((len(verts), k, 3))
    for i, v in enumerate(verts):
        out[i, : len(v)] = v
        out[i, len(v) :] = v[0]
    return out
