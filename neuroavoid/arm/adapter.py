"""Arm adapter: end-effector and link-segment kinematics of any MJCF arm.

The adapter is built once from a model and names; every name is looked up at construction, so a
typo fails at once with the list of valid names.  Per control tick, :meth:`ArmAdapter.update`
runs the cheapest MuJoCo calls that make positions and Jacobians valid, and the accessors only read.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.arm.bodies import refuse_ball_joints
from neuroavoid.errors import GeometryError, NeuroavoidError, UnknownNameError, name_to_id
from neuroavoid.geometry.polytope import Polytope

__all__ = ["LinkSpec", "ArmAdapter", "find_end_effector", "lookup_id"]

_MIN_LINK_LENGTH = 1e-6  # [m]


@dataclass(frozen=True)
class LinkSpec:
    """One link of the arm, modelled as a segment (the paper's link) with a capsule radius, or
    as a sphere (a point piece: ``end=None``).

    Attributes:
        name: label used in logs and errors.
        start: site or body name at the first end (a body stands for its origin), or
            ``(body name, (x, y, z))``: a point fixed in that body's frame [m].
        end: the second end, in the same forms; None: the link is the sphere of ``radius``
            around ``start`` (a body holding only a sphere geom is derived so).
        radius: capsule radius around the segment, in [m]; clearance = distance - radius.
        body: body the segment is rigidly fixed to, whose Jacobian moves its points; defaults to
            the body of ``start``.
        geom: the link's collision geom (a name, or ``"#N"`` for geom id N of an unnamed one),
            used for ground-truth distances (optional).
        hull: a hull piece (needs ``geom``): obstacle distances are measured to the geom's
            convex hull itself (:mod:`neuroavoid.arm.pieces`); ``start``, ``end`` and
            ``radius`` are then a capsule that covers the geom, for the broad phase and the
            self pairs, and the thresholds apply to the hull's surface (no radius).
    """

    name: str
    start: str | tuple[str, tuple[float, float, float]]
    end: str | tuple[str, tuple[float, float, float]] | None
    radius: float = 0.0
    body: str | None = None
    geom: str | None = None
    hull: bool = False


def _names(model: mujoco.MjModel, objtype: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, objtype, i) or "" for i in range(count)]


def find_end_effector(model: mujoco.MjModel, ee: str) -> tuple[int, int]:
    """``(site id or -1, body id)`` of an end effector named by a site or a body."""
    sid = name_to_id(model, mujoco.mjtObj.mjOBJ_SITE, ee, "ee")
    if sid >= 0:
        return int(sid), int(model.site_bodyid[sid])
    bid = name_to_id(model, mujoco.mjtObj.mjOBJ_BODY, ee)
    if bid < 0:
        valid = _names(model, mujoco.mjtObj.mjOBJ_SITE, model.nsite)
        valid += _names(model, mujoco.mjtObj.mjOBJ_BODY, model.nbody)
        raise UnknownNameError("end-effector site or body", ee, valid)
    return -1, int(bid)


def lookup_id(
    model: mujoco.MjModel, objtype: mujoco.mjtObj, kind: str, count: int, name: str
) -> int:
    """The id of the ``kind`` named ``name`` (``count``: how many the model has), or an
    :class:`UnknownNameError` listing the valid names."""
    idx = name_to_id(model, objtype, name, f"{kind} name")
    if idx < 0:
        raise UnknownNameError(kind, name, _names(model, objtype, count))
    return int(idx)


class ArmAdapter:
    """Kinematics of an arm: end-effector position and Jacobian, link segments, point Jacobians.

    Args:
        model: the MuJoCo model.
        joints: names of the arm's 1-dof joints (hinge or slide), in chain order; n = len(joints).
        ee_site: name of the end-effector site (or of a body: its origin and frame).
        links: the link segments checked against obstacles.

    Raises:
        UnknownNameError: a joint, site or body name is not in the model.
        ParameterError: a ball or free joint between the root and the end effector.
        GeometryError: a link has zero length at the model's reference pose.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        joints: Sequence[str],
        ee_site: str,
        links: Sequence[LinkSpec],
    ) -> None:
        self.model = model
        if len(joints) == 0:
            raise NeuroavoidError("an arm needs at least one joint; got an empty joint list")
        self.joint_names = tuple(joints)
        twice = sorted({j for j in self.joint_names if self.joint_names.count(j) > 1})
        if twice:
            raise NeuroavoidError(
                f"joints {twice} are given more than once in {list(self.joint_names)}; name each "
                "of the arm's joints once, root to end effector"
            )
        self.joint_ids = np.array(
            [lookup_id(model, mujoco.mjtObj.mjOBJ_JOINT, "joint", model.njnt, j) for j in joints]
        )
        for name, jid in zip(joints, self.joint_ids, strict=True):
            jtype = int(model.jnt_type[jid])
            if jtype not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                raise NeuroavoidError(
                    f"joint {name!r} is of type {mujoco.mjtJoint(jtype).name}; the arm adapter "
                    "takes hinge and slide joints only"
                )
        self.qpos_adr = model.jnt_qposadr[self.joint_ids].copy()
        self.dof_adr = model.jnt_dofadr[self.joint_ids].copy()
        self.ee_site = ee_site
        #: The end-effector site (-1 when the end effector is a body's frame) and its body.
        self.ee_site_id, self.ee_body_id = find_end_effector(model, ee_site)
        refuse_ball_joints(model, self.ee_body_id, ee_site)
        self.links = tuple(links)
        #: Per link: True for a sphere (``end`` None: both ends at ``start``, a point piece).
        self.link_point = np.array([spec.end is None for spec in links], dtype=bool)
        self._ends = [
            (self._endpoint(spec.start), self._endpoint(spec.end or spec.start)) for spec in links
        ]
        self.link_body_ids = np.array(
            [
                lookup_id(model, mujoco.mjtObj.mjOBJ_BODY, "body", model.nbody, spec.body)
                if spec.body is not None
                else self._endpoint_body(end[0])
                for spec, end in zip(links, self._ends, strict=True)
            ],
            dtype=int,
        )
        self.link_geom_ids = [None if spec.geom is None else self._geom_id(spec.geom)
                              for spec in links]  # fmt: skip
        #: Per link: True for a hull piece (distances to its geom's convex hull).
        self.link_hull = np.array([bool(spec.hull) for spec in links], dtype=bool)
        #: Per link: the radius of the capsule that covers it (a hull piece's covering capsule).
        self.envelope_radii = np.array([spec.radius for spec in links], dtype=float)
        if np.any(~np.isfinite(self.envelope_radii)) or np.any(self.envelope_radii < 0):
            raise GeometryError(
                f"link radii must be finite and >= 0, got {self.envelope_radii.tolist()}"
            )
        #: Per link: the radius the surface reading subtracts (0 for a hull piece, whose
        #: distance is to its surface already).
        self.radii = np.where(self.link_hull, 0.0, self.envelope_radii)
        self._jacp = np.zeros((3, model.nv))
        self._check_link_lengths()
        #: Per link: a hull piece's polytope in its body's frame (None for other links).
        self.hulls = self._hulls()

    @property
    def n(self) -> int:
        """Number of arm joints."""
        return len(self.joint_names)

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(spec.name for spec in self.links)

    @property
    def segment_ends(self) -> tuple[tuple[tuple, tuple], ...]:
        """Per link, where its two ends are read: ``("site" | "body", id)`` or
        ``("point", body id, offset)`` each."""
        return tuple((a, b) for a, b in self._ends)

    def end_frames(self) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
        """Every segment end as a body and an offset in its frame: (p, 2) ids, (p, 2, 3) [m]."""
        bodies = np.zeros((len(self._ends), 2), dtype=np.intp)
        offsets = np.zeros((len(self._ends), 2, 3))
        for i, ends in enumerate(self._ends):
            for j, end in enumerate(ends):
                if end[0] == "site":
                    bodies[i, j] = self.model.site_bodyid[end[1]]
                    offsets[i, j] = self.model.site_pos[end[1]]
                elif end[0] == "body":
                    bodies[i, j] = end[1]
                else:
                    bodies[i, j], offsets[i, j] = end[1], end[2]
        return bodies, offsets

    def ee_frame(self) -> tuple[int, NDArray[np.float64], NDArray[np.float64]]:
        """The end effector as a body, an offset (3,) and a rotation (3, 3) in its frame."""
        if self.ee_site_id < 0:
            return self.ee_body_id, np.zeros(3), np.eye(3)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, self.model.site_quat[self.ee_site_id])
        return self.ee_body_id, self.model.site_pos[self.ee_site_id].copy(), R.reshape(3, 3)

    # -- construction helpers -------------------------------------------------------------------

    def _endpoint(self, name) -> tuple:
        if not isinstance(name, str):
            body, offset = name
            bid = lookup_id(self.model, mujoco.mjtObj.mjOBJ_BODY, "body", self.model.nbody, body)
            off = np.asarray(offset, dtype=float)
            if off.shape != (3,) or not np.all(np.isfinite(off)):
                raise GeometryError(
                    f"link end offset in body {body!r} must be 3 finite numbers [m], got {offset!r}"
                )
            return ("point", int(bid), off)
        sid = name_to_id(self.model, mujoco.mjtObj.mjOBJ_SITE, name)
        if sid >= 0:
            return ("site", int(sid))
        bid = name_to_id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
        if bid >= 0:
            return ("body", int(bid))
        valid = _names(self.model, mujoco.mjtObj.mjOBJ_SITE, self.model.nsite) + _names(
            self.model, mujoco.mjtObj.mjOBJ_BODY, self.model.nbody
        )
        raise UnknownNameError("site or body", name, valid)

    def _geom_id(self, name: str) -> int:
        if name.startswith("#") and name[1:].isdigit() and int(name[1:]) < self.model.ngeom:
            return int(name[1:])
        return lookup_id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "geom", self.model.ngeom, name)

    def _hulls(self) -> list[Polytope | None]:
        from neuroavoid.arm.hulls import hull_in_body

        if not self.link_hull.any():
            return [None] * len(self.links)
        data = mujoco.MjData(self.model)
        mujoco.mj_kinematics(self.model, data)
        out: list[Polytope | None] = []
        for spec, g, body in zip(self.links, self.link_geom_ids, self.link_body_ids, strict=True):
            if not spec.hull:
                out.append(None)
                continue
            if g is None:
                raise GeometryError(
                    f"link {spec.name!r} is a hull piece but names no geom; give geom=<name>"
                )
            out.append(hull_in_body(self.model, data, int(g), int(body)))
        return out

    def _endpoint_body(self, end: tuple) -> int:
        return int(self.model.site_bodyid[end[1]]) if end[0] == "site" else int(end[1])

    def _check_link_lengths(self) -> None:
        data = mujoco.MjData(self.model)
        mujoco.mj_kinematics(self.model, data)
        for spec, seg in zip(self.links, self.segments(data), strict=True):
            length = float(np.linalg.norm(seg[1] - seg[0]))
            if spec.end is not None and length < _MIN_LINK_LENGTH:
                raise GeometryError(
                    f"link {spec.name!r} from {spec.start!r} to {spec.end!r} has length "
                    f"{length:.3g} m at the reference pose; a link segment needs two distinct "
                    "ends (pick other sites), or give end=None for a sphere of the link's "
                    "radius around start"
                )

    # -- per tick -------------------------------------------------------------------------------

    def update(self, data: mujoco.MjData) -> None:
        """Make positions and Jacobians valid for ``data.qpos``.

        ``mj_kinematics`` gives the frames; ``mj_comPos`` the ``cdof`` that ``mj_jac`` reads.
        This is cheaper than ``mj_forward``, which would also run dynamics.
        """
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_comPos(self.model, data)

    def q(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """Arm joint positions, shape (n,)."""
        return data.qpos[self.qpos_adr].copy()

    def qdot(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """Arm joint velocities, shape (n,)."""
        return data.qvel[self.dof_adr].copy()

    def ee_position(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """End-effector site position in the world frame, shape (3,), in [m]."""
        if self.ee_site_id < 0:
            return data.xpos[self.ee_body_id].copy()
        return data.site_xpos[self.ee_site_id].copy()

    def ee_jacobian(self, data: mujoco.MjData, rotation: bool = False) -> NDArray[np.float64]:
        """End-effector Jacobian: shape (3, n), or (6, n) with the rotational rows below."""
        jacp = np.zeros((3, self.model.nv))
        jacr = np.zeros((3, self.model.nv)) if rotation else None
        if self.ee_site_id < 0:
            mujoco.mj_jacBody(self.model, data, jacp, jacr, self.ee_body_id)
        else:
            mujoco.mj_jacSite(self.model, data, jacp, jacr, self.ee_site_id)
        if jacr is None:
            return jacp[:, self.dof_adr]
        return np.vstack([jacp[:, self.dof_adr], jacr[:, self.dof_adr]])

    def segments(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """Link segment endpoints in the world frame, shape (p, 2, 3), in [m]."""
        out = np.empty((len(self._ends), 2, 3))
        for i, ends in enumerate(self._ends):
            for j, end in enumerate(ends):
                if end[0] == "site":
                    out[i, j] = data.site_xpos[end[1]]
                elif end[0] == "body":
                    out[i, j] = data.xpos[end[1]]
                else:
                    out[i, j] = data.xpos[end[1]] + data.xmat[end[1]].reshape(3, 3) @ end[2]
        return out

    def point_jacobian(
        self, data: mujoco.MjData, link: int, point: ArrayLike
    ) -> NDArray[np.float64]:
        """Translational Jacobian of a world point moving with link ``link``, shape (3, n)."""
        mujoco.mj_jac(
            self.model,
            data,
            self._jacp,
            None,
            np.asarray(point, dtype=float),
            int(self.link_body_ids[link]),
        )
        return self._jacp[:, self.dof_adr].copy()

    def point_jacobians(
        self, data: mujoco.MjData, links: ArrayLike, points: ArrayLike
    ) -> NDArray[np.float64]:
        """Jacobians of several points, one per (link index, point) pair: shape (k, 3, n)."""
        links = np.asarray(links, dtype=int)
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        out = np.empty((len(links), 3, self.n))
        for k, (link, point) in enumerate(zip(links, points, strict=True)):
            out[k] = self.point_jacobian(data, int(link), point)
        return out
