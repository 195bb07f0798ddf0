"""What a model's joints move: the chain of joints to a body, the bodies and collision geoms
they move, each joint's velocity actuator.  Functions of the compiled model only."""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from neuroavoid.errors import ParameterError

__all__ = [
    "chain_joints",
    "refuse_ball_joints",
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


_MULTI_DOF = {int(mujoco.mjtJoint.mjJNT_BALL): "ball", int(mujoco.mjtJoint.mjJNT_FREE): "free"}


def refuse_ball_joints(model: mujoco.MjModel, body: int, ee: str) -> None:
    """Refuse a ball or free joint between the root and ``body`` (the end effector's, named
    ``ee``): the controller commands 1-dof joints only, so such a joint would move the hand
    with nothing to command or compensate it (it was left out of the chain, and the hand
    drifted)."""
    while body > 0:
        start, count = int(model.body_jntadr[body]), int(model.body_jntnum[body])
        for j in range(start, start + count):
            kind = _MULTI_DOF.get(int(model.jnt_type[j]))
            if kind is not None:
                name = model.joint(j).name or f"#{j}"
                raise ParameterError(
                    f"{kind} joint {name!r} (body {model.body(body).name or body!r}) lies "
                    f"between the root and the end effector {ee!r}: the controller commands "
                    "hinge and slide joints only, and a joint it cannot command would let the "
                    "hand drift; replace it by hinges (one per axis) or lock it (remove the "
                    "joint from the model: its body then moves rigidly with its parent)"
                )
        body = int(model.body_parentid[body])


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
