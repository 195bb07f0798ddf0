"""The obstacle-avoiding velocity controller as a component for any loop.

::

    ctrl = neuroavoid.Controller(model, ee="attachment_site", obstacles=["ball", "box_geom"])
    while running:
        out = ctrl.step(data, target_pos, target_vel)
        ctrl.apply(data, out)                   # data.ctrl[ctrl.actuators] = out.qdot
        mujoco.mj_step(model, data)

Each :meth:`Controller.step` runs the compiled tick (``neuroavoid/control/_core.c``): kinematics
from
the arm's joint axes and anchors, the obstacles' poses read from ``MjData`` (their velocities
from the poses' change between ticks, or given), the GPNN's critical points, the escape rows,
the velocity box and the IDNN, with the networks' states carried from tick to tick.  ``run()``
calls the same tick through MuJoCo's control callback.
"""

from __future__ import annotations

import ctypes
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.arm.adapter import ArmAdapter, LinkSpec, find_end_effector
from neuroavoid.arm.chain import chain_joints, derive_links, moving_bodies
from neuroavoid.control import core
from neuroavoid.control.config import METHODS, ControllerConfig
from neuroavoid.control.self_pairs import self_pairs
from neuroavoid.errors import GeometryError, NeuroavoidError, ParameterError, UnknownNameError
from neuroavoid.geometry.polytope import Polytope
from neuroavoid.geometry.shapes import geom_exact, geom_polytope, skeleton_order

__all__ = ["Controller", "StepResult", "ObstacleFrame", "ControllerConfig", "geom_frame"]

_C = core.CONSTANTS
_MAX_JOINTS = _C["MAX_JOINTS"]
# Pointers set per MjData (bind) or per tick.
_BOUND = {"qpos", "qvel", "xpos", "xmat", "xanchor", "xaxis", "geom_xpos", "geom_xmat", "ctrl"}


@dataclass(frozen=True)
class ObstacleFrame:
    """A convex obstacle in the frame of a geom or body of the model: a polytope, or (geom
    frames only) an exact sphere or capsule centred at the frame's origin, a capsule's axis
    along the frame's z axis (MuJoCo's convention).

    ``shape`` is ``polytope`` (the GPNN works on ``polytope``), ``sphere`` or ``capsule`` (the
    GPNN projects onto the exact shape of ``size`` = (radius, half length) [m]; ``polytope``
    then is the circumscribed polytope, kept for inspection only).
    """

    name: str
    kind: str  # "geom" or "body"
    id: int
    polytope: Polytope
    approximation_error: float = 0.0  # [m] circumscribed polytope of a curved geom
    shape: str = "polytope"
    size: tuple[float, float] = (0.0, 0.0)  # sphere or capsule: radius, half length [m]

    def __post_init__(self) -> None:
        if self.shape not in OBSTACLE_KINDS:
            raise ParameterError(
                f"obstacle shape must be one of {OBSTACLE_KINDS}, got {self.shape!r}"
            )
        if self.shape != "polytope" and self.kind != "geom":
            raise ParameterError(f"an exact {self.shape} obstacle lives in a geom frame")

    @property
    def exact(self) -> bool:
        """True for a sphere or capsule handled exactly."""
        return self.shape != "polytope"

    def bounding_ball(self) -> tuple[NDArray[np.float64], float]:
        """A ball containing the obstacle (the broad phase's): centre in the frame, radius [m]."""
        if self.exact:
            return np.zeros(3), float(self.size[0] + self.size[1])
        v = self.polytope.vertex_array()
        centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
        return centre, float(np.linalg.norm(v - centre, axis=1).max())


OBSTACLE_KINDS = ("polytope", "sphere", "capsule")


def geom_frame(
    model: mujoco.MjModel, geom: int, name: str, max_error: float, exact: bool = True
) -> ObstacleFrame:
    """The obstacle of a geom: a sphere or capsule exactly (with ``exact``), any other convex
    geom as its polytope (circumscribed within ``max_error`` [m] when curved)."""
    shape = geom_exact(model, geom) if exact else None
    if shape is not None:
        # The circumscribed polytope only for inspection: a coarse one is enough.
        poly = geom_polytope(model, geom, max(max_error, 0.2 * shape.radius)).polytope
        return ObstacleFrame(
            name, "geom", int(geom), poly, 0.0, shape.kind, (shape.radius, shape.half_length)
        )
    poly_shape = geom_polytope(model, geom, max_error)
    return ObstacleFrame(name, "geom", int(geom), poly_shape.polytope, poly_shape.error)


