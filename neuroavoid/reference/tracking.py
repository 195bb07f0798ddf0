"""The GPNN's tracking error over the paper's obstacle motion, against MuJoCo's distance query."""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np
from numpy.typing import NDArray

from neuroavoid.arm.pa10 import pa10_arm
from neuroavoid.geometry.polytope import pad_polytopes
from neuroavoid.reference.gpnn import GPNN
from neuroavoid.sim.paths import paper_obstacle_offset
from neuroavoid.sim.scenes import PAPER_TETRAHEDRON, pa10_scene_with_obstacle

__all__ = ["TrackingRun", "gpnn_tracking_run"]


class TrackingRun(NamedTuple):
    time: NDArray[np.float64]  # (T,) [s]
    link_names: tuple[str, ...]
    gpnn_distance: NDArray[np.float64]  # (T, p) [m]
    true_distance: NDArray[np.float64]  # (T, p) [m], segment distance from mj_geomDistance
    residual: NDArray[np.float64]  # (T, p) [m]


def segment_distance(model, data, geom_a: int, geom_b: int, radius: float) -> float:
    """Ground-truth segment distance: ``mj_geomDistance`` to the capsule plus its radius."""
    d = mujoco.mj_geomDistance(model, data, geom_a, geom_b, 10.0, None)
    return max(0.0, d + radius)


def gpnn_tracking_run(duration: float = 10.0, eps: float = 1e-4, dt: float = 1e-3) -> TrackingRun:
    """Run the GPNN in tracking mode while the paper's tetrahedron passes the PA10 at theta(0).

    The frame origin of the obstacle path is the shoulder (see ``docs/``); the arm is static.
    """
    shoulder = np.array([0.0, 0.0, 0.317])
    model, local = pa10_scene_with_obstacle(PAPER_TETRAHEDRON, pos=shoulder)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    arm = pa10_arm(model)
    obstacle = model.body("obstacle").mocapid[0]
    geom = model.geom("obstacle_geom").id
    link_geoms = [model.geom(name).id for name in arm.link_names]
    p = len(arm.links)
    net = GPNN(p, local.n_facets, eps=eps)
    n = int(round(duration / dt)) + 1
    times = np.arange(n, dtype=float) * dt
    g_dist, t_dist, res = np.empty((n, p)), np.empty((n, p)), np.empty((n, p))
    for i, t in enumerate(times):
        data.mocap_pos[obstacle] = shoulder + paper_obstacle_offset(t)
        mujoco.mj_kinematics(model, data)
        arm.update(data)
        world = local.transformed(np.eye(3), data.mocap_pos[obstacle])
        A, e = pad_polytopes([world] * p)
        net.set_problem(A, e, arm.segments(data))
        out = net.advance(dt) if i else net.converge(tol=1e-12)[0]
        g_dist[i], res[i] = out.distance, out.residual
        for k, lg in enumerate(link_geoms):
            t_dist[i, k] = segment_distance(model, data, geom, lg, arm.radii[k])
    return TrackingRun(times, arm.link_names, g_dist, t_dist, res)
