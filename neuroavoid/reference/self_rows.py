"""Self-collision escape rows, the numpy reference of ``self_rows_tick`` in
``neuroavoid/control/_core.c``: the closest points of two link segments in closed form and the
rows that keep non-adjacent links apart.

A link capsule is a segment with a radius (:attr:`ArmAdapter.links`).  For two links ``a`` and
``b`` that are not adjacent in the chain, the critical points are the closest points ``P_a``,
``P_b`` of their segments, in closed form (:func:`segment_closest_points`: exact, no network is
needed for two segments).  With ``n = (P_a - P_b) / |P_a - P_b|`` the distance changes at
``d|P_a P_b|/dt = n^T (J_a - J_b) qdot`` (``J_a``, ``J_b`` the Jacobians of the two points, each
moved by its own link), so the row is the obstacle escape row (6)-(7) with ``C = P_a``,
``O = P_b`` and the *relative* Jacobian ``J_a - J_b`` in place of ``J_c``:

    (P_b - P_a)^T (J_a - J_b) qdot <= s(d) max(0, -(P_a - P_b)^T (J_a - J_b) qdot_ref)

(divided by ``|P_a P_b|`` when normalised; no obstacle-velocity term: both points' motions are
in the relative Jacobian).  The thresholds ``self_d1 < self_d2`` apply to the *surface*
distance ``d = |P_a P_b| - r_a - r_b``: two capsules touch at ``d = 0`` whatever their radii,
so the thresholds mean the same clearance for every pair (the segment distance of two 10 cm
capsules would be inside a 10 cm threshold while still 80 mm apart).

The pairs themselves (which links, never two adjacent ones) are chosen by
:func:`neuroavoid.control.self_pairs.self_pairs`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.reference.constraints import EscapeRows, Reading, escape_rows

__all__ = ["MIN_ROW", "SelfPoints", "segment_closest_points", "self_points", "self_rows"]


#: [m/s per rad/s] the smallest ``|n^T (J_a - J_b)|`` of a self row: a pair whose distance no
#: joint changes (points rigidly linked, e.g. across one link) gives none.
MIN_ROW = 1e-9
_CONTACT = 1e-9  # [m] as in neuroavoid.reference.constraints


class SelfPoints(NamedTuple):
    """Closest points of each self pair.

    Attributes:
        a, b: the points on the first and the second link's segment, (S, 3) [m].
        distance: segment distance ``|a - b|``, (S,) [m]; the distance the thresholds apply
            to (less ``radii_sum`` in :func:`self_rows`): a hull pair's certified bound.
        surface: ``distance - r_a - r_b`` (negative: the capsules overlap), (S,) [m].
    """

    a: NDArray[np.float64]
    b: NDArray[np.float64]
    distance: NDArray[np.float64]
    surface: NDArray[np.float64]


def _closest_on_segment(x, q, d) -> float:
    dd = float(d @ d)
    return float(np.clip((x - q) @ d / dd, 0.0, 1.0)) if dd > 0.0 else 0.0


def segment_closest_points(
    p1: ArrayLike, q1: ArrayLike, p2: ArrayLike, q2: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Closest points of the segments ``[p1, q1]`` and ``[p2, q2]`` (each (3,) [m]).

    The candidates are the stationary pair of the two lines clamped to the segments (Ericson,
    *Real-Time Collision Detection* 5.1.9) and the four end-to-segment pairs; the closest of
    them is returned.  The true closest pair is among them (it is interior to both segments,
    then the lines' stationary pair, or it has an end of one segment), so the result is exact
    up to rounding, also for parallel and degenerate (point) segments.
    """
    p1, q1, p2, q2 = (np.asarray(x, dtype=float).reshape(3) for x in (p1, q1, p2, q2))
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = float(d1 @ d1), float(d2 @ d2), float(d2 @ r)
    cands = []
    if a > 0.0 and e > 0.0:
        b, c = float(d1 @ d2), float(d1 @ r)
        denom = a * e - b * b
        s = float(np.clip((b * f - c * e) / denom, 0.0, 1.0)) if denom > 0.0 else 0.0
        t = (b * s + f) / e
        if t < 0.0:
            t, s = 0.0, float(np.clip(-c / a, 0.0, 1.0))
        elif t > 1.0:
            t, s = 1.0, float(np.clip((b - c) / a, 0.0, 1.0))
        cands.append((s, t))
    cands.append((0.0, _closest_on_segment(p1, p2, d2)))
    cands.append((1.0, _closest_on_segment(q1, p2, d2)))
    cands.append((_closest_on_segment(p2, p1, d1), 0.0))
    cands.append((_closest_on_segment(q2, p1, d1), 1.0))
    best, best_d = (p1, p2), np.inf
    for s, t in cands:
        x, y = p1 + s * d1, p2 + t * d2
        dist = float((x - y) @ (x - y))
        if dist < best_d:
            best, best_d = (x, y), dist
    return best[0], best[1]


