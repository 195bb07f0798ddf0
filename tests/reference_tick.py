"""The numpy reference of a control tick, for the tests only: arm adapter + GPNN + escape rows
+ IDNN composed of the per-concept numpy references (``neuroavoid.reference.gpnn``, ``constraints``,
``velocity``).  The package runs the compiled tick (``neuroavoid/control/_core.c``); the tests
compare
the two.

One :meth:`AvoidanceController.tick` per control period: kinematics, critical points (GPNN,
tracking mode), escape rows (smooth (5)-(8), hard threshold of reference [3], or none), joint
velocities (IDNN, tracking mode), and the command written to the velocity actuators.
"""

from __future__ import annotations

import time
from typing import NamedTuple

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.arm.adapter import ArmAdapter
from neuroavoid.control.config import ControllerConfig, accel_limits
from neuroavoid.control.controller import ObstacleFrame
from neuroavoid.control.self_pairs import self_pairs
from neuroavoid.errors import NeuroavoidError, ParameterError
from neuroavoid.geometry.polytope import Polytope, pad_polytopes, pad_vertices
from neuroavoid.reference.constraints import EscapeRows, escape_rows, hard_threshold_rows
from neuroavoid.reference.critical_points import CriticalPoints
from neuroavoid.reference.exact import ExactGPNN
from neuroavoid.reference.gpnn import GPNN
from neuroavoid.reference.self_rows import SelfPoints, self_points, self_rows
from neuroavoid.reference.velocity import JointVelocitySolver

__all__ = ["TickInfo", "AvoidanceController"]


class TickInfo(NamedTuple):
    """What one tick computed (for logs)."""

    v: NDArray[np.float64]  # (n,) command [rad/s]
    points: CriticalPoints  # GPNN output per pair
    rows: EscapeRows
    status: str  # ok / lagging / infeasible
    idnn_residual: float
    rdot_cmd: NDArray[np.float64]  # (3,) task velocity given to the IDNN [m/s]
    timings: dict[str, float]  # seconds per stage
    blocked: NDArray[np.intp]  # arm joints that have not followed the command (see config)
    idnn_error: float  # |v_network - v*|_inf [rad/s]
    infeasibility_margin: float
    self_points: SelfPoints | None = None  # closest points of the self pairs (self_collision)


