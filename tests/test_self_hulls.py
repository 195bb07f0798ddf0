"""Self pairs of hull pieces (a Menagerie Panda: every piece the convex hull of a mesh geom):
the certified distance against MuJoCo's own distance of the two geoms, the rows rebuilt from
the full log, and what the covering capsules gave instead."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from neuroavoid.reference.self_rows import SelfPoints, self_points, self_rows
from neuroavoid.sim.build import build_simulation
from neuroavoid.sim.loop import SELF_TRUTH_CAP
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario


def _self_on(name: str, **changes):
    sc = load_scenario(name)
    cfg = dataclasses.replace(sc.controller, self_collision=True)
    return dataclasses.replace(sc, controller=cfg, **changes)


def _geom(model, ref: str) -> int:
    if ref.startswith("#"):
        return int(ref[1:])
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, ref)


@pytest.fixture(scope="module")
def panda():
    sim = build_simulation(_self_on("panda-crossing", obstacles=()))
    assert sim.arm.link_hull.all() and len(sim.controller.self_pairs) > 0
    return sim


def _random_poses(sim, count: int, seed: int):
    rng = np.random.default_rng(seed)
    lo, hi = sim.model.jnt_range[sim.arm.joint_ids].T
    for _ in range(count):
        data = mujoco.MjData(sim.model)
        data.qpos[sim.arm.qpos_adr] = rng.uniform(lo, hi)
        mujoco.mj_forward(sim.model, data)
        yield data


def test_certified_self_distance_is_never_above_mujocos(panda):
    """At 40 random poses: each self pair's distance from the first tick (primed) and after 20
    ticks at the pose is never above MuJoCo's distance of the two mesh geoms (0 when they
    overlap); after 20 ticks the pairs within self_d2 are within 1 mm of it, where the
    covering capsules' surface distance was a median 10 mm or more below it."""
    ctrl, model, arm = panda.controller, panda.model, panda.arm
    pairs, d2 = ctrl.self_pairs, ctrl.config.self_d2
    geoms = [_geom(model, link.geom) for link in arm.links]
    over, near_gap, capsule_gap = [], [], []
    for data in _random_poses(panda, 40, seed=7):
        ctrl.reset()
        truth = np.array([mujoco.mj_geomDistance(model, data, geoms[i], geoms[j], 1.0, None)
                          for i, j in pairs]).clip(min=0.0)  # fmt: skip
        for tick in range(20):
            data.time = tick * ctrl.config.control_period
            result = ctrl.step(data, target_pos=np.zeros(3), target_vel=np.zeros(3))
            over.append(np.max(result.self_distance - truth))
        near = truth < d2
        near_gap.extend(truth[near] - result.self_distance[near])
        caps = self_points(arm.segments(data), arm.envelope_radii, pairs).surface
        capsule_gap.extend(truth[near] - caps[near])
    assert max(over) <= 1e-9
    assert len(near_gap) >= 25
    assert max(near_gap) < 1e-3
    assert np.median(capsule_gap) > 0.01


def test_full_log_rebuilds_the_hull_self_rows():
    """log="full" on panda-crossing with self rows: each self row is rebuilt from the logged
    joint angles, the logged points of its pair, the surface distance its row used
    (``self_surface``: a hull pair's certified bound), J and the commanded task velocity."""
    sc = _self_on("panda-crossing", duration=1.0)
    result = run(sc, log="full")
    sim, log, cfg = result.simulation, result.log, sc.controller
    arm, pairs, P = sim.arm, sim.controller.self_pairs, sim.controller.n_pairs
    data = mujoco.MjData(sim.model)
    checked = 0
    for k in np.flatnonzero(log["active_rows"] > 0)[::40]:
        rows = int(log["active_rows"][k])
        data.qpos[arm.qpos_adr] = log["q"][k]
        arm.update(data)
        a, b = log["self_points"][k, :, :3], log["self_points"][k, :, 3:]
        surface = log["self_surface"][k]
        pts = SelfPoints(a, b, surface, surface)
        J, rdot = log["J"][k], log["rdot_cmd"][k]
        ref = J.T @ np.linalg.solve(J @ J.T + 1e-12 * np.eye(len(J)), rdot)
        Ja = arm.point_jacobians(data, pairs[:, 0], a)
        Jb = arm.point_jacobians(data, pairs[:, 1], b)
        built = self_rows(pts, Ja, Jb, np.zeros(len(pairs)), cfg.self_d1, cfg.self_d2,
                          cfg.reading, ref)  # fmt: skip
        ids = log["row_pair"][k, :rows]
        assert list(ids[ids >= P] - P) == list(built.pairs)
        np.testing.assert_allclose(log["L"][k, :rows][ids >= P], built.L, atol=1e-9)
        np.testing.assert_allclose(log["b"][k, :rows][ids >= P], built.b, atol=1e-9)
        checked += len(built.pairs)
    assert checked >= 5
    # the surface distances the rows used are certified: never above the geoms' own (logged
    # up to SELF_TRUTH_CAP), and the pair held in the band is within 1 mm of it
    truth = log["self_distance"]
    seen = truth < SELF_TRUTH_CAP
    assert np.all(log["self_surface"][seen] <= np.maximum(truth[seen], 0.0) + 1e-9)
    banded = truth < cfg.self_d2
    assert banded.sum() >= 500
    assert np.max(truth[banded] - log["self_surface"][banded]) < 1e-3
