"""The numpy reference of run(): the same loop driver (``loop.drive``), with a Python control
callback that runs the reference tick (``reference_tick.AvoidanceController``), the ground truth
and the log.

It mirrors ``na_control`` of ``neuroavoid/control/_run.c`` step for step; the tests compare the two
logs (``tests/test_compiled.py``).  For the tests only: the package runs the compiled tick.
"""

from __future__ import annotations

import math
import time

import mujoco
import numpy as np
from reference_tick import AvoidanceController

from neuroavoid.reference.self_rows import SelfPoints, self_rows
from neuroavoid.sim import loop
from neuroavoid.sim.divergence import FATAL_INDEX, new_warning, warning_counts
from neuroavoid.sim.runner import build_simulation, finish
from neuroavoid.sim.scenario import Scenario

__all__ = ["assert_same_log", "assert_self_rows_rebuilt", "reference_run"]


def _angle(Ra, Rb) -> float:
    M = np.asarray(Ra).T @ np.asarray(Rb)
    sin2 = math.hypot(M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1])
    return math.atan2(sin2, float(np.trace(M)) - 1.0)


class _Callback:
    def __init__(self, sim, log, table, frames, vels) -> None:
        self.sim, self.log, self.table, self.frames, self.vels = sim, log, table, frames, vels
        cfg = sim.scenario.controller
        self.ctrl = AvoidanceController(sim.arm, list(sim.controller.obstacles), cfg)
        self.S = int(round(cfg.control_period / sim.model.opt.timestep))
        self.seen = warning_counts(sim.data)
        self.truth = loop._truth_geoms(sim)
        self.stop = self.done = self.step = 0
        self.error_time = 0.0
        self.touching, self.touched = 0, -1
        self.stage_s = {"kinematics": 0.0, "gpnn": 0.0, "rows": 0.0, "idnn": 0.0}

    def __call__(self, m, d) -> None:
        if self.stop:
            return
        sim, log = self.sim, self.log
        model, data, arm = sim.model, sim.data, sim.arm
        j = self.step
        k = j // self.S
        now = np.array(data.warning.number)[FATAL_INDEX]
        if (now > self.seen).any():
            self.error_time = j * model.opt.timestep
            self.stop = 1
            return
        if j % self.S == 0:
            task = self.table[k]
            r_des, rdot_des, R_des, w_des = task[0:3], task[3:6], task[6:15], task[15:18]
            poses = [
                (data.geom_xmat[g].reshape(3, 3).copy(), data.geom_xpos[g].copy())
                for g in sim.obstacle_geoms
            ]
            t0 = time.perf_counter()
            info = self.ctrl.tick(
                data, r_des, rdot_des, poses, self.vels[k], R_des.reshape(3, 3), w_des
            )
            t1 = time.perf_counter()
            for key in self.stage_s:
                self.stage_s[key] += info.timings[key]
            qdot = arm.qdot(data)
            J = arm.ee_jacobian(data)
            p, n_obst = len(arm.links), len(sim.obstacles)
            log["t"][k] = k * sim.scenario.controller.control_period
            log["q"][k] = arm.q(data)
            log["qdot_cmd"][k] = info.v
            log["qdot"][k] = qdot
            log["r_des"][k], log["rdot_des"][k] = r_des, rdot_des
            log["r"][k] = arm.ee_position(data)
            log["rdot"][k] = J @ qdot
            R = data.site_xmat[arm.ee_site_id].reshape(3, 3)
            log["orientation_error"][k] = _angle(R_des.reshape(3, 3), R)
            log["obstacle_pos"][k] = self.frames[k * self.S]
            if self.ctrl.n_pairs:
                oc = info.points.critical_point - info.points.obstacle_point
                dist = np.linalg.norm(oc, axis=1)
                dist[np.isnan(info.points.residual)] = np.nan  # paused by the broad phase
                log["gpnn_distance"][k] = dist.reshape(p, n_obst)
                log["gpnn_residual"][k] = info.points.residual.reshape(p, n_obst)
                log["gpnn_bound"][k] = info.points.bound.reshape(p, n_obst)
            for i, (probe, radius) in enumerate(sim.link_probes):
                for o, og in enumerate(sim.obstacle_geoms):
                    dp = mujoco.mj_geomDistance(model, data, og, probe, 10.0, None)
                    log["segment_distance"][k, i, o] = max(0.0, dp + radius)
                    dist = mujoco.mj_geomDistance
                    log["clearance"][k, i, o] = min(
                        (dp if g == probe else dist(model, data, og, g, 10.0, None)
                         for g in sim.link_collision[i]),
                        default=np.inf,
                    )  # fmt: skip
            for q, (a, b) in enumerate(sim.controller.self_pairs):
                log["self_distance"][k, q] = min(
                    (mujoco.mj_geomDistance(model, data, ga, gb, loop.SELF_TRUTH_CAP, None)
                     for ga in sim.link_collision[a] for gb in sim.link_collision[b]),
                    default=np.inf,
                )  # fmt: skip
            log["objective"][k] = 0.5 * float(info.v @ info.v)
            log["idnn_residual"][k] = info.idnn_residual
            log["idnn_error"][k] = info.idnn_error
            log["infeasibility_margin"][k] = info.infeasibility_margin
            log["status"][k] = ("ok", "lagging", "infeasible", "unsafe").index(info.status)
            log["blocked"][k] = info.blocked.size > 0
            log["active_rows"][k] = len(info.rows.b)
            log["tick_s"][k] = t1 - t0
            log["truth_s"][k] = time.perf_counter() - t1
            self.touching, self.touched = 0, -1
            self.done = k + 1
        hits, first = 0, -1
        t2 = time.perf_counter()
        for g in self.truth["arm_geom"][: self.truth["n_arm_geoms"]]:
            for og in sim.obstacle_geoms:
                if mujoco.mj_geomDistance(model, data, og, int(g), 0.0, None) < 0:
                    first = int(g) if first < 0 else first
                    hits += 1
        if hits > self.touching:
            self.touching, self.touched = hits, first
        log["truth_s"][k] += time.perf_counter() - t2
        log["contact_steps"][k] += hits > 0
        log["contacts"][k], log["contact_geom"][k] = self.touching, self.touched
        for o, mocap in enumerate(sim.mocap_ids):
            if mocap >= 0:
                data.mocap_pos[mocap] = self.frames[j + 1, o]
        self.step = j + 1


