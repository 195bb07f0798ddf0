"""What a model's joints move: the chain of joints to a body, the bodies and collision geoms
they move, each joint's velocity actuator.  Functions of the compiled model only."""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "chain_joints",
    "moving_bodies",
    "arm_collision_geoms",
    "base_collision_geoms",
    "link_collision_geoms",
    "velocity_actuators",
]


def chain_joints(model: mujoco.MjModel, body: int) -> list[int]:
    """1-dof joints from the root down to ``body``."""
    found: list[int] = []
    while body > 0:
        start, count = int(model.body_jntadr[body]), int(model.body_jntnum[body])
        for j in reversed(range(start, start + count)):
            if int(model.jnt_type[j]) in (
                int(mujoco.mjtJoint.mjJNT_HINGE),
                int(mujoco.mjtJoint.mjJNT_SLIDE),
            ):
                found.append(j)
        body = int(model.body_parentid[body])
    return found[::-1]


def moving_bodies(model: mujoco.MjModel, joint_ids) -> list[int]:
    """Bodies moved by the given joints: the joints' bodies and their descendants."""
    first = {int(model.jnt_bodyid[j]) for j in joint_ids}
    out = []
    for b in range(1, model.nbody):
        node = b
        while node > 0 and node not in first:
            node = int(model.body_parentid[node])
        if node > 0:
            out.append(b)
    return out


def arm_collision_geoms(model: mujoco.MjModel, joint_ids) -> list[int]:
    """Colliding geoms (contype or conaffinity set) of the bodies the joints move."""
    moving = set(moving_bodies(model, joint_ids))
    return [
        g
        for g in range(model.ngeom)
        if int(model.geom_bodyid[g]) in moving
        and (model.geom_contype[g] or model.geom_conaffinity[g])
    ]


def base_collision_geoms(model: mujoco.MjModel, joint_ids) -> list[int]:
    """Colliding geoms of the arm's fixed base: the bodies between the world and the first
    joint's body (a pedestal, a base link), not the world body itself (the floor) and not the
    bodies the joints move.  No joint can move them out of the way."""
    if len(joint_ids) == 0:
        return []
    first = min((int(model.jnt_bodyid[j]) for j in joint_ids), key=lambda b: _depth(model, b))
    base, node = set(), int(model.body_parentid[first])
    while node > 0:
        base.add(node)
        node = int(model.body_parentid[node])
    return [
        g
        for g in range(model.ngeom)
        if int(model.geom_bodyid[g]) in base
        and (model.geom_contype[g] or model.geom_conaffinity[g])
    ]


def _depth(model: mujoco.MjModel, body: int) -> int:
    depth = 0
    while body > 0:
        body, depth = int(model.body_parentid[body]), depth + 1
    return depth


def link_collision_geoms(model: mujoco.MjModel, body: int) -> list[int]:
    """Colliding geoms on ``body`` and its descendants reached without crossing a joint."""
    group = {body}
    for b in range(body + 1, model.nbody):
        if int(model.body_parentid[b]) in group and int(model.body_jntnum[b]) == 0:
            group.add(b)
    return [
        g
        for g in range(model.ngeom)
        if int(model.geom_bodyid[g]) in group
        and (model.geom_contype[g] or model.geom_conaffinity[g])
    ]


def velocity_actuators(model: mujoco.MjModel, joint_ids) -> NDArray[np.intp] | None:
    """The velocity actuator of each joint, in joint order, or None if a joint has none."""
    out = []
    for jid in joint_ids:
        found = [
            a
            for a in range(model.nu)
            if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
            and model.actuator_trnid[a, 0] == jid
            and model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_AFFINE
            and model.actuator_biasprm[a, 1] == 0
            and model.actuator_biasprm[a, 2] < 0
            and model.actuator_gainprm[a, 0] == -model.actuator_biasprm[a, 2]
        ]
        if not found:
            return None
        out.append(found[0])
    return np.array(out, dtype=np.intp)
