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
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.arm.adapter import ArmAdapter, LinkSpec, find_end_effector
from neuroavoid.arm.bodies import chain_joints, moving_bodies, velocity_actuators
from neuroavoid.arm.chain import derive_links
from neuroavoid.control import core
from neuroavoid.control.config import ControllerConfig, check_redundancy
from neuroavoid.control.modes import Method, Reading, Status
from neuroavoid.control.self_pairs import self_pairs
from neuroavoid.control.step import StepResult
from neuroavoid.errors import GeometryError, NeuroavoidError, ParameterError
from neuroavoid.geometry.frames import ObstacleFrame, geom_frame, resolve_obstacles
from neuroavoid.geometry.shapes import skeleton_order

__all__ = ["Controller", "StepResult", "ObstacleFrame", "ControllerConfig", "geom_frame"]

_C = core.CONSTANTS
_MAX_JOINTS = _C["MAX_JOINTS"]
# Pointers set per MjData (bind) or per tick.
_BOUND = {"qpos", "qvel", "xpos", "xmat", "xanchor", "xaxis", "geom_xpos", "geom_xmat", "ctrl"}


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
        for frame in obstacles:
            frame.check_model(arm.model)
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
            self.actuators = velocity_actuators(model, arm.joint_ids)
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
        m_task = config.m_task
        self._arrays: dict[str, NDArray[Any]] = {}
        c = self._ctx = core.Ctrl()

        def put(name: str, values, dtype=np.float64) -> NDArray[Any]:
            return core.put(c, name, values, self._arrays, dtype)

        def zeros(name: str, *shape, dtype=np.float64) -> NDArray[Any]:
            return put(name, np.zeros(shape, dtype=dtype), dtype)

        i64, u8 = np.int64, np.uint8
        c.n, c.n_links, c.n_obst, c.n_pairs, c.q, c.m_task = n, n_links, n_obst, P, q, m_task
        c.method, c.reading = Method(config.method).code, Reading(config.reading).code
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
        c.cull_distance = config.broad_phase_reach if config.broad_phase else np.inf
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
        m = self.config.m_task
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
            a["qdot"].copy(), Status.of(c.status), c.idnn_residual, a["dist"].copy(),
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
