"""Hard (link segment, convex polytope) pairs with exact distances: a test oracle.

Families (roughly equal shares, each drawn from its own seeded stream, so the first k pairs of a
family do not depend on ``n``):

* ``sliver``: flat tetrahedra, four well-spread points near a plane with alternating heights, or
  a low cap over a triangle; quality 6 sqrt(2) V / l_max^3 log-uniform in [1e-4, 1e-1].
* ``needle``: a spindle tetrahedron (one long edge, the other two vertices near its middle), a
  spike (tiny triangle, far apex) or a thin triangular prism; cross-section 1e-4 .. 1e-1 of the
  length; segments often nearly parallel to the long axis.
* ``wedge``: a prism or a tetrahedron whose two large faces meet at a dihedral angle 1e-3 .. 1e-1
  rad; half the segments aim at the sharp edge, often nearly parallel to it.
* ``near_axis``: an axis-aligned cube or box and a segment at exactly 0, 1e-8, 1e-7, ..., 1e-2
  rad, or uniformly within 1e-6 rad, of a coordinate axis, beside a face, beside an edge or
  end-on to a face, at distances from exactly 0 (lying in a face plane) to 0.3 m.
* ``end_on_vertex`` / ``end_on_edge``: one end point exactly on a vertex / on an edge of the
  polytope (distance 0, touching, the segment leaving outwards or grazing) or 1e-6 .. 1e-3 m
  outside it along a normal-cone direction; mostly well-shaped polytopes, some slivers, needles,
  wedges.
* ``plain``: well-shaped polytopes (random hulls, boxes, tetrahedra, octahedra).

Outside ``near_axis`` the polytopes are randomly rotated. Obstacles are 0.02-0.3 m across, segments
0.05-0.6 m long, distances 0 .. 0.3 m, coordinates within 2 m of the origin. Facets come from
``scipy.spatial.ConvexHull``; exactly coplanar triangles of one face are merged into one row of A
(tolerance 1e-10 on the unit normal and offset; distinct faces of the hardest slivers and wedges
differ by about 1e-4 and more), and each offset is the largest A_i v over the vertices.

Exactness. ``exact_distance`` computes the distance two independent ways and asserts that they
agree to 1e-9 m:

(ii) combinatorial, returned: 0 if the segment meets the polytope (Cyrus-Beck clipping against
     A x <= e, or the segment crossing a hull triangle); otherwise the minimum over the hull's
     triangles of the closed-form segment-triangle distance (segment against each triangle edge,
     exact line-line critical point plus the four end-point clamps; each segment end point
     projected into the triangle). Distances under 1e-12 m are rounding of a touching 0.
(i)  quadprog: the joint QP min |w|^2 + eps t^2 over w = x - (a + t (b - a)), A x <= e, t in
     [0, 1] with eps = 1e-9 only on t (the sole singular direction). The regularised t is then
     re-evaluated without regularisation by the exact projection QP of a + t (b - a) onto the
     polytope (Hessian I); where the separating plane of that projection does not certify the
     value to 1e-12 m (lower bound = distance of the segment to the supporting half-space), a
     golden-section search over t of the convex projection distance fixes the bias.

Distances known by construction (a segment in a plane supporting the polytope at the offset d,
an end point d outside along a normal-cone direction, a segment through an interior point) are
also asserted to 1e-9 m.

MuJoCo cross-check (``mujoco_crosscheck``, not run at import): mesh geom against a capsule of
radius 1e-6 m, ``mj_geomDistance``; MuJoCo stores mesh vertices in float32 and its GJK/EPA is
iterative, so only |difference| < 1e-5 m is asserted (measured values in the comment below).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import quadprog
from scipy.spatial import ConvexHull

KINDS = ("sliver", "needle", "wedge", "near_axis", "end_on_vertex", "end_on_edge", "plain")
AGREE_TOL = 1e-9  # [m] (i) against (ii), and against distances known by construction
TOUCH_TOL = 1e-12  # [m] combinatorial distances below this are rounding of an exact 0
FACE_TOL = 1e-12  # [m] a vertex lies on a face
MERGE_TOL = 1e-10  # coplanar duplicates: max |normal difference| and |offset difference|
CERT_TOL = 1e-12  # [m] QP value certified by its separating plane
QP_REG = 1e-9  # regularisation of t in the joint QP
CENTRE_RADIUS = 0.8  # [m] obstacle centres lie in this ball
MUJOCO_RADIUS = 1e-6  # [m] capsule radius standing in for the segment
_EYE3 = np.eye(3)
_SQRT2 = math.sqrt(2.0)


class HardPair(NamedTuple):
    kind: str  # one of KINDS
    A: np.ndarray  # (q, 3) facet normals, unit rows, outward
    e: np.ndarray  # (q,)
    vertices: np.ndarray  # (nv, 3) the polytope's vertices
    a: np.ndarray  # (3,) segment start
    b: np.ndarray  # (3,) segment end
    distance: float  # exact distance segment-polytope [m] (0 if they intersect)
    obstacle_point: np.ndarray  # (3,) closest point on the polytope
    link_point: np.ndarray  # (3,) closest point on the segment
    quality: float  # 6 sqrt(2) V / l_max^3 (regular tetrahedron 1), l_max the diameter


class _Hull(NamedTuple):
    V: np.ndarray  # (nv, 3) vertices
    src: np.ndarray  # (nv,) index of each vertex in the input points
    tri: np.ndarray  # (m, 3) hull triangles, indices into V
    A: np.ndarray  # (q, 3) merged unit facet normals
    e: np.ndarray  # (q,)
    on_face: np.ndarray  # (q, nv) vertex j lies on face i
    edges: np.ndarray  # (ne, 2) true edges (vertex pairs on two faces)
    volume: float


# ---------------------------------------------------------------------------------- hull, quality


def _hull(points: np.ndarray) -> _Hull:
    """Convex hull with one facet row per face (exactly coplanar triangles merged)."""
    h = ConvexHull(points)
    V = h.points[h.vertices]
    remap = np.full(len(points), -1)
    remap[h.vertices] = np.arange(len(h.vertices))
    tri = remap[h.simplices]
    nrm = np.linalg.norm(h.equations[:, :3], axis=1)
    normals = h.equations[:, :3] / nrm[:, None]
    offsets = -h.equations[:, 3] / nrm
    same = (np.abs(normals[:, None] - normals[None]).max(axis=2) <= MERGE_TOL) & (
        np.abs(offsets[:, None] - offsets[None]) <= MERGE_TOL
    )  # (m, m) triangles i and k on the same plane
    keep: list[int] = []
    for i in range(len(normals)):  # the first triangle of each plane
        if not same[i, keep].any():
            keep.append(i)
    A = normals[keep]
    A = A / np.linalg.norm(A, axis=1)[:, None]
    e = (V @ A.T).max(axis=0)
    on_face = np.abs(V @ A.T - e).T <= FACE_TOL
    assert on_face.sum(axis=1).min() >= 3, "a face with fewer than 3 vertices"
    for t in tri:  # every triangle lies on exactly one merged face
        assert on_face[:, t].all(axis=1).sum() == 1, "triangle on no face or on several"
    shared = on_face.T.astype(int) @ on_face.astype(int)  # (nv, nv) faces in common
    i, j = np.nonzero(np.triu(shared >= 2, 1))
    return _Hull(V, h.vertices, tri, A, e, on_face, np.stack([i, j], 1), float(h.volume))


def _quality(V: np.ndarray, volume: float) -> float:
    """6 sqrt(2) V / l_max^3, l_max the largest vertex distance (regular tetrahedron: 1)."""
    lmax = np.linalg.norm(V[:, None] - V[None], axis=2).max()
    return float(6.0 * _SQRT2 * volume / lmax**3)


# ----------------------------------------------------------------- (ii) combinatorial distance


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", x, y)


def _cross(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``np.cross`` of 3-vectors (broadcast), the same products and differences in the same
    order (so bit for bit the same) without its axis handling (1.4 s of hard_pairs(1200))."""
    x0, x1, x2 = x[..., 0], x[..., 1], x[..., 2]
    y0, y1, y2 = y[..., 0], y[..., 1], y[..., 2]
    return np.stack([x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0], axis=-1)


