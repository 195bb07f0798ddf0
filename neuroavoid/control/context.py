"""The compiled tick's context: the arm, the obstacles and the parameters laid out as the C
structure ``core.Ctrl`` and the arrays it points into (built once per controller).

The arrays are kept by name (the dict :func:`build_context` returns); the pointers to ``MjData``
fields (``_BOUND``) are set per simulation by :meth:`neuroavoid.Controller.bind`.
"""

from __future__ import annotations

import ctypes
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from neuroavoid.arm.adapter import ArmAdapter
from neuroavoid.arm.bodies import moving_bodies
from neuroavoid.control import core
from neuroavoid.control.config import ControllerConfig, accel_limits
from neuroavoid.control.modes import Method, Reading
from neuroavoid.errors import NeuroavoidError
from neuroavoid.geometry.frames import ObstacleFrame
from neuroavoid.geometry.shapes import skeleton_order

__all__ = ["build_context", "BOUND"]

_C = core.CONSTANTS
#: Pointers set per MjData (bind) or per tick, not here.
BOUND = {"qpos", "qvel", "xpos", "xmat", "xanchor", "xaxis", "geom_xpos", "geom_xmat", "ctrl"}


def build_context(
    arm: ArmAdapter,
    obstacles: list[ObstacleFrame],
    config: ControllerConfig,
    velocity_limits: NDArray[np.float64],
    actuators: NDArray[np.intp] | None,
    pair_link: NDArray[np.intp],
    pair_obstacle: NDArray[np.intp],
    self_pairs: NDArray[np.intp],
) -> tuple[Any, dict[str, NDArray[Any]]]:
    """The context of the compiled tick and its arrays by name (every pointer but ``BOUND``
    set: refused otherwise).  Pairs: one per (link, obstacle), ``pair_link[i]``,
    ``pair_obstacle[i]``; rows: one per pair, then one per self pair."""
    model = arm.model
    n, n_links, n_obst = arm.n, len(arm.links), len(obstacles)
    P = len(pair_link)
    # the core's broad phase and run()'s ground truth walk the pairs link by link
    link_major = np.array_equal(pair_link, np.repeat(np.arange(n_links), n_obst)) and (
        np.array_equal(pair_obstacle, np.tile(np.arange(n_obst), n_links))
    )
    if not link_major:
        raise NeuroavoidError("internal: the pairs must be link-major, one per (link, obstacle)")
    S = len(self_pairs)
    R = P + S  # rows: one per (link, obstacle) pair, then one per self pair
    polys = [None if f.exact else f.polytope for f in obstacles]
    q = max((p.n_facets for p in polys if p is not None), default=4)
    m_task = config.m_task
    arrays: dict[str, NDArray[Any]] = {}
    c = core.Ctrl()

    def put(name: str, values, dtype=np.float64) -> NDArray[Any]:
        return core.put(c, name, values, arrays, dtype)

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
    c.self_narrow = int(config.self_narrow)
    c.idnn_predict = int(config.idnn_predict)
    c.idnn_max_steps = int(config.idnn_max_steps)
    put("max_accel", accel_limits(config, arm.joint_names))
    put("self_pair", self_pairs if S else np.zeros((1, 2)), i64)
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
    put("radii", arm.envelope_radii)  # a hull piece's covering capsule
    put("link_point", arm.link_point, u8)
    _put_hulls(c, put, arm)
    put("vel_limits", velocity_limits)
    put("q_range", model.jnt_range[arm.joint_ids])
    put("q_limited", model.jnt_limited[arm.joint_ids].astype(bool), u8)
    put("pair_link", pair_link, i64)
    put("pair_obst", pair_obstacle, i64)
    norms = np.array([np.linalg.norm(f.polytope.A, ord=2) for f in obstacles])
    put("a_norms", norms[pair_obstacle] if n_obst else [])
    put("actuator", actuators if actuators is not None else np.zeros(n), i64)
    A_local, e_local = np.zeros((n_obst, q, 3)), np.ones((n_obst, q))
    for j, poly in enumerate(polys):
        if poly is not None:  # many facets: the skeleton first (the C tick prunes)
            order = skeleton_order(poly.A, _C["PRUNE_SKELETON"], _C["PRUNE_ABOVE"])
            A_local[j, : poly.n_facets] = poly.A[order]
            e_local[j, : poly.n_facets] = poly.e[order]
    put("obst_kind", [_C["FRAME_GEOM"] if f.kind == "geom" else 0 for f in obstacles], i64)
    put("obst_id", [f.id for f in obstacles], i64)
    put("A_local", A_local)
    put("e_local", e_local)
    put("n_facets", [0 if p is None else p.n_facets for p in polys], i64)
    # Exact spheres and capsules: no facets, no vertices; their kind and size.
    put("obst_shape", [_C[f"SHAPE_{f.shape.upper()}"] for f in obstacles], i64)
    put("obst_size", [f.size for f in obstacles] if n_obst else np.zeros((1, 2)))
    verts = [np.zeros((0, 3)) if p is None else p.vertex_array() for p in polys]
    c.nv = max((len(v) for v in verts), default=1) or 1
    V_local = np.zeros((max(n_obst, 1), c.nv, 3))
    for j, v in enumerate(verts):
        V_local[j, : len(v)] = v
    put("V_local", V_local)
    balls = np.zeros((max(n_obst, 1), 4))  # bounding ball per obstacle: centre, radius
    for j, f in enumerate(obstacles):
        centre, radius = f.bounding_ball()
        balls[j] = [*centre, radius]
    put("ball_local", balls)
    soa = np.zeros((4, max(n_obst, 1)))  # the centres by coordinate (each tick) and radii
    soa[3] = balls[:, 3]
    put("ball_soa", soa)
    c.cull_distance = config.broad_phase_reach if config.broad_phase else np.inf
    put("n_verts", [len(v) for v in verts], i64)
    zeros("target", 18)
    zeros("vel_in", max(n_obst, 1), 3)
    for name, shape in (
        ("gw", (P, 4)), ("gnu", (P, q)), ("gx", (P, 3)), ("gmu", (P, c.qb)),
        ("gdir", (P, 3)), ("rm", (c.qb,)),
        ("B_world", (n_links, c.qb, 3)), ("f_world", (n_links, c.qb)),
        ("W_world", (n_links, c.nvb, 3)), ("rho_pair", (R,)), ("rho_prev", (R,)),
        ("gpnn_bound", (P,)), ("sigma_prev", (m_task,)),
        ("sigma", (m_task,)), ("last_v", (n,)), ("prev_pos", (n_obst, 3)),
        ("prev_mat", (n_obst, 9)), ("qdot", (n,)), ("O", (P, 3)), ("C", (P, 3)),
        ("dist", (P,)), ("gpnn_res", (P,)), ("L", (R, n)), ("b", (R,)), ("lo", (n,)),
        ("hi", (n,)), ("J", (m_task, n)), ("rdot_cmd", (m_task,)), ("r", (3,)),
        ("R", (9,)), ("qd", (n,)), ("q_now", (n,)), ("seg", (n_links, 6)),
        ("frame_pos", (n_obst, 3)), ("frame_vel", (n_obst, 6)), ("point_vel", (P, 3)),
        ("ge", (P, q)), ("rn", (max(q, c.qb),)), ("A_world", (n_obst, q, 3)),
        ("e_world", (n_obst, q)), ("link_frame", (n_links, 4)), ("ball_world", (n_obst, 3)),
        ("frame_rot", (n_obst, 9)), ("Jc", (3, n)), ("rho", (R,)), ("dr", (R,)),
        ("ds", (m_task,)), ("v", (n,)), ("qp_work", (core.exact_work_size(n, m_task, R),)),
        ("v_star", (n,)), ("y_eq", (m_task,)), ("y_in", (max(R, 1),)), ("y_box", (n,)),
        ("farkas", (2 * (m_task + R + 2 * n),)), ("Jc2", (3, n)),
        ("self_points", (S, 6)), ("self_dist", (S,)), ("self_offset", (S,)),
        ("self_z", (S, 3)), ("self_x", (S, 3)), ("self_nu", (S, c.qb)), ("self_mu", (S, c.qb)),
        ("self_dir", (S, 3)), ("self_band", (S, 2)),
    ):  # fmt: skip
        zeros(name, *shape)
    zeros("rho_present", R, dtype=u8)
    zeros("rho_prev_present", R, dtype=u8)
    zeros("hull_fresh", n_links, dtype=u8)
    zeros("self_warm", S, dtype=u8)
    zeros("self_hold", S, dtype=u8)
    zeros("culled", P, dtype=u8)
    zeros("live", P, dtype=i64)
    zeros("off_ticks", n, dtype=i64)
    zeros("row_pair", R, dtype=i64)
    c.target, c.vel_in = core.address(arrays["target"]), core.address(arrays["vel_in"])
    unset = [
        f[0]
        for f in core.Ctrl._fields_
        if f[1] is ctypes.c_void_p and not getattr(c, f[0]) and f[0] not in BOUND
    ]
    if unset:
        raise NeuroavoidError(f"internal: the compiled context has no arrays for {unset}")
    return c, arrays


