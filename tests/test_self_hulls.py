"""Self pairs of hull pieces (a Menagerie Panda: every piece the convex hull of a mesh geom):
the certified distance against MuJoCo's own distance of the two geoms, the rows rebuilt from
the full log, and what the covering capsules gave instead."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from reference_loop import assert_self_rows_rebuilt

from neuroavoid.errors import ParameterError
from neuroavoid.reference.self_rows import self_points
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
    sc = _self_on("panda-crossing", obstacles=())
    cfg = dataclasses.replace(sc.controller, self_narrow=False)  # accuracy: every pair's band
    sim = build_simulation(dataclasses.replace(sc, controller=cfg))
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
        truth = np.array([mujoco.mj_geomDistance(model, data, geoms[i], geoms[j], 10.0, None)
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
    (``self_surface``: a hull pair's certified bound), J and the commanded task velocity
    (``self_narrow`` off: the pair inside self_d2 from the start has the full band)."""
    sc = _self_on("panda-crossing", duration=1.0)
    sc = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, self_narrow=False))
    result = run(sc, log="full")
    log, cfg = result.log, sc.controller
    _, rows = assert_self_rows_rebuilt(result, 40, "logged")
    assert rows >= 5
    # the surface distances the rows used are certified: never above the geoms' own (logged
    # up to SELF_TRUTH_CAP), and the pair held in the band is within 1 mm of it
    truth = log["self_distance"]
    seen = truth < SELF_TRUTH_CAP
    assert np.all(log["self_surface"][seen] <= np.maximum(truth[seen], 0.0) + 1e-9)
    banded = truth < cfg.self_d2
    assert banded.sum() >= 500
    assert np.max(truth[banded] - log["self_surface"][banded]) < 1e-3


def _row_pairs(ctrl) -> set[int]:
    rows = int(ctrl.context.rows)
    return {int(i) - ctrl.n_pairs for i in ctrl.array("row_pair")[:rows] if i >= ctrl.n_pairs}


def _joint4_pair(**changes):
    """The Panda without obstacles (controller ``changes``), the index of its link2_1-link7_1
    self pair and ``hold(q4, count)``: count ticks at joint 4 = q4 [rad], returning MuJoCo's
    distance of the pair's meshes [m]."""
    sc = load_scenario("panda-crossing")
    cfg = dataclasses.replace(sc.controller, **changes)
    sim = build_simulation(dataclasses.replace(sc, obstacles=(), controller=cfg))
    ctrl, data, arm = sim.controller, sim.data, sim.arm
    names = arm.link_names
    k = [(names[i], names[j]) for i, j in ctrl.self_pairs].index(("link2_1", "link7_1"))
    geoms = [_geom(sim.model, arm.links[i].geom) for i in ctrl.self_pairs[k]]
    ticks = iter(range(1000))

    def hold(q4: float, count: int) -> float:
        data.qpos[arm.qpos_adr[3]] = q4
        mujoco.mj_forward(sim.model, data)
        for _ in range(count):
            data.time = next(ticks) * cfg.control_period
            ctrl.step(data, target_pos=arm.ee_position(data), target_vel=np.zeros(3))
        return mujoco.mj_geomDistance(sim.model, data, *geoms, 1.0, None)

    return ctrl, k, hold


@pytest.mark.parametrize("narrow", [True, False])
def test_a_pair_inside_self_d2_at_the_start_has_its_band_narrowed(narrow):
    """The Panda's link2_1-link7_1 pair against joint 4 (MuJoCo's mesh distance: 138 mm at
    -3.0 rad, 168 mm at -2.9, about 260 mm at -2.6), with self_d1 = 150 mm and self_d2 = 200 mm.
    Started at -2.9 rad its band is narrowed to (112.5, 150) mm (no row there); closing in
    (-3.0 rad) gives it a row; once outside self_d2 (-2.6 rad) the band is the full one again,
    and back at -2.9 rad it has its row.  With self_narrow = False it has its row at once."""
    ctrl, k, hold = _joint4_pair(self_d1=0.15, self_d2=0.2, self_narrow=narrow)
    cfg = ctrl.config
    s0 = hold(-2.9, 1)
    assert s0 < cfg.self_d2
    assert (k in _row_pairs(ctrl)) == (not narrow)
    assert (("link2_1", "link7_1") in ctrl.self_narrowed(at_start=True)) == narrow
    band = ctrl.array("self_band")[k]
    if narrow:  # narrowed: (min(s0, self_d1) self_d1 / self_d2, min(s0, self_d1))
        assert s0 > cfg.self_d1 and band[1] == cfg.self_d1
        assert band[0] == pytest.approx(cfg.self_d1**2 / cfg.self_d2, rel=1e-12)
    else:
        assert tuple(band) == (cfg.self_d1, cfg.self_d2)
    assert hold(-3.0, 30) < s0 - 0.02
    assert k in _row_pairs(ctrl)  # closing in: its row, narrowed or not
    assert hold(-2.6, 30) > cfg.self_d2
    assert ("link2_1", "link7_1") not in ctrl.self_narrowed()
    assert tuple(ctrl.array("self_band")[k]) == (0.15, 0.2)
    assert hold(-2.9, 30) < cfg.self_d2
    assert k in _row_pairs(ctrl)


