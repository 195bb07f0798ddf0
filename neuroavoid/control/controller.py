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

from neuroavoid.arm.adapter import ArmAdapter, LinkSpec, find_end_effector, lookup_id
from neuroavoid.arm.bodies import chain_joints, refuse_ball_joints, velocity_actuators
from neuroavoid.arm.chain import DEFAULT_LINKS, derive_links
from neuroavoid.control import core
from neuroavoid.control.checks import (
    actuator_ids,
    check_obstacle_list,
    refuse_arm_obstacles,
    warn_threshold_inside_links,
    write_targets,
)
from neuroavoid.control.config import ControllerConfig, check_redundancy
from neuroavoid.control.context import build_context
from neuroavoid.control.modes import Status
from neuroavoid.control.self_pairs import self_pairs
from neuroavoid.control.step import StepResult
from neuroavoid.errors import (
    GeometryError,
    NeuroavoidError,
    ParameterError,
    UnknownNameError,
    refuse_foreign,
)
from neuroavoid.geometry.frames import ObstacleFrame, geom_frame, resolve_obstacles

__all__ = ["Controller", "StepResult", "ObstacleFrame", "ControllerConfig", "geom_frame"]

_C = core.CONSTANTS
_MAX_JOINTS = _C["MAX_JOINTS"]

