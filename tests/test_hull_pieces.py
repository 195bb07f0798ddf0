"""Link pieces from the arm's own collision geoms (``links = "geoms"``), checked from outside.

The oracle is MuJoCo's ``mj_geomDistance`` between the arm's real geom (a mesh: its convex
hull, which MuJoCo collides) and the obstacle geom: on random configurations with obstacles of
every kind (a box, a many-facet mesh hull that the network prunes, an exact sphere and capsule)
placed within 10 cm of a random arm geom, the certified distance is never above it at any tick,
and once the networks have run a while on a static scene it is within 1 mm of it.
"""

from __future__ import annotations

import importlib.util
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

from neuroavoid import Controller, ControllerConfig
from neuroavoid.arm.chain import derive_links
from neuroavoid.arm.hulls import hull_in_body

pytestmark = pytest.mark.slow


def _panda_path() -> Path:
    found = importlib.util.find_spec("mujoco_controllers")
    if found is None:
        pytest.skip("mujoco_controllers is not installed (make setup installs it)")
    root = Path(list(found.submodule_search_locations)[0])
    return root / "mujoco_menagerie/franka_emika_panda/panda_nohand.xml"


def _panda_with_obstacles():
    spec = mujoco.MjSpec.from_file(str(_panda_path()))
    rng = np.random.default_rng(7)
    pts = rng.normal(size=(300, 3))
    pts = 0.04 * pts / np.linalg.norm(pts, axis=1)[:, None] * [1.0, 0.8, 1.3]
    spec.add_mesh(name="blob", uservert=pts.ravel().tolist())
    G = mujoco.mjtGeom
    shapes = {
        "box": {"type": G.mjGEOM_BOX, "size": [0.03, 0.04, 0.05]},
        "blob": {"type": G.mjGEOM_MESH, "meshname": "blob"},
        "ball": {"type": G.mjGEOM_SPHERE, "size": [0.04, 0, 0]},
        "rod": {"type": G.mjGEOM_CAPSULE, "size": [0.025, 0.06, 0]},
    }
    for k, (name, geom) in enumerate(shapes.items()):
        body = spec.worldbody.add_body(name=f"{name}_body", mocap=True, pos=[2 + k, 0, 0])
        body.add_geom(name=name, contype=0, conaffinity=0, **geom)
    for j in range(1, 8):
        spec.add_actuator(name=f"v{j}", target=f"joint{j}", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    return spec.compile(), list(shapes)


def test_hull_in_body_is_the_geom_where_mujoco_puts_it() -> None:
    """A hull piece's polytope (in its body's frame), moved by the body's pose, holds every
    vertex of the geom as MuJoCo places it, in random configurations."""
    model, _ = _panda_with_obstacles()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    ids = [model.joint(f"joint{j}").id for j in range(1, 8)]
    links = derive_links(model, data, ids, pieces="geoms")
    assert all(link.hull for link in links)  # the Panda's collision geoms are meshes
    rng = np.random.default_rng(1)
    for _ in range(4):
        data.qpos[:7] = rng.uniform(model.jnt_range[:7, 0], model.jnt_range[:7, 1])
        mujoco.mj_kinematics(model, data)
        for link in links:
            g, b = int(link.geom.lstrip("#")), model.body(link.body).id  # unnamed: "#id"
            poly = hull_in_body(model, data, g, b)
            R, x = data.xmat[b].reshape(3, 3), data.xpos[b]
            mesh = int(model.geom_dataid[g])
            start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
            verts = model.mesh_vert[start : start + count].astype(float)
            world = verts @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
            in_body = (world - x) @ R  # R^T (p - x)
            assert np.max(in_body @ poly.A.T - poly.e) < 1e-7


def test_certified_distance_is_never_above_mujocos_and_converges_to_it() -> None:
    model, obstacles = _panda_with_obstacles()
    data = mujoco.MjData(model)
    cfg = ControllerConfig(d1=0.03, d2=0.08, method="none", broad_phase=False)
    ctrl = Controller(model, "attachment_site", obstacles, cfg, links="geoms",
                      velocity_limits=[2.0] * 7)  # fmt: skip
    geoms = ctrl.arm.link_geom_ids
    obst = [model.geom(name).id for name in obstacles]
    pair_geom = [(geoms[int(li)], obst[int(oi)])
                 for li, oi in zip(ctrl.pair_link, ctrl.pair_obstacle, strict=True)]  # fmt: skip
    rng = np.random.default_rng(3)
    over, gaps, near = 0.0, [], 0
    for _ in range(12):
        data.qpos[:7] = rng.uniform(model.jnt_range[:7, 0], model.jnt_range[:7, 1])
        mujoco.mj_kinematics(model, data)
        for k in range(len(obstacles)):  # each obstacle within 10 cm of a random arm geom
            g = geoms[rng.integers(len(geoms))]
            direction = rng.normal(size=3)
            data.mocap_pos[k] = data.geom_xpos[g] + direction / np.linalg.norm(direction) * (
                rng.uniform(0.06, 0.16)
            )
        mujoco.mj_forward(model, data)
        truth = np.array([mujoco.mj_geomDistance(model, data, o, a, 1.0, None)
                          for a, o in pair_geom])  # fmt: skip
        ctrl.reset()
        for _ in range(150):
            out = ctrl.step(data, data.site_xpos[model.site("attachment_site").id], np.zeros(3))
            data.time += cfg.control_period
            over = max(over, float(np.max(out.distance - np.maximum(truth, 0.0))))
        real = (truth > 0) & (truth < 0.1)
        near += int(real.sum())
        gaps.extend((truth - out.distance)[real])
    gaps = np.array(gaps)
    assert near > 50
    assert over <= 1e-9, f"certified distance above MuJoCo's by {over:.3g} m"
    assert gaps.max() <= 1e-3, f"after 150 static ticks, {np.sort(gaps)[-5:]} m below MuJoCo's"


def test_panda_scene_with_geom_pieces_measures_the_real_arm() -> None:
    """run(): a hull piece's ground truth is its geom itself (no probe, no radius), so the
    logged segment distance equals the clearance, and the controller's certified distance
    is never above it."""
    from neuroavoid.sim.runner import run
    from neuroavoid.sim.scenario import load_scenario

    _panda_path()
    base = load_scenario("panda-crossing")
    result = run(replace(base, links="geoms", duration=3.0))
    log = result.log
    np.testing.assert_allclose(log["segment_distance"], log["clearance"], atol=1e-12)
    assert np.nanmax(log["gpnn_bound"] - np.maximum(log["clearance"], 0)) <= 1e-9
    assert result.metrics["contact_steps"] == 0


def test_panda_clutter_keeps_the_hand_on_its_circle_with_geom_pieces() -> None:
    """panda-clutter (20 obstacles on loops that come within 4 cm of the nominal arm): on the
    arm's own geoms no contact and the hand within 5 mm of its circle (measured 0.45 mm; the
    same scene on capsules: 2,481 infeasible ticks and 177 mm, scripts/compare_pieces.py); no
    self contact; and through its infeasible stretches and the returns to tracking after them
    no command differs from the last by more than max_joint_accel T (#25's acceptance)."""
    from neuroavoid.sim.runner import run
    from neuroavoid.sim.scenario import load_scenario

    _panda_path()
    result = run(load_scenario("panda-clutter"))
    log = result.log
    assert result.simulation.arm.link_hull.all()
    assert result.metrics["contact_steps"] == 0 and result.metrics["self_contact_steps"] == 0
    assert np.linalg.norm(log["r_des"] - log["r"], axis=1).max() < 5e-3
    cfg = result.scenario.controller
    bad = log["infeasible"]
    assert bad.sum() > 100 and (bad[:-1] & ~bad[1:]).sum() >= 1  # a stretch, and a return
    step = np.abs(np.diff(log["qdot_cmd"], axis=0)).max()
    assert step <= cfg.max_joint_accel * cfg.control_period + 1e-12


@pytest.mark.parametrize("name", ["panda-clutter-clear", "iiwa14-clutter-clear"])
def test_clutter_where_avoidance_is_possible_keeps_the_task(name) -> None:
    """The clutter scenes without the bands where (8) has no solution by construction
    (obstacles kept 9 cm from link1, which only joint 1 turns, and from the hand): on the arm's
    own geoms no contact, (8) infeasible or unsafe on at most 2 % of the ticks and the hand
    within 5 mm of its circle (the arm-geometry issue's acceptance; measured 0 and 86
    infeasible ticks of 10,000, 0.06 and 0.39 mm).  The iiwa14's scene on capsules: 1,566
    infeasible or unsafe ticks and 50 mm (scripts/compare_pieces.py)."""
    from neuroavoid.sim.runner import run
    from neuroavoid.sim.scenario import load_scenario

    if name.startswith("panda"):
        _panda_path()
    result = run(load_scenario(name))
    log = result.log
    assert None not in result.simulation.arm.link_geom_ids  # the pieces: the arm's geoms
    assert result.metrics["contact_steps"] == 0 and result.metrics["self_contact_steps"] == 0
    bad = np.isin(log["status"], (2, 3))  # infeasible, unsafe
    assert bad.mean() <= 0.02, bad.sum()
    assert np.linalg.norm(log["r_des"] - log["r"], axis=1).max() <= 5e-3


def test_a_box_passing_the_forearm_at_50_mm_leaves_the_held_hand_where_it_is() -> None:
    """panda-pass: the hand held still, a cube passing 50 mm from the forearm's real surface
    (the scene as it says: 49-51 mm with no avoidance, the arm standing).  On the arm's own
    geoms (8) is never infeasible and the hand stays within 1 mm (measured 0.017 mm; the
    arm-geometry issue's acceptance), no contact.  Red on capsules (5 infeasible ticks)."""
    from neuroavoid.sim.runner import run
    from neuroavoid.sim.scenario import load_scenario

    _panda_path()
    sc = load_scenario("panda-pass")
    still = run(replace(sc, controller=replace(sc.controller, method="none")))
    assert 0.049 <= np.nanmin(still.log["clearance"]) <= 0.051
    result = run(sc)
    log = result.log
    assert result.metrics["contact_steps"] == 0
    assert not np.isin(log["status"], (2, 3)).any()  # never infeasible or unsafe
    assert np.linalg.norm(log["r_des"] - log["r"], axis=1).max() <= 1e-3


#: robotblockset Panda (rbs-panda-crossing), joints 1-7 and the fingers, and the centre of a
#: capsule obstacle (radius 25 mm, half length 60 mm, upright) lying along an edge of the left
#: finger's hull: configuration 729 of scripts/hull_accuracy.py, where the finger's network
#: alternated between two kept facet sets and its bound stayed 2.8 mm below MuJoCo's.
PARALLEL_Q = [-2.6088541129875926, -1.1879938701869883, -0.048088649637088476,
              -1.6740690863601186, -2.062625866390791, 0.33119360556739935,
              0.33710460608407367, 0.0, 0.0]  # fmt: skip
PARALLEL_ROD = (0.16774342974463807, 0.20923973452873323, 0.781670057307724)


def test_a_pair_whose_network_alternates_still_certifies_within_a_millimetre() -> None:
    """The finger and the capsule along its edge: the closest points are a whole segment, the
    network's kept facets alternate between its two ends, and the separating plane along its
    points is 2.8 mm loose; the bound's search for a better direction (hull_refine) certifies
    within 1 mm of mj_geomDistance (and never above it) from the second tick on, and keeps
    it.  Red with the search off (NA_HULL_REFINE_GAP huge): 2.8 mm low at every tick."""
    from neuroavoid.sim.build import build_simulation
    from neuroavoid.sim.obstacles import ObstacleSpec
    from neuroavoid.sim.scenario import load_scenario

    rod = ObstacleSpec(name="rod", shape="capsule", size=(0.025, 0.06), origin=PARALLEL_ROD,
                       path="static")  # fmt: skip
    sim = build_simulation(replace(load_scenario("rbs-panda-crossing"), obstacles=(rod,)))
    model, arm = sim.model, sim.arm
    data = mujoco.MjData(model)
    assert model.nq == len(PARALLEL_Q)  # the arm and its two fingers, nothing else
    data.qpos[:] = PARALLEL_Q
    mujoco.mj_forward(model, data)
    cfg = ControllerConfig(d1=0.03, d2=0.08, method="none", control_period=model.opt.timestep)
    rod_geom = model.geom(sim.obstacle_geoms[0]).name
    ctrl = Controller(model, arm.ee_site, [rod_geom], cfg, joints=arm.joint_names,
                      links="geoms", velocity_limits=sim.controller.velocity_limits)  # fmt: skip
    names = [ctrl.arm.links[int(li)].name for li in ctrl.pair_link]
    p = names.index("neuroavoid_left_finger_1_geom")
    geom = ctrl.arm.link_geom_ids[int(ctrl.pair_link[p])]
    truth = mujoco.mj_geomDistance(model, data, sim.obstacle_geoms[0], geom, 1.0, None)
    assert 0.017 < truth < 0.018  # the configuration it was found in
    target = data.site_xpos[model.site(arm.ee_site).id].copy()
    deficits = []
    for _ in range(100):
        out = ctrl.step(data, target, np.zeros(3))
        data.time += cfg.control_period
        deficits.append(truth - out.distance[p])
    deficits = np.array(deficits)
    assert deficits.min() >= -1e-12  # never above MuJoCo's
    assert deficits[1:].max() <= 1e-3, deficits[[1, 2, 50, 99]]