class StepResult(NamedTuple):
    """What one tick computed.

    Attributes:
        qdot: the joint velocity command, (n,) [rad/s].
        status: ``ok`` (the network's command, within ``config.idnn_tol`` of the exact
            solution of (8)), ``lagging`` (farther: the exact solution was sent),
            ``infeasible`` ((8) has no solution, certified by a Farkas vector: the safe
            fallback, escape rows and box kept, tracking given up) or ``unsafe`` (not even
            the escape rows could be kept).
        residual: the IDNN's largest KKT residual of problem (8) after its Euler steps.
        distance: the certified segment distance per (link, obstacle) pair the controller
            acted on, ``min(|OC|, distance_bound)``, (pairs,) [m].
        obstacle_point, link_point: the critical points O and C per pair, (pairs, 3) [m].
        active_rows: escape rows in this tick's problem.
        blocked: a joint has not followed the command for ``config.blocked_time``.
        distance_bound: the GPNN's certified lower bound on each pair's distance [m].
        error: the network's distance from the exact command, inf-norm [rad/s] (NaN when
            (8) has no solution).
        infeasibility_margin: the Farkas certificate's margin when (8) is infeasible (NaN
            otherwise); :meth:`Controller.farkas` gives the vector.
        self_distance: with ``config.self_collision``, the surface distance of each self pair
            (:attr:`Controller.self_pairs`), segment distance minus both radii [m] (empty
            otherwise).
    """

    qdot: NDArray[np.float64]
    status: str
    residual: float
    distance: NDArray[np.float64]
    obstacle_point: NDArray[np.float64]
    link_point: NDArray[np.float64]
    active_rows: int
    blocked: bool
    distance_bound: NDArray[np.float64]
    error: float
    infeasibility_margin: float
    self_distance: NDArray[np.float64] = np.zeros(0)


class NoRedundancyWarning(UserWarning):
    """The task takes every degree of freedom: avoiding means leaving the task."""


def check_redundancy(n: int, config: ControllerConfig, joints) -> None:
    """Refuse a task the arm cannot track at all (n < m); warn when nothing is left for
    avoidance (n == m): every escape then costs tracking, and ticks near obstacles will be
    reported infeasible."""
    m = 6 if config.orientation else 3
    task = "position and orientation (m = 6)" if config.orientation else "position (m = 3)"
    if n < m:
        raise ParameterError(
            f"the arm has {n} joints {list(joints)} but the task is {task}: it cannot be "
            "tracked; use a position-only task (orientation = false) or an arm with more joints"
        )
    if n == m and config.method != "none":
        warnings.warn(
            f"the arm has {n} joints and the task is {task}: no redundancy is left, so the "
            "controller can avoid an obstacle only by leaving the task (those ticks are reported "
            "infeasible); use a position-only task to keep redundancy",
            NoRedundancyWarning,
            stacklevel=3,
        )


def _velocity_actuators(model: mujoco.MjModel, joint_ids) -> NDArray[np.intp] | None:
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


def resolve_obstacles(
    model: mujoco.MjModel, obstacles, max_error: float, exact: bool = True
) -> list[ObstacleFrame]:
    """Obstacles given as geom names, body names (each of its geoms) or ``(body, vertices)``;
    sphere and capsule geoms exactly unless ``exact`` is False."""
    out: list[ObstacleFrame] = []
    for item in obstacles:
        if isinstance(item, ObstacleFrame):
            out.append(item)
            continue
        if isinstance(item, tuple) and len(item) == 2:
            body, vertices = item
            bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, str(body))
            if bid < 0:
                names = [model.body(i).name for i in range(model.nbody)]
                raise UnknownNameError("obstacle body", str(body), names)
            out.append(ObstacleFrame(str(body), "body", int(bid), Polytope.from_vertices(vertices)))
            continue
        if not isinstance(item, str):
            raise ParameterError(
                f"an obstacle is a geom or body name or (body, vertices); got {item!r}"
            )
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, item)
        if g >= 0:
            out.append(geom_frame(model, int(g), item, max_error, exact))
            continue
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, item)
        if b < 0:
            names = [model.geom(i).name for i in range(model.ngeom) if model.geom(i).name]
            names += [model.body(i).name for i in range(model.nbody) if model.body(i).name]
            raise UnknownNameError("obstacle geom or body", item, names)
        geoms = [i for i in range(model.ngeom) if int(model.geom_bodyid[i]) == b]
        if not geoms:
            raise GeometryError(f"obstacle body {item!r} has no geoms; give a geom or vertices")
        for i in geoms:
            out.append(geom_frame(model, i, f"{item}/{model.geom(i).name or i}", max_error, exact))
    return out


