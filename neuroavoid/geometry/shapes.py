"""Obstacle shapes: spheres and capsules exactly (the GPNN projects onto them in closed form,
:class:`neuroavoid.reference.exact.ExactGPNN`); everything else as a polytope, exact for boxes and
convex
meshes, a circumscribed polyhedron with a stated error for ellipsoids and cylinders.

The polytope GPNN works on ``A x <= e``.  An ellipsoid or cylinder (and a sphere or capsule when
exact shapes are turned off) is replaced
by a polytope that *contains* it, so the distance the controller sees is never larger than the
real one (the avoidance is conservative); the error is the largest distance from a point of
the polytope to the shape, an upper bound on how much closer the controller thinks the
obstacle is.  The ground truth (``mj_geomDistance``, contacts) always uses the exact MuJoCo
geom.

All shapes are in the geom's own frame (MuJoCo conventions: ``size`` is the sphere's radius;
the capsule's radius and half length, and the cylinder's radius and half height, along z; the
ellipsoid's three semi-axes; the box's three half sizes).
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.errors import GeometryError
from neuroavoid.geometry.polytope import Polytope, checked_hull

__all__ = [
    "SHAPES",
    "SHAPE_SIZES",
    "EXACT_SHAPES",
    "ExactShape",
    "geom_exact",
    "NonConvexMeshWarning",
    "ShapePolytope",
    "shape_polytope",
    "geom_polytope",
    "outer_polytope",
    "vertices_polytope",
    "MAX_MESH_FACETS",
    "check_convex_mesh",
]

SHAPES = ("box", "sphere", "capsule", "cylinder", "ellipsoid")
#: Number of MuJoCo ``size`` values of each primitive.
SHAPE_SIZES = {"box": 3, "sphere": 1, "capsule": 2, "cylinder": 2, "ellipsoid": 3}
_MAX_DIRECTIONS = 4096
#: Primitives the GPNN handles exactly (closed-form projections, no facets).
EXACT_SHAPES = ("sphere", "capsule")


class NonConvexMeshWarning(UserWarning):
    """A mesh obstacle is not convex: its convex hull is used (as MuJoCo's collision does)."""


class ShapePolytope(NamedTuple):
    polytope: Polytope  # in the geom frame
    error: float  # [m] largest distance from a polytope point to the shape (0: exact)


def _sphere_directions(n: int) -> NDArray[np.float64]:
    """``n`` nearly uniform unit vectors (Fibonacci lattice)."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5**0.5) * i
    rho = np.sqrt(1 - z * z)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)


def _unit_ball_cover(rel_error: float) -> tuple[NDArray[np.float64], float]:
    """Vertices of a polytope containing the unit ball, and ``rho - 1`` where ``rho`` is its
    largest vertex norm (<= ``rel_error``)."""
    from scipy.spatial import ConvexHull

    n = 12
    while n <= _MAX_DIRECTIONS:
        dirs = _sphere_directions(n)
        hull = ConvexHull(dirs)
        inradius = float(np.min(-hull.equations[:, 3]))  # nearest facet plane to the centre
        rho = 1.0 / inradius  # scaled so that every facet is at distance >= 1
        if rho - 1 <= rel_error:
            return dirs * rho, rho - 1
        n = int(n * 1.5)
    raise GeometryError(
        f"approximation error {rel_error:.3g} (relative) needs more than {_MAX_DIRECTIONS} "
        "directions; allow a larger max_error"
    )


def shape_polytope(kind: str, size, max_error: float = 0.003) -> ShapePolytope:
    """A polytope containing the MuJoCo primitive ``kind`` of ``size``, with error <= ``max_error``.

    Raises:
        GeometryError: unknown kind, wrong number of sizes, non-positive or NaN sizes, or a
            non-positive ``max_error``.
    """
    if kind not in SHAPES:
        raise GeometryError(f"unknown obstacle shape {kind!r}; choose one of {SHAPES}")
    s = np.asarray(size, dtype=float).ravel()
    if s.size != SHAPE_SIZES[kind]:
        raise GeometryError(
            f"a {kind} needs {SHAPE_SIZES[kind]} size values (MuJoCo's geom size), got {s.tolist()}"
        )
    if not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise GeometryError(f"{kind} sizes must be positive numbers [m], got {s.tolist()}")
    if not (np.isfinite(max_error) and max_error > 0):
        raise GeometryError(f"max_error must be a positive length [m], got {max_error}")
    if kind == "box":
        return ShapePolytope(Polytope.box(s), 0.0)
    if kind == "cylinder":
        r, h = s
        n = 6
        while r * (1 / np.cos(np.pi / n) - 1) > max_error:
            n += 1
        ang = 2 * np.pi * np.arange(n) / n
        ring = np.stack([np.cos(ang), np.sin(ang)], axis=1) * r / np.cos(np.pi / n)
        verts = np.vstack([np.c_[ring, np.full(n, z)] for z in (-h, h)])
        return ShapePolytope(Polytope.from_vertices(verts), r * (1 / np.cos(np.pi / n) - 1))
    if kind == "sphere":
        unit, rel = _unit_ball_cover(max_error / s[0])
        return ShapePolytope(Polytope.from_vertices(unit * s[0]), float(s[0] * rel))
    if kind == "ellipsoid":
        # D (unit-ball cover) contains the ellipsoid D (unit ball); a point D u with |u| <= rho
        # is within max(s) (rho - 1) of the ellipsoid (the point D u / |u| is on it).
        unit, rel = _unit_ball_cover(max_error / s.max())
        return ShapePolytope(Polytope.from_vertices(unit * s), float(s.max() * rel))
    r, h = s  # capsule: the ball cover swept along z
    unit, rel = _unit_ball_cover(max_error / r)
    verts = np.vstack([unit * r + [0, 0, z] for z in (-h, h)])
    return ShapePolytope(Polytope.from_vertices(verts), float(r * rel))


class ExactShape(NamedTuple):
    """A sphere or capsule in its geom frame: centred at the origin, a capsule's axis along z."""

    kind: str  # "sphere" or "capsule"
    radius: float  # [m]
    half_length: float  # [m] of the capsule's axis segment (0 for a sphere)


def geom_exact(model: mujoco.MjModel, geom: int) -> ExactShape | None:
    """The exact shape of a sphere or capsule geom, or None for any other geom type."""
    gtype = int(model.geom_type[geom])
    size = model.geom_size[geom]
    if gtype == int(mujoco.mjtGeom.mjGEOM_SPHERE):
        return ExactShape("sphere", float(size[0]), 0.0)
    if gtype == int(mujoco.mjtGeom.mjGEOM_CAPSULE):
        return ExactShape("capsule", float(size[0]), float(size[1]))
    return None


def geom_polytope(model: mujoco.MjModel, geom: int, max_error: float = 0.003) -> ShapePolytope:
    """The polytope of a MuJoCo geom in its own frame (mesh: its convex hull, with a
    :class:`NonConvexMeshWarning` when the mesh is not convex).

    Raises:
        GeometryError: planes, height fields and other unbounded or unsupported types.
    """
    gtype = mujoco.mjtGeom(int(model.geom_type[geom]))
    name = model.geom(geom).name or f"#{geom}"
    if gtype == mujoco.mjtGeom.mjGEOM_MESH:
        from scipy.spatial import ConvexHull

        mesh = int(model.geom_dataid[geom])
        start, count = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
        points = model.mesh_vert[start : start + count].astype(float)
        hull = ConvexHull(points)
        check_convex_mesh(model, mesh, f"geom {name!r}", hull.volume)
        if len(hull.simplices) > 2 * MAX_MESH_FACETS:  # (coplanar triangles merge later)
            outer = outer_polytope(points, max_error, hull.simplices)
            if outer is not None:
                return outer
        return ShapePolytope(Polytope.from_geom_frame(model, geom), 0.0)
    kinds = {
        mujoco.mjtGeom.mjGEOM_BOX: "box",
        mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
        mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule",
        mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder",
        mujoco.mjtGeom.mjGEOM_ELLIPSOID: "ellipsoid",
    }
    if gtype not in kinds:
        raise GeometryError(
            f"geom {name!r} has type {gtype.name}; an obstacle must be a bounded convex shape "
            f"(box, mesh, {', '.join(SHAPES[1:])})"
        )
    kind = kinds[gtype]
    return shape_polytope(kind, model.geom_size[geom][: SHAPE_SIZES[kind]], max_error)


#: A mesh whose hull has more facets than this (a scanned part, 100,000 vertices) is avoided by
#: an outer polytope of support planes instead where that is certified within ``max_error``
#: (:func:`outer_polytope`, its error stated): the controller's cost grows with an obstacle's
#: facets, and merging the hull's own planes costs seconds.
MAX_MESH_FACETS = 512


def outer_polytope(
    points: NDArray[np.float64], max_error: float, triangles: NDArray[np.intp] | None = None
) -> ShapePolytope | None:
    """A polytope that contains the convex hull of ``points`` (n, 3): the support planes of the
    hull along 32, 64, ... nearly uniform directions (at most :data:`MAX_MESH_FACETS`), as few
    as keep it within ``max_error`` [m] of the hull; None if even the most do not certify that.
    Its error is certified: the distance from the polytope to the hull is largest at a polytope
    vertex, and there it is at most its distance to any point of the hull: the nearest hull
    vertex, or with the hull's ``triangles`` (indices into ``points``) the nearest point of the
    triangles around its 8 nearest hull vertices (tight where the hull has large faces)."""
    from scipy.spatial import HalfspaceIntersection, cKDTree

    used = np.unique(triangles) if triangles is not None else np.arange(len(points))
    hull_points = points[used]
    tree, centre = cKDTree(hull_points), hull_points.mean(axis=0)
    k = 32
    while True:
        A = _sphere_directions(k)
        e = (hull_points @ A.T).max(axis=0)  # each plane touches the hull: the hull is inside
        corners = HalfspaceIntersection(np.hstack([A, -e[:, None]]), centre).intersections
        near, idx = tree.query(corners, k=min(8, len(used)))
        nearest = np.atleast_2d(near.T).T[:, 0]
        error = float(nearest.max())
        if (
            triangles is not None
            and error > max_error
            and _separation(corners, hull_points, centre, nearest) <= max_error  # else it fails
        ):
            error = _triangle_bound(corners, points, triangles, used[np.atleast_2d(idx.T).T])
        if error <= max_error:
            return ShapePolytope(Polytope(A=A, e=e, vertices=corners), error)
        if 2 * k > MAX_MESH_FACETS:
            return None
        k *= 2


def vertices_polytope(points: ArrayLike, max_error: float = 0.003) -> ShapePolytope:
    """The convex hull of ``points`` (k, 3), as a mesh's is taken (:func:`geom_polytope`): a
    hull of more than ``2 * MAX_MESH_FACETS`` triangles (a scanned cloud) becomes the outer
    polytope of support planes within ``max_error`` [m] (:func:`outer_polytope`: every point
    inside, its certified error stated) where that is certified, else the exact hull.

    Raises:
        GeometryError: NaN or infinite coordinates, fewer than 4 points, a flat point set, or
            (for a hull to reduce) a ``max_error`` that is not a positive length.
    """
    pts, hull = checked_hull(points)
    if len(hull.simplices) > 2 * MAX_MESH_FACETS:  # (coplanar triangles merge later)
        if not (np.isfinite(max_error) and max_error > 0):
            raise GeometryError(f"max_error must be a positive length [m], got {max_error}")
        outer = outer_polytope(pts, max_error, hull.simplices)
        if outer is not None:
            return outer
    return ShapePolytope(Polytope.from_hull(pts, hull), 0.0)


def _separation(corners, points, centre, nearest) -> float:
    """A lower bound on the largest distance from ``corners`` to the hull of ``points``: the
    height of the 8 corners farthest from their ``nearest`` hull vertex above the hull's
    support plane normal to their direction from ``centre`` (the hull lies below that plane).
    Above ``max_error``, no upper bound can certify."""
    far = corners[np.argsort(nearest)[-8:]]
    u = far - centre
    u /= np.linalg.norm(u, axis=1)[:, None]
    return float((np.einsum("ij,ij->i", u, far) - (points @ u.T).max(axis=0)).max())


def _triangle_bound(corners, points, triangles, nearest) -> float:
    """Max over ``corners`` of the distance to the nearest point of the triangles that touch
    one of each corner's ``nearest`` vertices (points of the hull: an upper bound on the
    corner's distance to it)."""
    order = np.argsort(triangles, axis=None, kind="stable") // 3  # triangles by vertex
    starts = np.searchsorted(np.sort(triangles, axis=None), np.arange(len(points) + 1))
    worst = 0.0
    for c, verts in zip(corners, nearest, strict=True):
        tris = np.unique(np.concatenate([order[starts[v] : starts[v + 1]] for v in verts]))
        worst = max(worst, float(_point_triangles(c, points[triangles[tris]]).min()))
    return worst


def _point_triangles(p: NDArray[np.float64], tri: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance from point ``p`` (3,) to each triangle of ``tri`` (m, 3, 3)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    area2 = np.einsum("ij,ij->i", n, n)
    t = np.einsum("ij,ij->i", p - a, n) / np.where(area2 > 0, area2, 1.0)
    q = p - t[:, None] * n  # the projection onto each plane
    inside = area2 > 0
    for u, v in ((a, b), (b, c), (c, a)):  # on the inner side of each edge
        inside &= np.einsum("ij,ij->i", np.cross(v - u, q - u), n) >= 0
    plane = np.abs(t) * np.sqrt(area2)
    edges = []
    for u, v in ((a, b), (b, c), (c, a)):
        d = v - u
        dd = np.einsum("ij,ij->i", d, d)
        s = np.clip(np.einsum("ij,ij->i", p - u, d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
        edges.append(np.linalg.norm(p - (u + s[:, None] * d), axis=1))
    return np.where(inside, plane, np.min(edges, axis=0))


def check_convex_mesh(
    model: mujoco.MjModel, mesh: int, what: str, hull_volume: float | None = None
) -> float:
    """Warn (:class:`NonConvexMeshWarning`) when mesh ``mesh`` is not convex; return the
    fraction of its hull's volume (computed here unless given) that the mesh leaves empty."""
    from scipy.spatial import ConvexHull

    vstart, vcount = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
    fstart, fcount = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
    verts = model.mesh_vert[vstart : vstart + vcount].astype(float)
    faces = model.mesh_face[fstart : fstart + fcount]
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    volume = abs(float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) / 6)
    hull = ConvexHull(verts).volume if hull_volume is None else hull_volume
    gap = 1.0 - volume / hull if hull > 0 else 0.0
    if gap > 1e-3:
        mname = model.mesh(mesh).name or f"#{mesh}"
        warnings.warn(
            f"{what}: mesh {mname!r} is not convex (volume {volume * 1e6:.1f} cm^3, convex "
            f"hull {hull * 1e6:.1f} cm^3); the controller avoids its convex hull, as MuJoCo's "
            "collision does. Split it into convex parts (one obstacle each) to avoid it closer",
            NonConvexMeshWarning,
            stacklevel=3,
        )
    return gap


def _skeleton_directions() -> NDArray[np.float64]:
    """The 26 directions of a cube's faces, edges and corners (unit vectors)."""
    d = np.array(
        [
            (x, y, z)
            for x in (-1, 0, 1)
            for y in (-1, 0, 1)
            for z in (-1, 0, 1)
            if (x, y, z) != (0, 0, 0)
        ],
        dtype=float,
    )
    return d / np.linalg.norm(d, axis=1)[:, None]


def skeleton_order(A: NDArray[np.float64], n_skeleton: int, above: int) -> NDArray[np.intp]:
    """A facet order for a polytope with unit rows ``A``: unchanged up to ``above`` facets;
    beyond, first ``n_skeleton`` distinct facets that bound it in every direction (for each of
    26 directions the facet whose normal is closest to it, then the next closest ones until
    there are ``n_skeleton``), then the others in their order.  The compiled GPNN always keeps
    these first facets when it prunes (``_core.c``, ``na_prune_select``)."""
    nf = len(A)
    if nf <= above:
        return np.arange(nf)
    align = _skeleton_directions() @ A.T  # (26, nf)
    ranked = np.argsort(-align, axis=1)
    chosen: list[int] = []
    for depth in range(nf):
        for i in ranked[:, depth]:
            if len(chosen) < n_skeleton and int(i) not in chosen:
                chosen.append(int(i))
        if len(chosen) == n_skeleton:
            break
    rest = np.setdiff1d(np.arange(nf), chosen)
    return np.concatenate([np.array(chosen, dtype=np.intp), rest])
