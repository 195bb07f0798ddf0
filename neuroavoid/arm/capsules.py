"""Link capsules fitted to an arm's own collision geoms.

Each rigid piece of the arm (a body moved by the arm's joints, with its jointless descendants)
gets the capsule of least volume found that contains every collision geom of the piece: the axis
is the principal direction of the geoms' points, the radius is searched upwards from the
smallest that contains them, and the segment is as short as that radius allows.  Where one
capsule for the whole piece is much larger than one per geom (two distant geoms), each geom
keeps its own.  Geoms enter as balls: mesh vertices and box corners (radius 0: a capsule is
convex, so containing a convex shape's vertices contains the shape), sphere centres, the two
end spheres of capsules, cylinders (their rims' bounding spheres) and ellipsoids (bounding
sphere).
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np
from numpy.typing import NDArray

from neuroavoid.arm.bodies import arm_collision_geoms, moving_bodies

__all__ = ["Capsule", "geom_balls", "fit_capsule", "rigid_pieces", "fit_arm_capsules"]

_MIN_LENGTH = 1e-6  # [m] a shorter piece is a sphere (a point piece)
_MERGE_GROWTH = 1.5  # one capsule per piece unless it is this much larger than one per geom


class Capsule(NamedTuple):
    """A capsule in the world frame: segment ``a b`` and radius [m], with the geoms it covers."""

    a: NDArray[np.float64]
    b: NDArray[np.float64]
    radius: float
    geoms: tuple[int, ...]

    @property
    def volume(self) -> float:
        length = float(np.linalg.norm(self.b - self.a))
        return float(np.pi * self.radius**2 * length + 4.0 / 3.0 * np.pi * self.radius**3)


def geom_balls(
    model: mujoco.MjModel, data: mujoco.MjData, g: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Balls (centres (N, 3), radii (N,)) in the world whose union contains geom ``g``'s hull."""
    G = mujoco.mjtGeom
    R, x = data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g]
    gtype, size = int(model.geom_type[g]), model.geom_size[g]
    if gtype == int(G.mjGEOM_MESH):
        mesh = int(model.geom_dataid[g])
        start, count = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
        pts = model.mesh_vert[start : start + count].astype(float) @ R.T + x
        return pts, np.zeros(len(pts))
    if gtype == int(G.mjGEOM_BOX):
        corners = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
        return (corners * size) @ R.T + x, np.zeros(8)
    if gtype == int(G.mjGEOM_CAPSULE):
        ends = x[None] + np.outer([-size[1], size[1]], R[:, 2])
        return ends, np.full(2, size[0])
    if gtype == int(G.mjGEOM_CYLINDER):
        # Each end disc lies in the ball of radius r around its centre.
        ends = x[None] + np.outer([-size[1], size[1]], R[:, 2])
        return ends, np.full(2, size[0])
    if gtype == int(G.mjGEOM_ELLIPSOID):
        return x[None].copy(), np.array([float(size.max())])
    return x[None].copy(), np.array([float(size[0])])  # sphere


def fit_capsule(
    centres: NDArray[np.float64], radii: NDArray[np.float64], geoms: tuple[int, ...] = ()
) -> Capsule:
    """The smallest-volume capsule found that contains the balls (``centres``, ``radii``)."""
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    mid = centres.mean(axis=0)
    rel = centres - mid
    if len(centres) > 1 and np.linalg.norm(rel) > 1e-12:
        axis = np.linalg.svd(rel, full_matrices=False)[2][0]
    else:
        axis = np.array([0.0, 0.0, 1.0])
    t = rel @ axis
    rho = np.linalg.norm(rel - np.outer(t, axis), axis=1)
    base = float(np.max(rho + radii))
    best: Capsule | None = None
    for radius in base * np.linspace(1.0, 1.6, 25):
        reach = np.sqrt(np.maximum((radius - radii) ** 2 - rho**2, 0.0))
        lo, hi = float(np.min(t + reach)), float(np.max(t - reach))
        if hi < lo:  # every ball fits in a sphere of this radius around the middle
            lo = hi = 0.5 * (lo + hi)
        if hi - lo < _MIN_LENGTH:  # a sphere: a point piece (both ends at its centre)
            lo = hi = 0.5 * (lo + hi)
        cap = Capsule(mid + lo * axis, mid + hi * axis, float(radius), geoms)
        if best is None or cap.volume < best.volume:
            best = cap
    assert best is not None
    return best


def rigid_pieces(model: mujoco.MjModel, joint_ids, exclude=()) -> dict[int, list[int]]:
    """Collision geoms of the arm per rigid piece, keyed by the piece's body (the body of a
    joint, or a moved body's first ancestor with a joint); geoms in ``exclude`` are left out."""

    moving = set(moving_bodies(model, joint_ids))
    pieces: dict[int, list[int]] = {}
    for g in arm_collision_geoms(model, joint_ids):
        if g in exclude:
            continue
        root = int(model.geom_bodyid[g])
        while int(model.body_jntnum[root]) == 0 and int(model.body_parentid[root]) in moving:
            root = int(model.body_parentid[root])
        pieces.setdefault(root, []).append(g)
    return pieces


def fit_arm_capsules(
    model: mujoco.MjModel, data: mujoco.MjData, joint_ids, exclude=()
) -> list[tuple[int, Capsule]]:
    """``(body, capsule)`` per capsule, in body order: one per rigid piece, or one per geom of a
    piece whose single capsule would be much larger (``data``: kinematics current)."""
    out: list[tuple[int, Capsule]] = []
    for body, geoms in sorted(rigid_pieces(model, joint_ids, exclude).items()):
        balls = [geom_balls(model, data, g) for g in geoms]
        whole = fit_capsule(np.vstack([c for c, _ in balls]), np.concatenate([r for _, r in balls]),
                            tuple(geoms))  # fmt: skip
        single = [fit_capsule(c, r, (g,)) for g, (c, r) in zip(geoms, balls, strict=True)]
        if len(geoms) > 1 and whole.volume > _MERGE_GROWTH * sum(s.volume for s in single):
            out.extend((body, s) for s in single)
        else:
            out.append((body, whole))
    return out
