"""Self-collision pairs: which of the arm's own link pieces are kept apart like obstacles.

For two links that are not adjacent in the chain, the compiled tick (``self_points_tick`` in
``neuroavoid/control/_self.c``, ``self_rows_tick`` in ``_rows.c``) keeps the surface distance
of the two pieces (capsules and spheres in closed form, hull pieces by the hull network) above
the self thresholds with an escape row on the relative Jacobian of their closest points; the numpy
reference of those rows, and the reasoning, is :mod:`neuroavoid.reference.self_rows`.

Adjacent links (the same body, or no other link's body between their bodies along the chain)
always touch at their joint and are never paired; nor are two links that no joint of the arm
moves relative to each other (:func:`rigid_links`: a gripper's two fingers, siblings on the
hand): their distance is what it is, no row could change it.  Nor, by default, two pieces
whose bodies the model's ``<contact><exclude>`` names (:func:`model_filtered`): a model that
excludes ``link5``/``link7`` states that those bodies may come as close as their joints allow,
as MuJoCo lets them.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.arm.bodies import chain_joints, link_collision_geoms
from neuroavoid.errors import ParameterError

__all__ = ["adjacent_links", "model_filtered", "rigid_links", "self_pairs"]


def _chain(model: mujoco.MjModel, body: int) -> list[int]:
    """The body, its parent, ..., the world."""
    out = [body]
    while out[-1] != 0:
        out.append(int(model.body_parentid[out[-1]]))
    return out


def adjacent_links(model: mujoco.MjModel, link_bodies: ArrayLike) -> NDArray[np.bool_]:
    """``(p, p)`` True where two links are adjacent in the chain: the same body, or one body
    an ancestor of the other with no other link's body between them."""
    bodies = [int(b) for b in np.asarray(link_bodies, dtype=np.intp).reshape(-1)]
    chains = [_chain(model, b) for b in bodies]
    p = len(bodies)
    adj = np.zeros((p, p), dtype=bool)
    for i in range(p):
        for j in range(p):
            if bodies[i] == bodies[j]:
                adj[i, j] = True
                continue
            for lo, hi in ((i, j), (j, i)):
                path = chains[hi]  # hi's body up to the world
                if bodies[lo] in path:
                    between = set(path[1 : path.index(bodies[lo])])
                    adj[i, j] |= not any(bodies[k] in between for k in range(p))
    return adj


def rigid_links(
    model: mujoco.MjModel, link_bodies: ArrayLike, joint_ids: ArrayLike
) -> NDArray[np.bool_]:
    """``(p, p)`` True where no joint of ``joint_ids`` lies on the tree path between two
    links' bodies: the joints above their common ancestor are on both root chains
    (:func:`neuroavoid.arm.bodies.chain_joints`), those on the path on one only; the arm's
    joints cannot change their distance."""
    arm = {int(j) for j in np.asarray(joint_ids, dtype=np.intp).reshape(-1)}
    chains = [set(chain_joints(model, int(b))) & arm
              for b in np.asarray(link_bodies, dtype=np.intp).reshape(-1)]  # fmt: skip
    return np.array([[not (a ^ b) for b in chains] for a in chains], dtype=bool).reshape(
        len(chains), len(chains)
    )