def test_narrowed_pairs_are_named_and_the_task_is_kept():
    """panda-crossing with self rows: the pair inside self_d2 at the start (link5_3-link7_1,
    22 mm) is narrowed and named in the metrics; the crossing is then tracked within 1 mm
    (without self rows: 0.1 mm; with them, 1 infeasible tick where the wrist's row meets an
    obstacle row), no self contact.  With the full band from the start (20-60 mm), that pair's
    row holds the wrist and (8) loses its solution on hundreds of ticks."""
    narrowed = run(_self_on("panda-crossing", duration=4.0)).metrics
    assert narrowed["self_narrowed"] == [["link5_3", "link7_1"]]
    assert narrowed["infeasible_ticks"] <= 5 and narrowed["self_contact_steps"] == 0
    assert narrowed["max_position_error_m"] < 1e-3
    sc = _self_on("panda-crossing", duration=4.0)
    full = dataclasses.replace(sc.controller, self_narrow=False, self_d1=0.02, self_d2=0.06)
    held = run(dataclasses.replace(sc, controller=full)).metrics
    assert held["self_narrowed"] == [] and held["infeasible_ticks"] > 100


def test_links_no_arm_joint_moves_apart_are_not_paired():
    """The robotblockset Panda's fingers are siblings on the hand, moved by no joint of the arm:
    the default pairs leave their 36 piece pairs out (162 pairs with them: each finger pair
    ran its hull network every tick, 509 us against 84 without), and naming one is refused."""
    sc = load_scenario("rbs-panda-crossing")
    sim = build_simulation(sc)
    names = sim.arm.link_names
    pairs = [(names[i], names[j]) for i, j in sim.controller.self_pairs]
    fingers = [p for p in pairs if all("finger" in n for n in p)]
    assert fingers == [] and len(pairs) == 126
    assert any("finger" in a or "finger" in b for a, b in pairs)  # against the arm: kept
    cfg = dataclasses.replace(sc.controller, self_pairs=(("left_finger_1", "right_finger_1"),))
    with pytest.raises(ParameterError, match="no joint of the arm moves links 'left_finger_1'"):
        build_simulation(dataclasses.replace(sc, controller=cfg))


def test_a_narrowed_band_follows_the_largest_distance_since_the_start():
    """A first tick's bound comes from the priming alone and can be far below the distance
    (at 600 random Panda poses, seeds 0, 1 and 3: 3 pairs read 0 against 47-72 mm): a narrowed
    band widens with the pair's distance, up to max(self_d1, self_d2 / 3).  The pair of the
    test above, started at joint 4 = -3.0 rad (138 mm), is narrowed to 138 mm; at -2.9 rad
    (168 mm, still inside self_d2 = 200 mm) its band is 150 mm, and a pose between (-2.98 rad,
    144 mm) gives it a row."""
    ctrl, k, hold = _joint4_pair(self_d1=0.15, self_d2=0.2)
    cfg = ctrl.config
    s0 = hold(-3.0, 30)
    band = ctrl.array("self_band")[k]
    assert ("link2_1", "link7_1") in ctrl.self_narrowed() and s0 < 0.15
    assert s0 - 1e-3 < band[1] <= s0 + 1e-9
    assert 0.15 < hold(-2.9, 30) < cfg.self_d2
    assert ("link2_1", "link7_1") in ctrl.self_narrowed()
    assert ctrl.array("self_band")[k][1] == pytest.approx(0.15)
    between = hold(-2.98, 30)
    assert s0 < between < 0.15 and k in _row_pairs(ctrl)