class AvoidanceController:
    """Velocity controller for one arm and a set of convex obstacles.

    Args:
        arm: the arm adapter.
        obstacles: the obstacles as polytopes in their own body frames.
        config: controller parameters.
        velocity_limits: (n,) joint speed limits [rad/s]; default: the ``ctrlrange`` of the
            velocity actuators on the arm's joints.

    Pairs are (link, obstacle), link-major: pair ``i * n_obstacles + j``.
    """

    def __init__(
        self,
        arm: ArmAdapter,
        obstacles: list[Polytope | ObstacleFrame],
        config: ControllerConfig | None = None,
        velocity_limits: ArrayLike | None = None,
    ) -> None:
        self.arm = arm
        self.config = config or ControllerConfig()
        # Polytopes, or obstacle frames (their exact spheres and capsules: ExactGPNN).
        self.frames = [
            f if isinstance(f, ObstacleFrame) else ObstacleFrame("", "body", -1, f)
            for f in obstacles
        ]
        self.obstacles = [f.polytope for f in self.frames]
        model = arm.model
        self.actuators = _velocity_actuators(model, arm)
        if velocity_limits is None:
            velocity_limits = model.actuator_ctrlrange[self.actuators, 1]
        self.velocity_limits = np.asarray(velocity_limits, dtype=float)
        if self.velocity_limits.shape != (arm.n,) or np.any(self.velocity_limits <= 0):
            raise ParameterError(
                f"velocity limits must be {arm.n} positive numbers, got {self.velocity_limits}"
            )
        self.q_range = model.jnt_range[arm.joint_ids].copy()
        self.q_limited = model.jnt_limited[arm.joint_ids].astype(bool)
        n_links, n_obst = len(arm.links), len(self.obstacles)
        self.pair_link = np.repeat(np.arange(n_links), n_obst)
        self.pair_obstacle = np.tile(np.arange(n_obst), n_links)
        exact = np.array([f.exact for f in self.frames], dtype=bool)
        self.n_facets = max((f.polytope.n_facets for f in self.frames if not f.exact), default=4)
        self.gpnn: _PairNetworks | None = None
        if n_obst:
            self.gpnn = _PairNetworks(
                exact[self.pair_obstacle] if n_obst else np.zeros(0, bool),
                self.n_facets,
                self.config.eps_gpnn,
            )
        # ||A||_2 is invariant under rigid motion: computed once per obstacle.
        norms = np.array([np.linalg.norm(p.A, ord=2) for p in self.obstacles])
        self.a_norms = norms[self.pair_obstacle] if n_obst else np.zeros(0)
        self.solver = JointVelocitySolver(
            eps=self.config.eps_idnn,
            tol=self.config.idnn_tol,
            predict=self.config.idnn_predict,
            max_steps=self.config.idnn_max_steps,
        )
        cfg = self.config
        pairs = self_pairs(
            model, arm.link_names, arm.link_body_ids, cfg.self_pairs, cfg.self_exclude,
            arm.joint_ids, arm.link_geom_ids,
        )  # fmt: skip
        # Self pairs with rows (self_collision); their row ids follow the obstacle pairs'.
        self.self_pairs = pairs if cfg.self_collision else np.zeros((0, 2), dtype=np.intp)
        self._last_v: NDArray[np.float64] | None = None
        self._off_ticks = np.zeros(arm.n, dtype=int)
        # self_narrow: the pairs inside self_d2 at the first tick, and their outer thresholds
        self._narrowed: NDArray[np.bool_] | None = None
        self._band_d2 = np.zeros(0)

    @property
    def n_pairs(self) -> int:
        return len(self.pair_link)

    def reset(self) -> None:
        if self.gpnn is not None:
            self.gpnn.reset()
        self.solver.reset()
        self._last_v = None
        self._narrowed = None
        self._off_ticks[:] = 0

    def _blocked(self, data: mujoco.MjData) -> NDArray[np.intp]:
        """Joints whose measured velocity has not followed the last command for
        ``blocked_time`` (see :class:`ControllerConfig`)."""
        if self._last_v is None:
            return np.zeros(0, dtype=np.intp)
        cfg = self.config
        off = np.abs(self.arm.qdot(data) - self._last_v) > (
            cfg.blocked_tolerance + 0.2 * np.abs(self._last_v)
        )
        self._off_ticks = np.where(off, self._off_ticks + 1, 0)
        return np.flatnonzero(self._off_ticks * cfg.control_period >= cfg.blocked_time - 1e-12)

    def velocity_box(self, q: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        """Joint velocity box ``[l, h]`` with the joint limits folded in (when enabled)."""
        lo, hi = -self.velocity_limits.copy(), self.velocity_limits.copy()
        if self.config.joint_limits:
            k, a = self.config.joint_limit_gain, self.config.joint_limit_margin
            qmin, qmax = self.q_range[:, 0], self.q_range[:, 1]
            lim = self.q_limited
            hi[lim] = np.minimum(hi[lim], k * (a * qmax[lim] - q[lim]))
            lo[lim] = np.maximum(lo[lim], k * (a * qmin[lim] - q[lim]))
            # Outside a*range (possible at start): allow motion back inside only.
            bad = lo > hi
            hi[bad] = np.maximum(hi[bad], 0.0)
            lo[bad] = np.minimum(lo[bad], 0.0)
            lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
        return lo, hi

    def _set_gpnn_problem(self, segments, obstacle_poses) -> None:
        """This tick's problems (1); the first time, run the network to its equilibrium."""
        if len(obstacle_poses) != len(self.obstacles):
            raise ParameterError(
                f"got {len(obstacle_poses)} obstacle poses for {len(self.obstacles)} obstacles"
            )
        nets = self.gpnn
        first = not nets.started
        seg = segments[self.pair_link]
        if nets.poly is not None:
            idx = np.flatnonzero(~nets.exact)
            pairs = zip(self.obstacles, obstacle_poses, strict=True)
            world = [p.transformed(R, pos) for p, (R, pos) in pairs]
            A, e = pad_polytopes([world[self.pair_obstacle[i]] for i in idx], self.n_facets)
            V = pad_vertices([world[self.pair_obstacle[i]] for i in idx])
            nets.poly.set_problem(A, e, seg[idx], self.a_norms[idx], V)
        if nets.ball is not None:
            idx = np.flatnonzero(nets.exact)
            obs = self.pair_obstacle[idx]
            poses = [obstacle_poses[j] for j in obs]
            centres = np.array([np.asarray(pos, float) for _, pos in poses])
            axes = np.array([np.asarray(R, float).reshape(3, 3)[:, 2] for R, _ in poses])
            size = np.array([self.frames[j].size for j in obs])
            capsule = np.array([self.frames[j].shape == "capsule" for j in obs])
            h = np.where(capsule, size[:, 1], 0.0)
            nets.ball.set_problem(centres, axes, h, size[:, 0], seg[idx])
        if first:
            # The network starts at its equilibrium for the initial scene.
            nets.converge(tol=1e-10, max_steps=200_000)

    def _broad_phase(self, segments, obstacle_poses, started: bool):
        """Pairs certainly beyond their threshold plus the margin (from each obstacle's
        bounding ball), and that ball bound per pair."""
        cfg = self.config
        P = len(self.pair_link)
        ball = np.zeros(P)
        if not (started and cfg.broad_phase):
            return np.zeros(P, dtype=bool), ball
        for i, (link, ob) in enumerate(zip(self.pair_link, self.pair_obstacle, strict=True)):
            centre, radius = self.frames[ob].bounding_ball()
            R, pos = obstacle_poses[ob]
            x = np.asarray(R) @ centre + pos
            a, b = segments[link]
            dd = (b - a) @ (b - a)  # 0 for a sphere link
            t = np.clip((x - a) @ (b - a) / dd, 0.0, 1.0) if dd > 0.0 else 0.0
            ball[i] = max(0.0, np.linalg.norm(x - a - t * (b - a)) - radius)
        reach = cfg.hard_threshold if cfg.method == "hard-threshold" else cfg.d2
        surface = self.arm.radii[self.pair_link] * (cfg.distance == "surface")
        return ball - surface > reach + cfg.broad_phase_margin, ball

    def prime(self, data: mujoco.MjData, obstacle_poses) -> None:
        """Put the GPNN at its equilibrium for the current state, as the first tick does
        (used by the fused loop, which then keeps the networks' state itself)."""
        if self.gpnn is not None:
            self.arm.update(data)
            self._set_gpnn_problem(self.arm.segments(data), obstacle_poses)

    def tick(
        self,
        data: mujoco.MjData,
        r_des: ArrayLike,
        rdot_des: ArrayLike,
        obstacle_poses: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
        obstacle_velocities: ArrayLike | None = None,
        R_des: ArrayLike | None = None,
        omega_des: ArrayLike | None = None,
    ) -> TickInfo:
        """One control period: compute the command and write it to ``data.ctrl``.

        Args:
            data: MuJoCo data at the current state.
            r_des, rdot_des: desired end-effector position [m] and velocity [m/s], (3,).
            obstacle_poses: per obstacle (R (3, 3), p (3,)) of its body frame in the world.
            obstacle_velocities: per obstacle linear velocity (n_obst, 3) [m/s] (None: at rest).
            R_des, omega_des: desired end-effector orientation (3, 3) and angular velocity (3,)
                [rad/s], used with ``config.orientation`` (required then).
        """
        cfg = self.config
        dt = cfg.control_period
        clock = time.perf_counter
        t0 = clock()
        arm = self.arm
        arm.update(data)
        q = arm.q(data)
        r = arm.ee_position(data)
        J = arm.ee_jacobian(data, rotation=cfg.orientation)
        segments = arm.segments(data)
        blocked = self._blocked(data)
        t1 = clock()
        if self.gpnn is not None:
            started = self.gpnn.started
            self._set_gpnn_problem(segments, obstacle_poses)
            culled, ball = self._broad_phase(segments, obstacle_poses, started)
            points = self.gpnn.advance(dt, active=~culled)
            if culled.any():  # paused pairs: the ball bound, no residual
                dist, bound = points.distance.copy(), points.bound.copy()
                residual = points.residual.copy()
                dist[culled] = bound[culled] = ball[culled]
                residual[culled] = np.nan
                points = points._replace(distance=dist, bound=bound, residual=residual)
        else:
            z = np.zeros((0, 3))
            points = CriticalPoints(z, z, np.zeros(0), np.zeros(0), np.zeros(0))
        t2 = clock()
        rdot_cmd = np.asarray(rdot_des, float) + cfg.feedback_gain * (np.asarray(r_des, float) - r)
        if cfg.orientation:
            if R_des is None or omega_des is None:
                raise ParameterError("orientation tracking needs R_des and omega_des every tick")
            R = data.site_xmat[arm.ee_site_id].reshape(3, 3)
            e_o = _rotation_vector(np.asarray(R_des, float).reshape(3, 3) @ R.T)
            w_cmd = np.asarray(omega_des, float) + cfg.feedback_gain * e_o
            rdot_cmd = np.concatenate([rdot_cmd, w_cmd])
        spoints = self_points(segments, arm.radii, self.self_pairs)
        rows = self._rows(data, J, rdot_cmd, points, obstacle_velocities)
        rows = self._self_rows(data, J, rdot_cmd, spoints, rows)
        lo, hi = self.velocity_box(q)
        a_max = accel_limits(cfg, arm.joint_names)  # per joint, inf: that joint unlimited
        if np.isfinite(a_max).any():  # within a dt of the last (first: measured) command
            v0 = self._last_v if self._last_v is not None else arm.qdot(data)
            lo, hi = accel_window(v0, a_max * cfg.control_period, lo, hi)
        t3 = clock()
        result = self.solver.step(J, rdot_cmd, rows.L, rows.b, lo, hi, dt, pairs=rows.pairs)
        data.ctrl[self.actuators] = result.v
        self._last_v = result.v.copy()
        t4 = clock()
        timings = {"kinematics": t1 - t0, "gpnn": t2 - t1, "rows": t3 - t2, "idnn": t4 - t3}
        return TickInfo(
            result.v, points, rows, result.status, result.residual, rdot_cmd, timings, blocked,
            result.error, result.margin, spoints,
        )  # fmt: skip

    def _self_rows(self, data, J, rdot_cmd, spoints: SelfPoints, rows: EscapeRows) -> EscapeRows:
        """The obstacle rows followed by the self rows (ids ``n_pairs + k``)."""
        cfg = self.config
        if cfg.method == "none" or not len(self.self_pairs):
            return rows
        pairs = self.self_pairs
        radii = self.arm.radii[pairs[:, 0]] + self.arm.radii[pairs[:, 1]]
        gap = spoints.distance - radii
        if self._narrowed is None:  # the first tick: a pair inside self_d2 is narrowed
            self._narrowed = (gap < cfg.self_d2) & cfg.self_narrow
            self._band_d2 = np.zeros(len(gap))
        cap = max(cfg.self_d1, cfg.self_d2 / 3.0)  # the band: the largest distance, capped
        self._band_d2 = np.where(self._narrowed, np.minimum(np.maximum(self._band_d2, gap), cap),
                                 self._band_d2)  # fmt: skip
        self._narrowed &= gap < cfg.self_d2
        d2 = np.where(self._narrowed, self._band_d2, cfg.self_d2)
        d1 = np.where(self._narrowed, d2 * (cfg.self_d1 / cfg.self_d2), cfg.self_d1)
        near = np.flatnonzero(np.maximum(gap, 0.0) < d2)
        if not near.size:
            return rows
        Ja = self.arm.point_jacobians(data, pairs[near, 0], spoints.a[near])
        Jb = self.arm.point_jacobians(data, pairs[near, 1], spoints.b[near])
        ref = None
        if cfg.reading == "measured":
            ref = self.arm.qdot(data)
        elif cfg.reading == "nominal":
            ref = _min_norm(J, rdot_cmd)
        L, b, ids = [rows.L], [rows.b], [rows.pairs]
        for i, k in enumerate(near):  # each pair with its own band
            one = SelfPoints(*(x[[k]] for x in spoints))
            srow = self_rows(one, Ja[[i]], Jb[[i]], radii[[k]], d1[k], d2[k], cfg.reading, ref,
                             cfg.normalise)  # fmt: skip
            L.append(srow.L)
            b.append(srow.b)
            ids.append(self.n_pairs + np.full(len(srow.pairs), k, dtype=np.intp))
        return EscapeRows(np.vstack(L), np.concatenate(b), np.concatenate(ids), rows.contact)

    def _rows(self, data, J, rdot_cmd, points: CriticalPoints, obstacle_velocities) -> EscapeRows:
        cfg = self.config
        n = self.arm.n
        if cfg.method == "none" or self.n_pairs == 0:
            empty = np.zeros(0, dtype=np.intp)
            return EscapeRows(np.zeros((0, n)), np.zeros(0), empty, empty)
        # Jacobians only for pairs that can produce a row.
        # Per-pair radius that turns segment distances into surface distances (0: the paper).
        radius = self.arm.radii[self.pair_link] * (cfg.distance == "surface")
        gap = points.distance - radius
        near = np.flatnonzero(gap < (cfg.d2 if cfg.method == "smooth" else cfg.hard_threshold))
        Jc = self.arm.point_jacobians(data, self.pair_link[near], points.critical_point[near])
        O, C = points.obstacle_point[near], points.critical_point[near]
        if cfg.method == "hard-threshold":
            threshold = cfg.hard_threshold + radius[near]
            rows = hard_threshold_rows(
                O, C, Jc, threshold, cfg.hard_escape_speed, cfg.normalise, points.distance[near]
            )
        else:
            if cfg.reading == "measured":
                ref = self.arm.qdot(data)
            elif cfg.reading == "nominal":
                ref = _min_norm(J, rdot_cmd)
            else:
                ref = None
            v_obst = None
            if cfg.obstacle_velocity and obstacle_velocities is not None:
                v_obst = np.asarray(obstacle_velocities, float)[self.pair_obstacle[near]]
            rows = escape_rows(
                O,
                C,
                Jc,
                cfg.d1,
                cfg.d2,
                cfg.reading,
                ref,
                cfg.normalise,
                v_obst,
                True,
                radius[near],
                points.distance[near],
            )
        return EscapeRows(rows.L, rows.b, near[rows.pairs], near[rows.contact])


def _velocity_actuators(model: mujoco.MjModel, arm: ArmAdapter) -> NDArray[np.intp]:
    """The velocity actuator driving each arm joint, in joint order."""
    out = []
    for name, jid in zip(arm.joint_names, arm.joint_ids, strict=True):
        found = [
            a
            for a in range(model.nu)
            if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
            and model.actuator_trnid[a, 0] == jid
        ]
        if not found:
            raise NeuroavoidError(
                f"joint {name!r} has no actuator; the controller writes joint velocities to "
                "velocity actuators (add <velocity joint=...> to the model)"
            )
        out.append(found[0])
    return np.array(out, dtype=np.intp)


def _rotation_vector(R: NDArray[np.float64]) -> NDArray[np.float64]:
    """Axis times angle of a rotation matrix (world frame), (3,) [rad]."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R.ravel())
    vec = np.zeros(3)
    mujoco.mju_quat2Vel(vec, quat, 1.0)
    return vec


def _min_norm(J: NDArray[np.float64], rdot: NDArray[np.float64]) -> NDArray[np.float64]:
    """``J^+ rdot`` through the m x m normal equations (cheaper than an SVD), damped by 1e-12."""
    return J.T @ np.linalg.solve(J @ J.T + 1e-12 * np.eye(len(J)), rdot)


class _PairNetworks:
    """The GPNN of the polytope pairs and the exact-shape network of the sphere and capsule
    pairs, presented as one batch over all pairs (pair order kept)."""

    def __init__(self, exact: NDArray[np.bool_], n_facets: int, eps: float) -> None:
        self.exact = exact
        n_exact = int(exact.sum())
        n_poly = len(exact) - n_exact
        self.poly = GPNN(n_poly, n_facets, eps=eps) if n_poly else None
        self.ball = ExactGPNN(n_exact, eps=eps) if n_exact else None

    @property
    def started(self) -> bool:
        return all(n.started for n in (self.poly, self.ball) if n is not None)

    def reset(self) -> None:
        for n in (self.poly, self.ball):
            if n is not None:
                n.reset()

    def converge(self, tol: float, max_steps: int) -> None:
        for n in (self.poly, self.ball):
            if n is not None:
                n.converge(tol=tol, max_steps=max_steps)

    def advance(self, dt: float, active: NDArray[np.bool_]) -> CriticalPoints:
        P = len(self.exact)
        O, C = np.zeros((P, 3)), np.zeros((P, 3))
        dist, res, bound = np.zeros(P), np.zeros(P), np.zeros(P)
        for net, mask in ((self.poly, ~self.exact), (self.ball, self.exact)):
            if net is None:
                continue
            out = net.advance(dt, active=active[mask])
            O[mask], C[mask], dist[mask] = out.obstacle_point, out.critical_point, out.distance
            res[mask], bound[mask] = out.residual, out.bound
        return CriticalPoints(O, C, dist, res, bound)


def accel_window(v0, a_dt, lo, hi):
    """The box ``[lo, hi]`` within ``a_dt`` of ``v0``; where they do not meet, the end of the
    window nearer to the box."""
    low, high = v0 - a_dt, v0 + a_dt
    new_lo, new_hi = np.maximum(lo, low), np.minimum(hi, high)
    below, above = hi < low, lo > high
    new_lo[below] = new_hi[below] = low[below]
    new_lo[above] = new_hi[above] = high[above]
    return new_lo, new_hi