def model_filtered(
    model: mujoco.MjModel, link_bodies: ArrayLike, link_geoms: Sequence[int | None] | None = None
) -> NDArray[np.bool_]:
    """``(p, p)`` True where the model's ``<contact><exclude>`` elements keep two links' pieces
    apart as MuJoCo does: every geom of one piece and every geom of the other sit on bodies an
    exclude names (each geom's own body, as MuJoCo tests it) and no explicit ``<pair>`` joins
    them.  A piece's geoms: ``link_geoms[i]`` (its geom id) or, for a piece that is not one
    geom (None), the colliding geoms of its body and the bodies welded to it.

    ``contype``/``conaffinity`` bits are not read: a model that turns its arm's collisions
    off that way (the PA10's) lets the links pass through each other in the simulation, and
    the self rows are then the only thing keeping them apart."""
    bodies = [int(b) for b in np.asarray(link_bodies, dtype=np.intp).reshape(-1)]
    p = len(bodies)
    out = np.zeros((p, p), dtype=bool)
    excluded = {(int(s) >> 16, int(s) & 0xFFFF) for s in model.exclude_signature}
    if not excluded:  # most models: nothing to look up
        return out
    explicit = {frozenset((int(a), int(b))) for a, b in zip(model.pair_geom1, model.pair_geom2,
                                                             strict=True)}  # fmt: skip
    given = list(link_geoms) if link_geoms is not None else [None] * p
    geoms = [[g] if g is not None else link_collision_geoms(model, b)
             for g, b in zip(given, bodies, strict=True)]  # fmt: skip

    def kept_apart(ga: int, gb: int) -> bool:
        a, b = int(model.geom_bodyid[ga]), int(model.geom_bodyid[gb])
        return ((a, b) in excluded or (b, a) in excluded) and frozenset((ga, gb)) not in explicit

    for i in range(p):
        for j in range(i + 1, p):
            out[i, j] = out[j, i] = bool(geoms[i] and geoms[j]) and all(
                kept_apart(ga, gb) for ga in geoms[i] for gb in geoms[j]
            )
    return out


def self_pairs(
    model: mujoco.MjModel,
    link_names: Sequence[str],
    link_bodies: ArrayLike,
    pairs: Sequence[tuple[str, str]] = (),
    exclude: Sequence[tuple[str, str]] = (),
    joint_ids: ArrayLike | None = None,
    link_geoms: Sequence[int | None] | None = None,
) -> NDArray[np.intp]:
    """The self pairs as link indices, (S, 2): ``pairs`` (link names) or, when empty, every
    pair of links that are not adjacent (:func:`adjacent_links`), not excluded by the model
    (:func:`model_filtered`; ``link_geoms`` each piece's geom id) and, given the arm's
    ``joint_ids``, not rigidly linked (:func:`rigid_links`); less ``exclude``.  A pair the
    model excludes may still be named in ``pairs``.

    Raises:
        ParameterError: a name that is not one of the links, a pair of two adjacent links
            (they touch at their joint: a row would hold the arm still), or a given pair no
            joint of the arm moves relative to each other.
    """
    names = list(link_names)
    adj = adjacent_links(model, link_bodies)
    rigid = (np.zeros_like(adj) if joint_ids is None
             else rigid_links(model, link_bodies, joint_ids))  # fmt: skip

    def index(pair, key: str) -> tuple[int, int]:
        out = []
        for name in pair:
            if name not in names:
                raise ParameterError(
                    f"{key}: {name!r} is not a link of the arm; its links are {names}"
                )
            out.append(names.index(name))
        return out[0], out[1]

    if pairs:
        chosen = []
        for pair in pairs:
            i, j = index(pair, "self_pairs")
            if adj[i, j]:
                raise ParameterError(
                    f"self_pairs: links {pair[0]!r} and {pair[1]!r} are adjacent in the chain "
                    "(they meet at a joint, so they always touch); pair links with at least "
                    "one link between them"
                )
            if rigid[i, j]:
                raise ParameterError(
                    f"self_pairs: no joint of the arm moves links {pair[0]!r} and {pair[1]!r} "
                    "relative to each other, so no row could change their distance; pair links "
                    "with one of the arm's joints between them"
                )
            chosen.append((min(i, j), max(i, j)))
    else:
        chosen = [(i, j) for i in range(len(names)) for j in range(i + 1, len(names))]
        filtered = model_filtered(model, link_bodies, link_geoms)
        chosen = [(i, j) for i, j in chosen
                  if not adj[i, j] and not rigid[i, j] and not filtered[i, j]]  # fmt: skip
    dropped = set()
    for pair in exclude:
        i, j = index(pair, "self_exclude")
        dropped.add((min(i, j), max(i, j)))
    kept = list(dict.fromkeys(p for p in chosen if p not in dropped))
    return np.array(kept, dtype=np.intp).reshape(-1, 2)