def self_points(segments: ArrayLike, radii: ArrayLike, pairs: ArrayLike) -> SelfPoints:
    """Closest points of each pair's segments.

    Args:
        segments: (p, 2, 3) link segments [m].  radii: (p,) [m].  pairs: (S, 2) link indices.
    """
    seg = np.asarray(segments, dtype=float)
    r = np.asarray(radii, dtype=float)
    idx = np.asarray(pairs, dtype=np.intp).reshape(-1, 2)
    A, B = np.zeros((len(idx), 3)), np.zeros((len(idx), 3))
    for k, (i, j) in enumerate(idx):
        A[k], B[k] = segment_closest_points(seg[i, 0], seg[i, 1], seg[j, 0], seg[j, 1])
    dist = np.linalg.norm(A - B, axis=1)
    return SelfPoints(A, B, dist, dist - r[idx[:, 0]] - r[idx[:, 1]] if len(idx) else dist)


def self_rows(
    points: SelfPoints,
    Ja: ArrayLike,
    Jb: ArrayLike,
    radii_sum: ArrayLike,
    d1: float,
    d2: float,
    reading: Reading = "nominal",
    qdot_ref: ArrayLike | None = None,
    normalise: bool = True,
) -> EscapeRows:
    """``L qdot <= b`` of the self pairs (module docstring).

    Args:
        points: :func:`self_points`.  Ja, Jb: the Jacobians of ``points.a`` and ``points.b``,
            each moved by its own link, (S, 3, n).
        radii_sum: ``r_a + r_b`` per pair, (S,) [m]: the thresholds act on surface distances.
        d1, d2, reading, qdot_ref, normalise: as
        :func:`neuroavoid.reference.constraints.escape_rows`.

    Returns:
        the rows; ``pairs`` indexes the self pairs (pairs with ``|n^T (J_a - J_b)|`` below
        :data:`MIN_ROW` give none).
    """
    J_rel = np.asarray(Ja, dtype=float) - np.asarray(Jb, dtype=float)
    # A pair whose distance no joint changes (rigidly linked points) gives no row.
    ab = np.linalg.norm(points.a - points.b, axis=1)
    unit = (points.a - points.b) / np.maximum(ab, _CONTACT)[:, None]
    moving = np.flatnonzero(np.linalg.norm(np.einsum("pj,pjn->pn", unit, J_rel), axis=1)
                            >= MIN_ROW)  # fmt: skip
    rows = escape_rows(
        points.b[moving], points.a[moving], J_rel[moving], d1, d2, reading, qdot_ref, normalise,
        obstacle_velocity=None, active_only=True, offset=np.asarray(radii_sum)[moving],
        distance=points.distance[moving],
    )  # fmt: skip
    return EscapeRows(rows.L, rows.b, moving[rows.pairs], moving[rows.contact])