def _seg_seg(
    p: np.ndarray, u: np.ndarray, q0: np.ndarray, dq: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest points between p + s u and each q0[k] + t dq[k], s, t in [0, 1].

    The minimum of the convex quadratic over the square is at the line-line critical point (when
    inside) or on the square's boundary, i.e. an end point against the other segment.
    """
    k = len(q0)
    r = q0 - p
    S, T = [], []
    for s0 in (0.0, 1.0):
        S.append(np.full(k, s0))
        T.append(np.clip(_dot(p + s0 * u - q0, dq) / _dot(dq, dq), 0.0, 1.0))
    for t0 in (0.0, 1.0):
        S.append(np.clip(_dot(r + t0 * dq, u) / (u @ u), 0.0, 1.0))
        T.append(np.full(k, t0))
    n = _cross(u, dq)
    nn = _dot(n, n)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = _dot(_cross(r, dq), n) / nn
        t = _dot(_cross(r, u), n) / nn
    ok = (nn > 0) & (s >= 0) & (s <= 1) & (t >= 0) & (t <= 1)
    S.append(np.where(ok, s, 0.0))
    T.append(np.where(ok, t, 0.0))
    X = p + np.stack(S)[..., None] * u  # (5, k, 3)
    Y = q0 + np.stack(T)[..., None] * dq
    D = np.linalg.norm(X - Y, axis=2)
    c = np.unravel_index(np.argmin(D), D.shape)
    return D[c], X[c], Y[c]


def _in_triangle(
    x: np.ndarray, v0: np.ndarray, v1: np.ndarray, v2: np.ndarray, n: np.ndarray
) -> np.ndarray:
    """x (k, 3) projected along n lies in the triangle (inclusive)."""
    return (
        (_dot(_cross(v1 - v0, x - v0), n) >= 0)
        & (_dot(_cross(v2 - v1, x - v1), n) >= 0)
        & (_dot(_cross(v0 - v2, x - v2), n) >= 0)
    )


def _clip(A: np.ndarray, e: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Cyrus-Beck: the t-interval of the segment inside A x <= e (empty if lo > hi)."""
    num, den = e - A @ a, A @ (b - a)
    lo, hi = 0.0, 1.0
    if np.any((den == 0) & (num < 0)):
        return 1.0, 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = num / den
    if np.any(den < 0):
        lo = max(lo, float(ratio[den < 0].max()))
    if np.any(den > 0):
        hi = min(hi, float(ratio[den > 0].min()))
    return lo, hi


def _combinatorial(
    A: np.ndarray, e: np.ndarray, V: np.ndarray, tri: np.ndarray, a: np.ndarray, b: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """Method (ii): containment / crossing test, then segment-triangle distances in closed form."""
    u = b - a
    lo, hi = _clip(A, e, a, b)
    if lo <= hi:
        y = a + 0.5 * (lo + hi) * u
        return 0.0, y.copy(), y
    v0, v1, v2 = V[tri[:, 0]], V[tri[:, 1]], V[tri[:, 2]]
    n = _cross(v1 - v0, v2 - v0)
    sa, sb = _dot(a - v0, n), _dot(b - v0, n)
    cross = (sa * sb <= 0) & (sa != sb)
    if cross.any():
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = a + (sa / (sa - sb))[:, None] * u
            hit = cross & _in_triangle(xc, v0, v1, v2, n)
        if hit.any():
            y = xc[np.argmax(hit)]
            return 0.0, y.copy(), y
    # Segment against the triangles' edges.
    ed = np.unique(
        np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), 1), axis=0
    )
    best, y_best, x_best = _seg_seg(a, u, V[ed[:, 0]], V[ed[:, 1]] - V[ed[:, 0]])
    # End points projected into the triangles.
    nn = _dot(n, n)
    for p in (a, b):
        h = _dot(p - v0, n) / nn
        inside = _in_triangle(np.broadcast_to(p, v0.shape), v0, v1, v2, n)
        if inside.any():
            dist = np.where(inside, np.abs(h) * np.sqrt(nn), np.inf)
            k = int(np.argmin(dist))
            if dist[k] < best:
                best, y_best, x_best = float(dist[k]), p.copy(), p - h[k] * n[k]
    if best < TOUCH_TOL:
        best = 0.0
    return float(best), x_best, y_best