def _put_hulls(c: Any, put, arm: ArmAdapter) -> None:
    """The hull pieces' facets (the skeleton first, as for obstacles: the C tick prunes) and
    vertices in their bodies' frames, padded to ``qb`` facets and ``nvb`` vertices."""
    hulls = arm.hulls
    c.qb = max((h.n_facets for h in hulls if h is not None), default=1)
    verts = [np.zeros((0, 3)) if h is None else h.vertex_array() for h in hulls]
    c.nvb = max((len(v) for v in verts), default=1) or 1
    B, f = np.zeros((len(hulls), c.qb, 3)), np.ones((len(hulls), c.qb))
    W = np.zeros((len(hulls), c.nvb, 3))
    for i, h in enumerate(hulls):
        if h is None:
            continue
        above = _C["HULL_SKELETON"] + _C["HULL_LOCAL"]
        order = skeleton_order(h.A, _C["HULL_SKELETON"], above)
        B[i, : h.n_facets], f[i, : h.n_facets] = h.A[order], h.e[order]
        W[i, : len(verts[i])] = verts[i]
    put("link_hull", arm.link_hull, np.uint8)
    put("link_body", arm.link_body_ids, np.int64)
    put("B_local", B)
    put("f_local", f)
    put("n_lfacets", [0 if h is None else h.n_facets for h in hulls], np.int64)
    put("W_local", W)
    put("W_soa", W.transpose(0, 2, 1))
    put("B_soa", B.transpose(0, 2, 1))
    put("n_lverts", [len(v) for v in verts], np.int64)