def reference_run(scenario: Scenario):
    """run(scenario) with the reference callback: a RunResult with the same log keys."""
    sim = build_simulation(scenario)
    model, data, arm = sim.model, sim.data, sim.arm
    n_ticks, S, table, frames, vels = loop.prepare_inputs(sim)
    log = loop.new_log(
        n_ticks, arm.n, len(arm.links), len(sim.obstacles), 3, False,
        len(sim.controller.self_pairs), int(sim.controller.context.n_self),
    )  # fmt: skip
    cb = _Callback(sim, log, table, frames, vels)
    start = time.perf_counter()
    with loop.control_callback(cb):
        physics_error, interrupted = loop.drive(model, data, n_ticks * S, S, cb)
    if cb.stop == 1:
        physics_error = new_warning(data, cb.seen.copy(), cb.error_time)
    elif physics_error is None and cb.done == n_ticks:
        physics_error = new_warning(
            data, cb.seen.copy(), n_ticks * scenario.controller.control_period
        )
    wall = time.perf_counter() - start
    result = finish(sim, log, cb.done, cb.stage_s, wall, physics_error,
                    interrupted)  # fmt: skip
    result.metrics["loop"] = "reference"
    return result


#: Per-tick timings: the only log entries that differ between the two loops by nature.
TIMINGS = ("tick_s", "physics_s", "truth_s")


#: The ground truth's per-pair distances, exact only within its near range (loop.truth_near).
RANGED = ("segment_distance", "clearance")


def assert_ranged(key: str, full, ranged, near: float, probe_radii, stepped,
                  atol: float = 0.0) -> None:  # fmt: skip
    """``ranged`` (a compiled log's ``segment_distance`` or ``clearance``) keeps the ground
    truth's promise against ``full`` (every pair queried): never above it, equal to it for
    pairs nearer than ``near`` and for the ``stepped`` ones (their network ran: a finite
    ``gpnn_distance``), each link's minimum over obstacles equal, and every other value the
    documented lower bound ``max(near, the link's nearest)`` (the segment distance adds the
    link's probe radius), all within ``atol``."""
    __tracebackhide__ = True
    r = np.zeros(len(probe_radii)) if key == "clearance" else np.asarray(probe_radii, float)
    r = np.broadcast_to(r[None, :, None], full.shape)
    close = dict(rtol=0.0 if atol == 0.0 else 1e-12, atol=atol)
    assert ranged.shape == full.shape, key
    assert (ranged <= full + atol).all(), f"{key}: above the full scan's distance"
    inside = (full - r < near) | stepped
    np.testing.assert_allclose(ranged[inside], full[inside], **close, err_msg=f"{key} in range")
    low = ranged.min(axis=2, keepdims=True, initial=np.inf)
    np.testing.assert_allclose(low, full.min(axis=2, keepdims=True, initial=np.inf), **close,
                               err_msg=f"{key}: a link's nearest")  # fmt: skip
    off = ~np.isclose(ranged, full, **close)
    lower = np.broadcast_to(np.maximum(near + r, low), full.shape)
    np.testing.assert_allclose(ranged[off], lower[off], **close, err_msg=f"{key}: lower bound")