class Controller:
    """Obstacle-avoiding joint-velocity controller for an arm of a compiled MuJoCo model.

    Args:
        model: the user's compiled ``MjModel`` (it is not copied or edited).
        ee: end-effector site or body name.
        obstacles: geom names, body names (every geom of the body) or ``(body, vertices)``
            (a convex hull of points fixed in the body's frame); geoms of mocap bodies, free
            bodies, bodies moved by other joints and static geoms all work.  Spheres and
            capsules are avoided exactly (``exact_shapes``); cylinders and ellipsoids (and
            spheres and capsules with ``exact_shapes=False``) become circumscribed polytopes
            within ``max_error`` [m].
        config: controller parameters (all checked when the config is built).
        joints: the arm's hinge/slide joints (default: the chain from the root to ``ee``).
        links: link segments (default: derived between the joint anchors, with capsule radii
            that contain each link's collision geoms).
        velocity_limits: (n,) [rad/s] (default: the ``ctrlrange`` of the velocity actuators).
        exclude_geoms: collision geoms (names, or ``"#N"``) left out of the derived capsules.
        actuators: the velocity actuators written by :meth:`apply`, one per joint; default:
            found on the joints (velocity servos: ``<velocity joint=.../>``).  Without any,
            ``step`` still computes ``qdot`` for the user's own servo (or add velocity servos
            with :func:`neuroavoid.prepare_arm`).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        ee: str,
        obstacles: Sequence[Any] = (),
        config: ControllerConfig | None = None,
        *,
        joints: Sequence[str] | None = None,
        links: Sequence[LinkSpec] | None = None,
        velocity_limits: ArrayLike | None = None,
        actuators: Sequence[int | str] | None = None,
        max_error: float = 0.003,
        exclude_geoms: Sequence[str] = (),
        exact_shapes: bool = True,
    ) -> None:
        if not isinstance(model, mujoco.MjModel):
            raise ParameterError(f"model must be a compiled mujoco.MjModel, got {type(model)}")
        if joints is None or links is None:
            if joints is None:
                ids = chain_joints(model, find_end_effector(model, ee)[1])
                if not ids:
                    raise NeuroavoidError(
                        f"no hinge or slide joints between the root and the end effector {ee!r}"
                    )
                joints = [model.joint(j).name for j in ids]
            if links is None:
                data = mujoco.MjData(model)
                mujoco.mj_kinematics(model, data)
                ids = [model.joint(j).id for j in joints]
                links = derive_links(model, data, ids, exclude_geoms)
        arm = ArmAdapter(model, list(joints), ee, list(links))
        frames = resolve_obstacles(model, obstacles, max_error, exact_shapes)
        self._setup(arm, frames, config or ControllerConfig(), velocity_limits, actuators)

    @classmethod
    def for_arm(
        cls,
        arm: ArmAdapter,
        obstacles: Sequence[ObstacleFrame],
        config: ControllerConfig,
        velocity_limits: ArrayLike | None = None,
        write_ctrl: bool = False,
    ) -> Controller:
        """A controller on an existing arm adapter and resolved obstacles (``run()``)."""
        self = cls.__new__(cls)
        self._setup(arm, list(obstacles), config, velocity_limits, None)
        self._write_ctrl = write_ctrl
        return self

    # -- construction ----------------------------------------------------------------------

    def _setup(self, arm: ArmAdapter, frames, config, velocity_limits, actuators) -> None:
        if not isinstance(config, ControllerConfig):
            raise ParameterError(f"config must be a ControllerConfig, got {type(config)}")
        model = arm.model
        self.model, self.arm, self.config = model, arm, config
        self.obstacles: list[ObstacleFrame] = list(frames)
        n = arm.n
        if n > _MAX_JOINTS:
            raise ParameterError(f"the controller takes at most {_MAX_JOINTS} joints, got {n}")
        if actuators is None:
            self.actuators = _velocity_actuators(model, arm.joint_ids)
        else:
            self.actuators = np.array(
                [a if isinstance(a, int | np.integer) else model.actuator(a).id for a in actuators],
                dtype=np.intp,
            )
            if self.actuators.shape != (n,):
                raise ParameterError(f"give one actuator per joint ({n}), got {actuators!r}")
        if velocity_limits is None:
            if self.actuators is None or not np.all(model.actuator_ctrllimited[self.actuators]):
                raise ParameterError(
                    "no velocity limits: the arm's joints have no velocity actuators with a "
                    "ctrlrange; pass velocity_limits=[...] [rad/s], one per joint "
                    f"{list(arm.joint_names)}"
                )
            velocity_limits = model.actuator_ctrlrange[self.actuators, 1]
        self.velocity_limits = np.asarray(velocity_limits, dtype=float)
        if (
            self.velocity_limits.shape != (n,)
            or not np.all(np.isfinite(self.velocity_limits))
            or np.any(self.velocity_limits <= 0)
        ):
            raise ParameterError(
                f"velocity limits must be {n} positive numbers [rad/s], got "
                f"{self.velocity_limits.tolist()}"
            )
        self._write_ctrl = False
        check_redundancy(n, config, arm.joint_names)
        n_links, n_obst = len(arm.links), len(self.obstacles)
        self.pair_link = np.repeat(np.arange(n_links), n_obst)
        self.pair_obstacle = np.tile(np.arange(n_obst), n_links)
        P = len(self.pair_link)
        #: The self pairs (link indices, (S, 2)): those the self rows keep apart with
        #: ``config.self_collision``, and whose distances run() logs either way.
        self.self_pairs = self_pairs(
            model, arm.link_names, arm.link_body_ids, config.self_pairs, config.self_exclude
        )
        S = len(self.self_pairs)
        R = P + S  # rows: one per (link, obstacle) pair, then one per self pair
        polys = [None if f.exact else f.polytope for f in self.obstacles]
        q = max((p.n_facets for p in polys if p is not None), default=4)
        m_task = 6 if config.orientation else 3
        self._arrays: dict[str, NDArray[Any]] = {}
        c = self._ctx = core.Ctrl()

        def put(name: str, values, dtype=np.float64) -> NDArray[Any]:
            return core.put(c, name, values, self._arrays, dtype)

        def zeros(name: str, *shape, dtype=np.float64) -> NDArray[Any]:
            return put(name, np.zeros(shape, dtype=dtype), dtype)

        i64, u8 = np.int64, np.uint8
        c.n, c.n_links, c.n_obst, c.n_pairs, c.q, c.m_task = n, n_links, n_obst, P, q, m_task
        c.method = _C[f"METHOD_{('SMOOTH', 'HARD', 'NONE')[METHODS.index(config.method)]}"]
        c.reading = _C[f"READ_{config.reading.upper()}"]
        c.normalise, c.obstacle_velocity = int(config.normalise), int(config.obstacle_velocity)
        c.joint_limits, c.orientation = int(config.joint_limits), int(config.orientation)
        c.surface = int(config.distance == "surface")
        c.d1, c.d2, c.eps_gpnn, c.eps_idnn = config.d1, config.d2, config.eps_gpnn, config.eps_idnn
        c.step_scale, c.dt, c.feedback_gain = 1.0, config.control_period, config.feedback_gain
        c.hard_threshold, c.hard_escape_speed = config.hard_threshold, config.hard_escape_speed
        c.idnn_tol, c.jl_gain, c.jl_margin = (
            config.idnn_tol,
            config.joint_limit_gain,
            config.joint_limit_margin,
        )
        c.blocked_tolerance, c.blocked_time = config.blocked_tolerance, config.blocked_time
        c.prime_tol, c.prime_steps = 1e-10, 200_000
        c.n_self = S if config.self_collision else 0
        c.self_d1, c.self_d2 = config.self_d1, config.self_d2
        put("self_pair", self.self_pairs if S else np.zeros((1, 2)), i64)
        put("qpos_adr", arm.qpos_adr, i64)
        put("dof_adr", arm.dof_adr, i64)
        put("jnt_id", arm.joint_ids, i64)
        slide = model.jnt_type[arm.joint_ids] == int(mujoco.mjtJoint.mjJNT_SLIDE)
        put("jnt_slide", slide, i64)
        ee_body, ee_off, ee_rot = arm.ee_frame()
        c.ee_body = ee_body
        put("ee_off", ee_off)
        put("ee_rot", ee_rot)
        moved = [set(moving_bodies(model, [j])) for j in arm.joint_ids]
        put("ee_mask", [ee_body in bodies for bodies in moved], u8)
        end_body, end_off = arm.end_frames()
        put("end_body", end_body, i64)
        put("end_off", end_off)
        link_mask = [[int(b) in bodies for bodies in moved] for b in arm.link_body_ids]
        put("link_mask", link_mask, u8)
        put("radii", arm.radii)
        put("vel_limits", self.velocity_limits)
        self.q_range = model.jnt_range[arm.joint_ids].copy()
        self.q_limited = model.jnt_limited[arm.joint_ids].astype(bool)
        put("q_range", self.q_range)
        put("q_limited", self.q_limited, u8)
        put("pair_link", self.pair_link, i64)
        put("pair_obst", self.pair_obstacle, i64)
        norms = np.array([np.linalg.norm(f.polytope.A, ord=2) for f in self.obstacles])
        put("a_norms", norms[self.pair_obstacle] if n_obst else [])
        put("actuator", self.actuators if self.actuators is not None else np.zeros(n), i64)
        A_local, e_local = np.zeros((n_obst, q, 3)), np.ones((n_obst, q))
        for j, poly in enumerate(polys):
            if poly is not None:  # many facets: the skeleton first (the C tick prunes)
                order = skeleton_order(poly.A, _C["PRUNE_SKELETON"], _C["PRUNE_ABOVE"])
                A_local[j, : poly.n_facets] = poly.A[order]
                e_local[j, : poly.n_facets] = poly.e[order]
        put("obst_kind", [_C["FRAME_GEOM"] if f.kind == "geom" else 0 for f in frames], i64)
        put("obst_id", [f.id for f in self.obstacles], i64)
        put("A_local", A_local)
        put("e_local", e_local)
        put("n_facets", [0 if p is None else p.n_facets for p in polys], i64)
        # Exact spheres and capsules: no facets, no vertices; their kind and size.
        put("obst_shape", [_C[f"SHAPE_{f.shape.upper()}"] for f in self.obstacles], i64)
        put("obst_size", [f.size for f in self.obstacles] if n_obst else np.zeros((1, 2)))
        verts = [np.zeros((0, 3)) if p is None else p.vertex_array() for p in polys]
        c.nv = max((len(v) for v in verts), default=1) or 1
        V_local = np.zeros((max(n_obst, 1), c.nv, 3))
        for j, v in enumerate(verts):
            V_local[j, : len(v)] = v
        put("V_local", V_local)
        balls = np.zeros((max(n_obst, 1), 4))  # bounding ball per obstacle: centre, radius
        for j, f in enumerate(self.obstacles):
            centre, radius = f.bounding_ball()
            balls[j] = [*centre, radius]
        put("ball_local", balls)
        reach = config.hard_threshold if config.method == "hard-threshold" else config.d2
        c.cull_distance = reach + config.broad_phase_margin if config.broad_phase else np.inf
        put("n_verts", [len(v) for v in verts], i64)
        self._target = zeros("target", 18)
        self._vel_in = zeros("vel_in", max(n_obst, 1), 3)
        for name, shape in (
            ("gw", (P, 4)), ("gnu", (P, q)), ("rho_pair", (R,)), ("gpnn_bound", (P,)),
            ("sigma", (m_task,)), ("last_v", (n,)), ("prev_pos", (n_obst, 3)),
            ("prev_mat", (n_obst, 9)), ("qdot", (n,)), ("O", (P, 3)), ("C", (P, 3)),
            ("dist", (P,)), ("gpnn_res", (P,)), ("L", (R, n)), ("b", (R,)), ("lo", (n,)),
            ("hi", (n,)), ("J", (m_task, n)), ("rdot_cmd", (m_task,)), ("r", (3,)),
            ("R", (9,)), ("qd", (n,)), ("q_now", (n,)), ("seg", (n_links, 6)),
            ("frame_pos", (n_obst, 3)), ("frame_vel", (n_obst, 6)), ("point_vel", (P, 3)),
            ("gseg", (P, 4)), ("ge", (P, q)), ("rn", (q,)), ("A_world", (n_obst, q, 3)),
            ("e_world", (n_obst, q)),
            ("frame_rot", (n_obst, 9)), ("Jc", (3, n)), ("rho", (R,)), ("dr", (R,)),
            ("ds", (m_task,)), ("v", (n,)), ("qp_work", (core.exact_work_size(n, m_task, R),)),
            ("v_star", (n,)), ("y_eq", (m_task,)), ("y_in", (max(R, 1),)), ("y_box", (n,)),
            ("farkas", (2 * (m_task + R + 2 * n),)), ("Jc2", (3, n)),
            ("self_points", (S, 6)), ("self_dist", (S,)),
        ):  # fmt: skip
            zeros(name, *shape)
        zeros("rho_present", R, dtype=u8)
        zeros("culled", P, dtype=u8)
        zeros("off_ticks", n, dtype=i64)
        zeros("row_pair", R, dtype=i64)
        c.target, c.vel_in = core.address(self._target), core.address(self._vel_in)
        unset = [
            f[0]
            for f in core.Ctrl._fields_
            if f[1] is ctypes.c_void_p and not getattr(c, f[0]) and f[0] not in _BOUND
        ]
        if unset:
            raise NeuroavoidError(f"internal: the compiled context has no arrays for {unset}")
        self._ptr = ctypes.addressof(c)
        self._data: mujoco.MjData | None = None
        self._views: list[NDArray[Any]] = []

    # -- per tick -------------------------------------------------------------------------

    @property
    def n_pairs(self) -> int:
        return len(self.pair_link)

    @property
    def context(self) -> Any:
        """The compiled tick's context (``neuroavoid.control.core.Ctrl``)."""
        return self._ctx

    def array(self, name: str) -> NDArray[Any]:
        """An array of the compiled context (state, outputs) by name, e.g. ``"L"``, ``"b"``."""
        return self._arrays[name]

    def farkas(self) -> NDArray[np.float64] | None:
        """The last tick's certificate that (8) had no solution, or None: ``y`` over the rows
        [J (m), L (rows), v <= hi (n), -v <= -lo (n)], ``sum |y| = 1``, ``y >= 0`` on the
        inequalities, ``J^T y_J + L^T y_L + y_hi - y_lo = 0`` and
        ``rdot^T y_J + b^T y_L + hi^T y_hi - lo^T y_lo = -margin < 0``."""
        c = self._ctx
        if not np.isfinite(c.infeasibility_margin):
            return None
        m = 6 if self.config.orientation else 3
        return self._arrays["farkas"][: m + int(c.rows) + 2 * self.arm.n].copy()

    def reset(self) -> None:
        """Forget the networks' state and the obstacle history (the next step cold-starts).
        ``step`` does this itself when it is given another ``MjData`` or ``data.time`` goes
        backwards (``mj_resetData``)."""
        c = self._ctx
        c.started = c.has_last_v = c.has_prev = 0
        for name in ("rho_present", "sigma", "off_ticks", "rho_pair", "last_v"):
            self._arrays[name][:] = 0

    def bind(self, data: mujoco.MjData) -> None:
        """Point the compiled tick at ``data``'s fields (``step`` does this when data changes)."""
        if not isinstance(data, mujoco.MjData):
            raise ParameterError(f"step needs a mujoco.MjData, got {type(data).__name__}")
        if data.model is not self.model:
            raise ParameterError(
                "step was given the MjData of another model; make it with "
                "mujoco.MjData(model) of the model this controller was built for"
            )
        c = self._ctx
        views = [data.qpos, data.qvel, data.xpos, data.xmat, data.xanchor, data.xaxis,
                 data.geom_xpos, data.geom_xmat, data.ctrl]  # fmt: skip
        for name, view in zip(
            ("qpos", "qvel", "xpos", "xmat", "xanchor", "xaxis", "geom_xpos", "geom_xmat"),
            views,
            strict=False,
        ):
            setattr(c, name, core.address(view) if view.size else None)
        write = self._write_ctrl and self.actuators is not None and data.ctrl.size
        c.ctrl = core.address(data.ctrl) if write else None
        if self._data is not None:  # another simulation: the networks' state is not its own
            self.reset()
        self._views, self._data = views, data

    def step(
        self,
        data: mujoco.MjData,
        target_pos: ArrayLike,
        target_vel: ArrayLike | None = None,
        target_rot: ArrayLike | None = None,
        target_angvel: ArrayLike | None = None,
        obstacle_vel: ArrayLike | None = None,
        kinematics: bool = True,
    ) -> StepResult:
        """One control tick at ``data``'s current state.

        Args:
            data: the simulation's ``MjData`` (of this controller's model).
            target_pos, target_vel: desired end-effector position [m] and velocity [m/s].
            target_rot, target_angvel: desired orientation (3x3) and angular velocity [rad/s]
                (used with ``config.orientation``; the angular velocity defaults to 0).
            obstacle_vel: (n_obstacles, 3) linear velocities [m/s]; default: from the change of
                each obstacle's pose since the previous step (linear and angular; this needs
                ``data.time`` to advance between steps, as ``mj_step`` does: in a loop that
                does not advance it, pass the velocities).
            kinematics: run ``mj_kinematics`` first (set False if ``data``'s kinematics are
                current, e.g. right after ``mj_forward``).
        """
        if data is not self._data:
            self.bind(data)
        if kinematics:
            mujoco.mj_kinematics(self.model, data)
        t = self._target
        try:
            t[0:3] = target_pos
            t[3:6] = 0.0 if target_vel is None else target_vel
            if self.config.orientation:
                if target_rot is None:
                    raise ParameterError("orientation tracking needs target_rot (3x3) each step")
                t[6:15] = np.asarray(target_rot, dtype=float).reshape(9)
                t[15:18] = 0.0 if target_angvel is None else target_angvel
            c = self._ctx
            if obstacle_vel is None:
                c.vel_given = 0
            else:
                self._vel_in[: len(self.obstacles)] = obstacle_vel
                c.vel_given = 1
        except ValueError as exc:
            raise ParameterError(
                f"step targets: {exc}; give target_pos and target_vel as 3 numbers, "
                f"target_rot as 3x3, obstacle_vel as ({len(self.obstacles)}, 3)"
            ) from None
        if c.has_prev and data.time < c.prev_time:  # the simulation was reset: a new episode
            self.reset()
        c.time = data.time
        code = core.LIB.na_tick(self._ptr)
        if code:
            raise self.error(code, data.time)
        a = self._arrays
        if c.n_self:
            pairs = self.self_pairs
            radii = self.arm.radii[pairs[:, 0]] + self.arm.radii[pairs[:, 1]]
            self_distance = a["self_dist"][: len(pairs)] - radii
        else:
            self_distance = np.zeros(0)
        return StepResult(
            a["qdot"].copy(), core.STATUSES[c.status], c.idnn_residual, a["dist"].copy(),
            a["O"].copy(), a["C"].copy(), int(c.rows), bool(c.blocked),
            a["gpnn_bound"].copy(), c.idnn_error, c.infeasibility_margin, self_distance,
        )  # fmt: skip

    def apply(self, data: mujoco.MjData, out: StepResult) -> None:
        """Write the command to the velocity actuators."""
        if self.actuators is None:
            raise NeuroavoidError(
                "the arm's joints have no velocity actuators to write; use out.qdot for your "
                "own servo, or add velocity servos with neuroavoid.prepare_arm"
            )
        data.ctrl[self.actuators] = out.qdot

    def error(self, code: int, t: float) -> Exception:
        """The exception for an error code of the compiled tick."""
        if code == _C["ERR_SEGMENT"]:
            name = self.arm.link_names[self._ctx.error_index]
            return GeometryError(
                f"link {name!r} has zero length at t = {t:.4f} s; a link segment needs two "
                "distinct end points"
            )
        if code == _C["ERR_NONFINITE"]:
            return GeometryError(
                f"NaN or infinite values in the controller's inputs at t = {t:.4f} s (link "
                "segments, obstacle half-spaces, the targets or the joint-velocity problem)"
            )
        if code == _C["ERR_NOMEM"]:
            return MemoryError("the compiled tick could not allocate its work arrays")
        return NeuroavoidError(f"the compiled tick stopped with code {code}")