# ------------------------------------------------------------------------------- (i) quadprog QP


def _project(C: np.ndarray, be: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Euclidean projection of y onto {x : C.T x >= be} (quadprog, Hessian I)."""
    return quadprog.solve_qp(_EYE3, y.astype(float), C, be)[0]


def _qp(A: np.ndarray, e: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    """Method (i): distance, certified lower bound and t by quadprog (see the module docstring)."""
    u = b - a
    q = len(A)
    G = np.diag([1.0, 1.0, 1.0, QP_REG])
    rows = np.zeros((q + 2, 4))
    rows[:q, :3], rows[:q, 3] = -A, -(A @ u)
    rows[q, 3], rows[q + 1, 3] = 1.0, -1.0
    rhs = np.concatenate([-(e - A @ a), [0.0, -1.0]])
    z = quadprog.solve_qp(G, np.zeros(4), np.ascontiguousarray(rows.T), rhs)[0]
    C, be = np.ascontiguousarray(-A.T), -e

    def value(t: float) -> tuple[float, float]:
        y = a + t * u
        x = _project(C, be, y)
        gap = y - x
        dist = math.sqrt(gap @ gap)  # np.linalg.norm of a vector, without its overhead
        if dist == 0.0:
            return 0.0, 0.0
        nrm = gap / dist
        return dist, max(0.0, float(min(nrm @ a, nrm @ b) - nrm @ x))

    t_best = float(np.clip(z[3], 0.0, 1.0))
    d_best, lower = value(t_best)
    if d_best - lower > CERT_TOL:
        g = (math.sqrt(5.0) - 1.0) / 2.0
        lo, hi = 0.0, 1.0
        t1, t2 = hi - g * (hi - lo), lo + g * (hi - lo)
        f1, f2 = value(t1)[0], value(t2)[0]
        for _ in range(75):
            if f1 <= f2:
                hi, t2, f2 = t2, t1, f1
                t1 = hi - g * (hi - lo)
                f1 = value(t1)[0]
            else:
                lo, t1, f1 = t1, t2, f2
                t2 = lo + g * (hi - lo)
                f2 = value(t2)[0]
        for t in (t1, t2, 0.0, 1.0):
            d, lb = value(t)
            if d < d_best:
                t_best, d_best = t, d
            lower = max(lower, lb)
    return d_best, lower, t_best


def exact_distance(
    A: np.ndarray, e: np.ndarray, vertices: np.ndarray, a: np.ndarray, b: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """Exact segment-polytope distance, obstacle point and link point.

    Returns method (ii)'s answer after asserting that method (i) agrees to 1e-9 m.
    """
    A, e, V = np.asarray(A, float), np.asarray(e, float), np.asarray(vertices, float)
    a, b = np.asarray(a, float), np.asarray(b, float)
    tri = ConvexHull(V).simplices
    d2, x2, y2 = _combinatorial(A, e, V, tri, a, b)
    d1, lower1, _ = _qp(A, e, a, b)
    u = b - a
    t2 = float(np.clip((y2 - a) @ u / (u @ u), 0.0, 1.0))
    problems = []
    if abs(d1 - d2) > AGREE_TOL:
        problems.append(f"QP {d1!r} vs combinatorial {d2!r}")
    if d2 < lower1 - AGREE_TOL:
        problems.append(f"combinatorial {d2!r} below the QP's certified lower bound {lower1!r}")
    if abs(np.linalg.norm(x2 - y2) - d2) > AGREE_TOL or (A @ x2 - e).max() > AGREE_TOL:
        problems.append("obstacle point off the polytope or not at the distance")
    if np.linalg.norm(a + t2 * u - y2) > AGREE_TOL:
        problems.append("link point off the segment")
    if problems:
        with np.printoptions(precision=17):
            print("exact_distance disagreement:", "; ".join(problems))
            print("A =", repr(A), "\ne =", repr(e), "\nvertices =", repr(V))
            print("a =", repr(a), "\nb =", repr(b))
        raise AssertionError("; ".join(problems))
    return d2, x2, y2


# ------------------------------------------------------------------------------ shape generators


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _centre(rng: np.random.Generator) -> np.ndarray:
    return _unit(rng.standard_normal(3)) * CENTRE_RADIUS * rng.random() ** (1 / 3)


def _diameter(P: np.ndarray) -> float:
    return float(np.linalg.norm(P[:, None] - P[None], axis=2).max())


def _place_shape(
    rng: np.random.Generator, local: np.ndarray, pref: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """Scale to 0.02-0.3 m across (log-uniform), rotate randomly, move into the scene."""
    size = 10 ** rng.uniform(math.log10(0.02), math.log10(0.3))
    R = _rotation(rng)
    P = (local - local.mean(0)) * (size / _diameter(local))
    return P @ R.T + _centre(rng), (None if pref is None else R @ pref)


def _tet_quality(P: np.ndarray) -> float:
    vol = abs(np.linalg.det(P[1:] - P[0])) / 6.0
    return _quality(P, vol)


def _sliver(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Flat tetrahedron of quality log-uniform in [1e-4, 1e-1]; its long edge as preference."""
    target = 10 ** rng.uniform(-4, -1)
    if rng.random() < 0.6:  # four points near a plane, alternating heights
        phi = np.arange(4) * np.pi / 2 + rng.uniform(-0.3, 0.3, 4)
        r = rng.uniform(0.75, 1.0, 4)
        xy = np.stack([r * np.cos(phi), r * np.sin(phi)], 1)
        sign = np.array([1.0, -1.0, 1.0, -1.0])
    else:  # low cap over a triangle
        phi = np.arange(3) * 2 * np.pi / 3 + rng.uniform(-0.3, 0.3, 3)
        r = rng.uniform(0.8, 1.0, 3)
        tri = np.stack([r * np.cos(phi), r * np.sin(phi)], 1)
        xy = np.vstack([tri, rng.dirichlet([2.0, 2.0, 2.0]) @ tri])
        sign = np.array([0.0, 0.0, 0.0, 1.0])
    h = 0.1
    for _ in range(6):
        P = np.column_stack([xy, h * sign])
        h *= target / _tet_quality(P)
    P = np.column_stack([xy, h * sign])
    D = np.linalg.norm(P[:, None] - P[None], axis=2)
    i, j = np.unravel_index(np.argmax(D), D.shape)
    return P, P[j] - P[i], [int(i), int(j)]


def _needle(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Long edge along x, cross-section 1e-4 .. 1e-1 of the length."""
    w = 10 ** rng.uniform(-4, -1)
    variant = rng.integers(3)
    phi = rng.uniform(0, 2 * np.pi)
    if variant == 0:  # spindle tetrahedron
        psi = phi + rng.uniform(np.pi / 2, 3 * np.pi / 2)
        k = rng.uniform(0.5, 1.0)
        s2, s3 = rng.uniform(0.25, 0.75, 2)
        P = np.array(
            [
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [s2, w * np.cos(phi), w * np.sin(phi)],
                [s3, k * w * np.cos(psi), k * w * np.sin(psi)],
            ]
        )
        hot = [0, 1]
    else:
        ang = phi + np.arange(3) * 2 * np.pi / 3 + rng.uniform(-0.4, 0.4, 3)
        ring = 0.5 * w * np.stack([np.cos(ang), np.sin(ang)], 1)
        if variant == 1:  # spike: tiny triangle at one end, far apex
            P = np.vstack([[0.0, 0.0, 0.0], np.column_stack([np.ones(3), ring])])
            hot = [0, 1]
        else:  # thin triangular prism with slightly skewed ends
            x0 = rng.uniform(-w, w, 3)
            x1 = 1.0 + rng.uniform(-w, w, 3)
            P = np.vstack([np.column_stack([x0, ring]), np.column_stack([x1, ring])])
            hot = [0, 3]
    return P, np.array([1.0, 0.0, 0.0]), hot


def _wedge(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Two large faces meeting along the y axis at a dihedral angle 1e-3 .. 1e-1 rad."""
    alpha = 10 ** rng.uniform(-3, -1)
    depth, width = 1.0, rng.uniform(0.4, 1.5)
    z = depth * math.tan(alpha / 2)
    if rng.random() < 0.5:  # prism
        P = np.array(
            [
                [0.0, -width / 2, 0.0],
                [0.0, width / 2, 0.0],
                [depth, -width / 2, z],
                [depth, width / 2, z],
                [depth, -width / 2, -z],
                [depth, width / 2, -z],
            ]
        )
    else:  # tetrahedron
        y1, y2 = rng.uniform(-width / 2, width / 2, 2)
        P = np.array(
            [[0.0, -width / 2, 0.0], [0.0, width / 2, 0.0], [depth, y1, z], [depth, y2, -z]]
        )
    return P, np.array([0.0, 1.0, 0.0]), [0, 1]


def _plain(rng: np.random.Generator) -> np.ndarray:
    """Well-shaped polytope: random hull, box, jittered tetrahedron or octahedron."""
    variant = rng.integers(4)
    if variant == 0:
        P = rng.standard_normal((int(rng.integers(8, 17)), 3))
        P = P / np.linalg.norm(P, axis=1)[:, None] * np.array([1.0, *rng.uniform(0.6, 1.0, 2)])
    elif variant == 1:
        corners = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
        P = corners * rng.uniform(0.4, 1.0, 3)
    elif variant == 2:
        P = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
        P = P + rng.uniform(-0.15, 0.15, P.shape)
    else:
        P = np.vstack([np.eye(3), -np.eye(3)]) + rng.uniform(-0.15, 0.15, (6, 3))
    return P


# -------------------------------------------------------------------------------- placements


def _distance_draw(rng: np.random.Generator) -> float:
    if rng.random() < 0.5:
        return float(10 ** rng.uniform(-6, math.log10(0.29)))
    return float(rng.uniform(1e-3, 0.29))


def _perp(rng: np.random.Generator, n: np.ndarray) -> np.ndarray:
    v = rng.standard_normal(3)
    return _unit(v - (v @ n) * n)


def _cone_direction(rng: np.random.Generator, N: np.ndarray) -> np.ndarray:
    """A unit direction in the normal cone spanned by the rows of N (sometimes a generator)."""
    if len(N) == 1 or rng.random() < 0.2:
        return N[rng.integers(len(N))].copy()
    return _unit(rng.dirichlet(np.ones(len(N))) @ N)


def _feature(
    rng: np.random.Generator, H: _Hull, which: str, edge: tuple[int, int] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """A boundary point on a random face / edge / vertex and the normals of its active faces."""
    if which == "face":
        f = int(rng.integers(len(H.A)))
        idx = np.nonzero(H.on_face[f])[0]
        return rng.dirichlet(np.ones(len(idx))) @ H.V[idx], H.A[f : f + 1]
    if which == "edge":
        i, j = edge if edge is not None else H.edges[rng.integers(len(H.edges))]
        s = 0.5 if rng.random() < 0.2 else rng.uniform(0.02, 0.98)
        return H.V[i] + s * (H.V[j] - H.V[i]), H.A[H.on_face[:, i] & H.on_face[:, j]]
    i = int(rng.integers(len(H.V)))
    return H.V[i].copy(), H.A[H.on_face[:, i]]


def _segment_near(
    rng: np.random.Generator, H: _Hull, pref: np.ndarray | None, hot: list[int] | None
) -> tuple[np.ndarray, np.ndarray, float | None]:
    """Segment near a random feature; returns a, b and the distance when known by construction."""
    length = rng.uniform(0.05, 0.6)
    mode = rng.choice(["tangent", "tilted", "end", "through"], p=[0.35, 0.25, 0.25, 0.15])
    if mode == "through":
        c = rng.dirichlet(np.full(len(H.V), 2.0)) @ H.V
        u = _unit(rng.standard_normal(3))
        a = c - rng.uniform(0, 1) * length * u
        return a, a + length * u, 0.0
    edge = None
    if hot is not None and rng.random() < 0.5:
        which = "edge"
        i, j = (int(np.nonzero(H.src == k)[0][0]) for k in hot)
        if H.on_face[:, [i, j]].all(axis=1).sum() >= 2:
            edge = (i, j)
    else:
        which = str(rng.choice(["face", "edge", "vertex"]))
    x0, N = _feature(rng, H, which, edge)
    n = _cone_direction(rng, N)
    d = _distance_draw(rng)
    y0 = x0 + d * n
    u0 = None
    if pref is not None and rng.random() < 0.6:
        v = pref - (pref @ n) * n
        if np.linalg.norm(v) > 1e-3 * np.linalg.norm(pref):
            u0 = _unit(v)
            beta = 0.0 if rng.random() < 0.2 else 10 ** rng.uniform(-8, -1)
            u0 = math.cos(beta) * u0 + math.sin(beta) * np.cross(n, u0)
    if u0 is None:
        u0 = _perp(rng, n)
    if mode == "tangent":  # in a plane supporting the polytope at offset d: distance d
        a = y0 - rng.uniform(0, 1) * length * u0
        return a, a + length * u0, d
    gamma = 10 ** rng.uniform(-3, 0)
    if mode == "end":  # end point d out along the normal cone, leaving: distance d
        u = _unit(u0 + gamma * n)
        return (y0, y0 + length * u, d) if rng.random() < 0.5 else (y0 + length * u, y0, d)
    u = _unit(u0 + rng.choice([-1.0, 1.0]) * gamma * n)
    a = y0 - rng.uniform(0, 1) * length * u
    return a, a + length * u, None


def _segment_on_feature(
    rng: np.random.Generator, H: _Hull, which: str
) -> tuple[np.ndarray, np.ndarray, float | None]:
    """End point exactly on a vertex / edge (touching) or 1e-6 .. 1e-3 m outside it."""
    x0, N = _feature(rng, H, which)
    length = rng.uniform(0.05, 0.6)
    if rng.random() < 0.5:  # touching: leave outwards, or graze (some active face sees u > 0)
        if rng.random() < 0.5:
            u = _cone_direction(rng, N)
        else:
            while True:
                u = _unit(rng.standard_normal(3))
                if (N @ u).max() > 1e-2:
                    break
        a, b, known = x0, x0 + length * u, 0.0
    else:
        n = _cone_direction(rng, N)
        delta = float(10 ** rng.uniform(-6, -3))
        u = _unit(rng.standard_normal(3))
        u = u if u @ n >= 0 else -u
        a = x0 + delta * n
        b, known = a + length * u, delta
    return (a, b, known) if rng.random() < 0.5 else (b, a, known)


_ANGLES = (0.0, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2)


def _near_axis(rng: np.random.Generator, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Axis-aligned cube/box and a segment within a small angle of a coordinate axis."""
    half = np.full(3, rng.uniform(0.01, 0.15)) if rng.random() < 0.3 else rng.uniform(0.01, 0.15, 3)
    c = _centre(rng)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    P = c + corners * half
    theta = _ANGLES[(i // 2) % len(_ANGLES)] if i % 2 == 0 else rng.uniform(0, 1e-6)
    k = int(rng.integers(3))
    j, m = [ax for ax in range(3) if ax != k]
    if rng.random() < 0.5:
        j, m = m, j
    sign = rng.choice([-1.0, 1.0])
    length = rng.uniform(0.05, 0.6)
    r = rng.random()
    d = 0.0 if r < 0.15 else _distance_draw(rng)
    start = np.empty(3)
    mode = rng.choice(["face", "edge", "end"])
    if mode == "end":  # end-on to the face perpendicular to k, leaving it
        start[k] = c[k] + sign * (half[k] + d)
        for ax in (j, m):
            start[ax] = c[ax] + rng.choice(
                [rng.uniform(-half[ax], half[ax]), rng.choice([-1, 1]) * half[ax]]
            )
    else:
        start[k] = c[k] + rng.uniform(-half[k] - length, half[k])
        s_j = rng.choice([-1.0, 1.0])
        start[j] = c[j] + s_j * (half[j] + d)
        if mode == "face":
            start[m] = c[m] + rng.uniform(-half[m], half[m])
        else:
            d2 = 0.0 if rng.random() < 0.3 else _distance_draw(rng)
            if math.hypot(d, d2) > 0.3:  # keep the distance within 0.3 m
                d, d2 = (x * 0.3 / math.hypot(d, d2) for x in (d, d2))
            start[j] = c[j] + s_j * (half[j] + d)
            start[m] = c[m] + rng.choice([-1.0, 1.0]) * (half[m] + d2)
        sign = 1.0
    u = np.zeros(3)
    u[k] = sign
    if theta > 0:
        w = np.zeros(3)
        w[[j, m]] = _unit(rng.standard_normal(2))
        u = math.cos(theta) * u + math.sin(theta) * w
    pivot = rng.uniform(0, 1) * length
    a = start + pivot * (np.eye(3)[k] * sign - u)  # tilt about a point of the segment
    return P, a, a + length * u


# ---------------------------------------------------------------------------------- generator


def _make(kind: str, rng: np.random.Generator, i: int) -> HardPair:
    known: float | None = None
    if kind in ("sliver", "needle", "wedge"):
        local, pref_local, hot = {"sliver": _sliver, "needle": _needle, "wedge": _wedge}[kind](rng)
        P, pref = _place_shape(rng, local, pref_local)
        H = _hull(P)
        a, b, known = _segment_near(rng, H, pref, hot)
    elif kind == "near_axis":
        P, a, b = _near_axis(rng, i)
        H = _hull(P)
    elif kind in ("end_on_vertex", "end_on_edge"):
        if rng.random() < 0.7:
            P, _ = _place_shape(rng, _plain(rng))
        else:
            local, pref_local, _ = (_sliver, _needle, _wedge)[int(rng.integers(3))](rng)
            P, _ = _place_shape(rng, local, pref_local)
        H = _hull(P)
        a, b, known = _segment_on_feature(rng, H, kind.removeprefix("end_on_"))
    else:
        P, _ = _place_shape(rng, _plain(rng))
        H = _hull(P)
        a, b, known = _segment_near(rng, H, None, None)
    dist, x, y = exact_distance(H.A, H.e, H.V, a, b)
    if known is not None and abs(dist - known) > AGREE_TOL:
        raise AssertionError(f"{kind}: distance {dist!r}, by construction {known!r}")
    assert max(np.abs(H.V).max(), np.abs(a).max(), np.abs(b).max()) < 2.0
    return HardPair(kind, H.A, H.e, H.V, a, b, dist, x, y, _quality(H.V, H.volume))


def hard_pairs(n: int = 1200, seed: int = 0) -> list[HardPair]:
    """``n`` hard pairs, equal shares of ``KINDS`` (in that order), deterministic in ``seed``."""
    out: list[HardPair] = []
    for ki, kind in enumerate(KINDS):
        rng = np.random.default_rng([seed, ki])
        out.extend(_make(kind, rng, i) for i in range(n // len(KINDS) + (ki < n % len(KINDS))))
    return out


# ---------------------------------------------------------------------------- MuJoCo cross-check
# Measured with mujoco 4.1.0, hard_pairs(1200, seed=0): max |exact - MuJoCo| = 2.3e-08 m on the
# 100-pair sample pairs[::12]; 1.8e-07 m over all 1200 (worst family near_axis, the others
# <= 3.0e-08 m), consistent with float32 mesh vertices.


def mujoco_crosscheck(pairs: list[HardPair]) -> float:
    """Max |distance - mj_geomDistance| over ``pairs`` (mesh geom vs capsule of radius 1e-6)."""
    import mujoco

    def fmt(x: np.ndarray) -> str:
        return " ".join(repr(float(v)) for v in np.ravel(x))

    assets, geoms = [], []
    for k, p in enumerate(pairs):
        assets.append(f'<mesh name="m{k}" vertex="{fmt(p.vertices)}"/>')
        geoms.append(f'<geom name="o{k}" type="mesh" mesh="m{k}" contype="0" conaffinity="0"/>')
        geoms.append(
            f'<geom name="s{k}" type="capsule" fromto="{fmt(np.concatenate([p.a, p.b]))}" '
            f'size="{MUJOCO_RADIUS!r}" contype="0" conaffinity="0"/>'
        )
    xml = (
        '<mujoco><option ccd_tolerance="1e-12" ccd_iterations="1000"/>'
        f"<asset>{''.join(assets)}</asset><worldbody>{''.join(geoms)}</worldbody></mujoco>"
    )
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    fromto = np.zeros(6)
    worst = 0.0
    for k, p in enumerate(pairs):
        g1, g2 = model.geom(f"o{k}").id, model.geom(f"s{k}").id
        d = mujoco.mj_geomDistance(model, data, g1, g2, 10.0, fromto)
        worst = max(worst, abs(max(0.0, d + MUJOCO_RADIUS) - p.distance))
    assert worst < 1e-5, f"MuJoCo disagrees by {worst} m"
    return worst


if __name__ == "__main__":
    import time

    t0 = time.perf_counter()
    pairs = hard_pairs(1200)
    elapsed = time.perf_counter() - t0
    q = np.array([p.quality for p in pairs])
    d = np.array([p.distance for p in pairs])
    print(f"hard_pairs(1200): {elapsed:.2f} s")
    for kind in KINDS:
        sel = [p for p in pairs if p.kind == kind]
        qs = [p.quality for p in sel]
        print(f"  {kind:14s} {len(sel):4d}  quality {min(qs):.2e} .. {max(qs):.2e}")
    print(f"quality {q.min():.3e} .. {q.max():.3e}; zero distances {int((d == 0).sum())}")
    print(f"distances {d[d > 0].min():.3e} .. {d.max():.3e}")
    worst = 0.0
    for p in pairs:
        d1 = _qp(p.A, p.e, p.a, p.b)[0]
        worst = max(worst, abs(d1 - p.distance))
    print(f"max |(i) - (ii)| = {worst:.3e} m")
    print(f"MuJoCo max |diff| (100 pairs) = {mujoco_crosscheck(pairs[::12]):.3e} m")