def assert_same_log(python, fused, atol: float = 1e-9) -> None:
    """The reference loop's log equals the compiled loop's, tick by tick: integers exactly,
    floats within ``atol`` (a Jacobian from joint axes instead of mj_jac, sums in another
    order: over a few thousand ticks of closed-loop physics the two stay within 1e-9)."""
    assert python.log.keys() == fused.log.keys()
    near = loop.truth_near(fused.scenario.controller)
    radii = [radius for _, radius in fused.simulation.link_probes]
    stepped = np.isfinite(fused.log["gpnn_distance"])
    for key, a in python.log.items():
        if key in TIMINGS:
            continue
        b = fused.log[key]
        if key in RANGED:  # every pair queried here; the compiled truth keeps its range
            assert_ranged(key, a, b, near, radii, stepped, atol)
            continue
        assert a.shape == b.shape, key
        if a.dtype.kind in "biu":
            assert np.array_equal(a, b), (key, np.flatnonzero(a != b)[:5])
        else:
            np.testing.assert_allclose(b, a, rtol=1e-12, atol=atol, err_msg=key)


def assert_self_rows_rebuilt(result, stride: int, distance: str) -> tuple[int, int]:
    """Rebuild the self rows of every ``stride``-th tick with rows of a ``log="full"`` run from
    the logged joint angles, the logged points of each self pair, J and the commanded task
    velocity (the nominal reading), and assert they are the logged ones (pairs, L, b within
    1e-9).  ``distance``: ``"points"``, the thresholds on ``|a - b|`` less both radii (segment
    pieces); ``"logged"``, on the logged ``self_surface`` (a hull pair's certified bound).
    Returns the ticks and the rows checked."""
    sim, log, cfg = result.simulation, result.log, result.scenario.controller
    arm, pairs, P = sim.arm, sim.controller.self_pairs, sim.controller.n_pairs
    data = mujoco.MjData(sim.model)
    radii = arm.radii[pairs[:, 0]] + arm.radii[pairs[:, 1]]
    ticks = rows_checked = 0
    for k in np.flatnonzero(log["active_rows"] > 0)[::stride]:
        rows = int(log["active_rows"][k])
        data.qpos[arm.qpos_adr] = log["q"][k]
        arm.update(data)
        a, b = log["self_points"][k, :, :3], log["self_points"][k, :, 3:]
        if distance == "points":
            dist = np.linalg.norm(a - b, axis=1)
            pts, offset = SelfPoints(a, b, dist, dist - radii), radii
        else:
            surface = log["self_surface"][k]
            pts, offset = SelfPoints(a, b, surface, surface), np.zeros(len(pairs))
        J, rdot = log["J"][k], log["rdot_cmd"][k]
        ref = J.T @ np.linalg.solve(J @ J.T + 1e-12 * np.eye(len(J)), rdot)
        Ja = arm.point_jacobians(data, pairs[:, 0], a)
        Jb = arm.point_jacobians(data, pairs[:, 1], b)
        built = self_rows(pts, Ja, Jb, offset, cfg.self_d1, cfg.self_d2, cfg.reading, ref)
        ids = log["row_pair"][k, :rows]
        assert list(ids[ids >= P] - P) == list(built.pairs)
        np.testing.assert_allclose(log["L"][k, :rows][ids >= P], built.L, atol=1e-9)
        np.testing.assert_allclose(log["b"][k, :rows][ids >= P], built.b, atol=1e-9)
        ticks, rows_checked = ticks + 1, rows_checked + len(built.pairs)
    return ticks, rows_checked