_JOINT = mujoco.mjtObj.mjOBJ_JOINT
_NO_SELF = np.zeros(0)  # step's self_distance without self pairs (empty: nothing to write)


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
            within ``max_error`` [m]; a mesh's or a vertex obstacle's hull of more than 1024
            triangles becomes an outer polytope of at most 512 support planes where that is
            certified within ``max_error`` (every vertex inside; the certified error in
            ``ObstacleFrame.approximation_error``), else stays exact.
        config: controller parameters (all checked when the config is built).
        joints: the arm's hinge/slide joints (default: the chain from the root to ``ee``).
        links: ``"geoms"`` (the default: one piece per collision geom of the moving bodies,
            the geom itself; :mod:`neuroavoid.arm.pieces`), ``"capsules"`` (one capsule per
            body that contains its collision geoms) or the link specs.
        velocity_limits: (n,) [rad/s] (default: the ``ctrlrange`` of the velocity actuators).
        exclude_geoms: collision geoms (names, or ``"#N"``) left out of the derived pieces.
        actuators: the velocity actuators written by :meth:`apply`, one per joint; default:
            found on the joints (velocity servos: ``<velocity joint=.../>``).  Without any,
            ``step`` still computes ``qdot`` for the user's own servo (or add velocity servos
            with :func:`neuroavoid.prepare_arm`).
    """

    @refuse_foreign("neuroavoid.Controller")
    def __init__(
        self,
        model: mujoco.MjModel,
        ee: str,
        obstacles: Sequence[Any] = (),
        config: ControllerConfig | None = None,
        *,
        joints: Sequence[str] | None = None,
        links: Sequence[LinkSpec] | str | None = None,
        velocity_limits: ArrayLike | None = None,
        actuators: Sequence[int | str] | None = None,
        max_error: float = 0.003,
        exclude_geoms: Sequence[str] = (),
        exact_shapes: bool = True,
    ) -> None:
        if not isinstance(model, mujoco.MjModel):
            raise ParameterError(f"model must be a compiled mujoco.MjModel, got {type(model)}")
        check_obstacle_list(obstacles)
        if exact_shapes is not True and exact_shapes is not False:
            raise ParameterError(f"exact_shapes must be True or False, got {exact_shapes!r}")
        ee_body = find_end_effector(model, ee)[1]
        refuse_ball_joints(model, ee_body, ee)
        if joints is None:
            ids = chain_joints(model, ee_body)
            if not ids:
                raise NeuroavoidError(
                    f"no hinge or slide joints between the root and the end effector {ee!r}"
                )
            joints = [model.joint(j).name for j in ids]
        if links is None or isinstance(links, str):
            data = mujoco.MjData(model)
            mujoco.mj_kinematics(model, data)
            ids = [lookup_id(model, _JOINT, "joint", model.njnt, j) for j in joints]
            links = derive_links(model, data, ids, exclude_geoms, pieces=links or DEFAULT_LINKS)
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
            self.actuators = actuator_ids(model, actuators)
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
        refuse_arm_obstacles(model, arm, self.obstacles)
        check_redundancy(n, config, arm.joint_names)
        warn_threshold_inside_links(arm, config)
        n_links, n_obst = len(arm.links), len(self.obstacles)
        self.pair_link = np.repeat(np.arange(n_links), n_obst)
        self.pair_obstacle = np.tile(np.arange(n_obst), n_links)
        #: The self pairs (link indices, (S, 2)): those the self rows keep apart with
        #: ``config.self_collision``, and whose distances run() logs either way.
        self.self_pairs = self_pairs(
            model, arm.link_names, arm.link_body_ids, config.self_pairs, config.self_exclude,
            arm.joint_ids, arm.link_geom_ids,
        )  # fmt: skip
        self._pair_radius = arm.radii[self.pair_link]  # a capsule piece's radius, 0 for hulls
        self.q_range = model.jnt_range[arm.joint_ids].copy()
        self.q_limited = model.jnt_limited[arm.joint_ids].astype(bool)
        self._ctx, self._arrays = build_context(
            arm, self.obstacles, config, self.velocity_limits, self.actuators,
            self.pair_link, self.pair_obstacle, self.self_pairs,
        )  # fmt: skip
        self._target, self._vel_in = self._arrays["target"], self._arrays["vel_in"]
        a, p, S = self._arrays, len(self.pair_link), int(self._ctx.n_self)  # checked self pairs
        # step's outputs, as views of the core's arrays (the core's hold at least one pair)
        self._out = (
            a["qdot"], a["dist"][:p], a["O"][:p].reshape(p, 3), a["C"][:p].reshape(p, 3),
            a["gpnn_bound"][:p], a["self_dist"][:S], a["self_offset"][:S],
        )  # fmt: skip
        self._ptr = ctypes.addressof(self._ctx)
        self._period = config.control_period  # the core's period (its dt)
        self._data: mujoco.MjData | None = None
        self._views: list[NDArray[Any]] = []

    # -- per tick -------------------------------------------------------------------------

    @property
    def n_pairs(self) -> int:
        """The (link, obstacle) pairs: entry ``i`` of ``StepResult.distance``, ``link_point``,
        ... belongs to link ``pair_link[i]`` and obstacle ``pair_obstacle[i]`` (see ``pairs``)."""
        return len(self.pair_link)

    @property
    def pairs(self) -> list[tuple[str, str]]:
        """``(link name, obstacle name)`` of each pair, in the order of the per-pair outputs."""
        return [
            (self.arm.link_names[int(i)], self.obstacles[int(j)].name)
            for i, j in zip(self.pair_link, self.pair_obstacle, strict=True)
        ]

    def self_narrowed(self, at_start: bool = False) -> list[tuple[str, str]]:
        """The self pairs whose band is narrowed (``config.self_narrow``): inside
        ``self_d2`` at the first tick and not yet back outside it (``at_start``: those
        narrowed at the first tick, whether or not they have been outside ``self_d2``
        since); their bands are ``array("self_band")``.  Empty without ``self_collision``."""
        bit = 2 if at_start else 1
        hold = self._arrays["self_hold"][: int(self._ctx.n_self)]
        names = self.arm.link_names
        return [(names[int(i)], names[int(j)])
                for (i, j), h in zip(self.self_pairs, hold, strict=False) if h & bit]  # fmt: skip

    @property
    def context(self) -> Any:
        """The compiled tick's context (``neuroavoid.control.core.Ctrl``)."""
        return self._ctx

    @refuse_foreign("neuroavoid.Controller.array")
    def array(self, name: str) -> NDArray[Any]:
        """An array of the compiled context (state, outputs) by name, e.g. ``"L"``, ``"b"``
        (work arrays such as ``"point_vel"`` hold only what the tick needed)."""
        if name not in self._arrays:
            raise UnknownNameError("context array", str(name), self._arrays)
        return self._arrays[name]

    def __reduce__(self):
        raise NeuroavoidError(
            "a Controller holds its compiled state and pointers into one MjData, so it cannot be "
            "pickled or copied; build a new one from the model where it is needed "
            "(neuroavoid.Controller(model, ee, obstacles, config))"
        )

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
        c.started = c.has_last_v = c.has_prev = c.solved_ticks = 0
        state = ("rho_present", "sigma", "off_ticks", "rho_pair", "last_v", "self_warm",
                 "self_hold", "rho_prev", "rho_prev_present", "sigma_prev")  # fmt: skip
        for name in state:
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
        if data is not self._data or data is None:
            self.bind(data)
        if kinematics is True:
            mujoco.mj_kinematics(self.model, data)
        elif kinematics is not False:
            raise ParameterError(f"kinematics must be True or False, got {kinematics!r}")
        c, now = self._ctx, data.time
        c.vel_given = write_targets(
            self._target, self._vel_in, len(self.obstacles), self.config.orientation, now,
            target_pos, target_vel, target_rot, target_angvel, obstacle_vel,
        )  # fmt: skip
        if c.has_prev:
            prev = c.prev_time
            if now < prev:  # the simulation was reset: a new episode
                self.reset()
            elif now > prev:
                self._check_period(now - prev)
        c.time = now
        code = core.LIB.na_tick(self._ptr)
        if code:
            raise self.error(code, now)
        qdot, dist, o_pts, c_pts, bound, self_dist, self_offset = self._out
        self_distance = self_dist - self_offset if self_dist.size else _NO_SELF
        return StepResult(
            qdot.copy(), Status.of(c.status), c.idnn_residual, dist.copy(), o_pts.copy(),
            c_pts.copy(), int(c.rows), bool(c.blocked), bound.copy(), c.idnn_error,
            c.infeasibility_margin, self_distance, c.fallback_kkt, self._pair_radius,
        )  # fmt: skip

    def _check_period(self, elapsed: float) -> None:
        """Refuse a loop whose ``data.time`` advances between steps by other than the control
        period: the networks integrate one period per step and the command is held until the
        next one, so a 2 ms loop on a 1 ms period halves the networks' time and holds each
        command twice as long as planned."""
        period = self._period
        if abs(elapsed - period) > 1e-9 + 1e-6 * period:
            raise ParameterError(
                f"step was called {elapsed:.6g} s of data.time after the previous one, but "
                f"config.control_period is {period:g} s (model.opt.timestep is "
                f"{self.model.opt.timestep:g} s); call step once every control period "
                f"(mj_step {max(1, round(period / self.model.opt.timestep))} time(s) between "
                f"calls) or set ControllerConfig(control_period={elapsed:.6g})"
            )

    @refuse_foreign("neuroavoid.Controller.apply")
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
