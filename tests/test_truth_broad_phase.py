"""run()'s ground truth with its broad phase against the full scan.

Every logged value is the full scan's, bit for bit, except the (link, obstacle) distances
beyond the truth's near range (``loop.truth_near``): there a pair that is not its link's
nearest obstacle, and whose network the broad phase paused, is not queried and logs
``max(range, the link's nearest distance)``, a lower bound.  So each pair's value is never
above the full scan's, equal to it within the range and where its network ran, and each
link's minimum over obstacles (what the metrics, figures and assertions read) is exact at
every tick.

The ground truth (``neuroavoid/control/_run.c``) skips a distance query when the two geoms'
bounding spheres are farther apart than the query's cap, because MuJoCo would return the cap;
the full scan (``truth="full"``) makes every query.  Both are run here on scenes that exercise
every query the truth makes: the contact scan at every physics step (a Panda of mesh geoms hit
by an obstacle nobody avoids, plus boxes near and far from its links), the swept check of a
fast obstacle (2 m/s, 2 mm per physics step), the per-tick clearance of each link over its
collision geoms, and the self distances (UR5e folding into itself).
"""

from __future__ import annotations

import ctypes
import dataclasses

import mujoco
import numpy as np
import pytest
from reference_loop import RANGED, TIMINGS, assert_ranged

from neuroavoid.arm.bodies import arm_collision_geoms
from neuroavoid.control import core, kernels
from neuroavoid.errors import ParameterError
from neuroavoid.sim import loop, runner
from neuroavoid.sim.build import build_simulation
from neuroavoid.sim.obstacles import ObstacleSpec
from neuroavoid.sim.scenario import load_scenario


def _panda_clutter():
    """panda-crossing without avoidance (the tetrahedron hits the arm), eight static boxes
    15-45 cm from the arm's collision geoms (seeded) and one box crossing at 2 m/s."""
    sc = load_scenario("panda-crossing").with_method("none")
    sim = build_simulation(sc)
    mujoco.mj_forward(sim.model, sim.data)
    geoms = [g for g in arm_collision_geoms(sim.model, sim.arm.joint_ids)
             if g not in sim.obstacle_geoms]  # fmt: skip
    centres = sim.data.geom_xpos[geoms]
    rng = np.random.default_rng(3)
    boxes = []
    while len(boxes) < 8:
        p = centres.mean(axis=0) + rng.uniform(-0.6, 0.6, 3)
        if p[2] > 0.05 and 0.15 <= np.linalg.norm(centres - p, axis=1).min() <= 0.45:
            boxes.append(ObstacleSpec(name=f"box{len(boxes)}", shape="box", size=(0.03,) * 3,
                                      origin=tuple(p), path="static"))  # fmt: skip
    fast = ObstacleSpec(name="fast", shape="sphere", size=(0.04,), path="line",
                        origin=tuple(centres.mean(axis=0) + [-1.2, 0.05, 0.1]),
                        velocity=(2.0, 0.0, 0.0))  # fmt: skip
    return dataclasses.replace(sc, obstacles=(*sc.obstacles, *boxes, fast), duration=4.5)


def _ur5e_self():
    return load_scenario("ur5e-self").with_method("none")


def _shapes(name: str):
    """A crossing scenario without avoidance and one obstacle of every shape, turned: six
    crossing the arm at 0.4-0.8 m/s from all sides, aimed at its collision geoms spread along
    it, and the same six again, each starting just outside a geom of one of the arm's geom
    types in turn (the UR5e's capsules and cylinder, rbs-panda's boxes and meshes) and
    passing through its centre at 0.2 s, while the arm has hardly moved.  So the box bounds
    of every obstacle shape meet the arm's geom types in contacts, near misses and far
    pairs."""
    sc = load_scenario(name).with_method("none")
    sim = build_simulation(sc)
    mujoco.mj_forward(sim.model, sim.data)
    geoms = [g for g in arm_collision_geoms(sim.model, sim.arm.joint_ids)
             if g not in sim.obstacle_geoms]  # fmt: skip
    by_type = list({int(sim.model.geom_type[g]): g for g in geoms}.values())  # one per type
    rng = np.random.default_rng(5)
    shapes = {"sphere": (0.04,), "capsule": (0.03, 0.06), "cylinder": (0.035, 0.05),
              "ellipsoid": (0.06, 0.03, 0.04), "box": (0.05, 0.02, 0.03)}  # fmt: skip
    obstacles = []
    for i, (shape, size) in enumerate([*shapes.items(), ("hull", ())] * 2):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        extra = {"size": size} if size else {"vertices": ((0, 0, 0), (0.08, 0, 0),
                                                          (0, 0.07, 0), (0, 0, 0.06))}  # fmt: skip
        if i < 6:
            target = sim.data.geom_xpos[geoms[i * len(geoms) // 6]]
            direction = rng.normal(size=3)
            direction /= np.linalg.norm(direction)
            speed = rng.uniform(0.4, 0.8)
            motion = {"path": "line", "origin": tuple(target - 1.2 * speed * direction),
                      "velocity": tuple(speed * direction)}  # fmt: skip
        else:
            g, centres = by_type[i % len(by_type)], sim.data.geom_xpos[geoms]
            reach = sim.model.geom_rbound[geoms] + 0.11  # each obstacle lies within 0.1 m
            directions = rng.normal(size=(200, 3))
            directions /= np.linalg.norm(directions, axis=1)[:, None]
            for far in np.arange(0.11, 1.0, 0.05):  # the nearest start clear of the arm
                starts = sim.data.geom_xpos[g] - (sim.model.geom_rbound[g] + far) * directions
                gaps = np.linalg.norm(centres[None] - starts[:, None], axis=2) - reach
                if (gaps.min(axis=1) > 0).any():
                    break
            origin = starts[np.argmax(gaps.min(axis=1))]
            motion = {"path": "line", "origin": tuple(origin),
                      "velocity": tuple((sim.data.geom_xpos[g] - origin) / 0.2)}  # fmt: skip
        obstacles.append(ObstacleSpec(name=f"o{i}", shape=shape, quat=tuple(quat),
                                      **motion, **extra))  # fmt: skip
    return dataclasses.replace(sc, obstacles=(*sc.obstacles, *obstacles), duration=2.5)


def _run(scenario, truth):
    sim = build_simulation(scenario)
    inputs = loop.prepare_inputs(sim)
    arm = sim.arm
    log = loop.new_log(inputs.n_ticks, arm.n, len(arm.links), len(sim.obstacles),
                       scenario.controller.m_task, False, *runner._self_sizes(sim))  # fmt: skip
    done, _, error, interrupted = loop.run_loop(sim, log, inputs, truth=truth)
    assert done == inputs.n_ticks and error is None and not interrupted
    return log


@pytest.mark.slow
@pytest.mark.parametrize("make", [_panda_clutter, _ur5e_self,
                                  lambda: _shapes("ur5e-crossing"),
                                  lambda: _shapes("rbs-panda-crossing")],
                         ids=["panda-clutter", "ur5e-self", "ur5e-shapes",
                              "rbs-panda-shapes"])  # fmt: skip
def test_broad_phase_log_against_the_full_scan(make):
    scenario = make()
    full, broad = _run(scenario, "full"), _run(scenario, "broad")
    for key in full:
        if key not in (*TIMINGS, *RANGED):
            assert np.array_equal(full[key], broad[key], equal_nan=True), key
    near = loop.truth_near(scenario.controller)
    radii = [radius for _, radius in build_simulation(scenario).link_probes]
    stepped = np.isfinite(broad["gpnn_distance"])
    for key in RANGED:
        assert_ranged(key, full[key], broad[key], near, radii, stepped)
    capped = sum(int((full[key] != broad[key]).sum()) for key in RANGED)
    # The scenes test something: contacts, the swept check, far pairs, self distances.
    if scenario.name != "ur5e-self":
        assert capped > 0  # far pairs were left out
        assert full["contact_steps"].sum() > 0
        assert np.isfinite(full["clearance"]).all() and full["clearance"].max() > 0.3
    else:
        assert full["self_distance"].min() < 0  # the wrist presses into the upper arm


_SHAPES = {"sphere": "0.04", "capsule": "0.03 0.06", "ellipsoid": "0.06 0.03 0.04",
           "cylinder": "0.035 0.05", "box": "0.05 0.02 0.03"}  # fmt: skip


def _two_geoms(a: str, b: str, rng, big: float = 100.0):
    """A model with two geoms of the given types (a shape of _SHAPES, ``mesh``: 12 random
    points 0.1 m across, ``big``: 12 random points ``big`` m across, its vertices stored as
    float like every mesh's) and its data."""
    meshes, geoms = [], []
    for i, kind in enumerate((a, b)):
        if kind in ("mesh", "big"):
            half = 0.05 if kind == "mesh" else big / 2
            pts = rng.uniform(-half, half, (12, 3)) * [1.0, 0.6, 0.3]
            meshes.append(
                f'<mesh name="m{i}" vertex="{" ".join(f"{v:.17g}" for v in pts.ravel())}"/>'
            )
            geoms.append(f'<geom name="g{i}" type="mesh" mesh="m{i}"/>')
        else:
            geoms.append(f'<geom name="g{i}" type="{kind}" size="{_SHAPES[kind]}"/>')
    xml = (f"<mujoco><asset>{''.join(meshes)}</asset><worldbody>{''.join(geoms)}"
           "</worldbody></mujoco>")  # fmt: skip
    model = mujoco.MjModel.from_xml_string(xml)
    return model, mujoco.MjData(model)


def _place(model, data, g, pos, quat) -> None:
    data.geom_xpos[g] = pos
    mujoco.mju_quat2Mat(data.geom_xmat[g], np.asarray(quat, dtype=float) / np.linalg.norm(quat))


def test_the_box_bound_is_never_above_mujocos_distance():
    """run()'s truth skips a query where the geoms' bounding boxes prove the pair beyond its
    cap: the box bound must never exceed mj_geomDistance, for every pair of geom types at
    random poses from overlapping to 0.3 m apart, and for a 100 m mesh (its float vertices
    lie up to ~2e-6 m outside its box) with a sphere just off the box face at its outermost
    vertex, where an absolute slack of 1e-6 m alone was too little.  The bound is also tight
    where it should be (two boxes apart along a face normal) and absent for a plane."""
    rng = np.random.default_rng(11)
    kinds = [*_SHAPES, "mesh", "big"]
    worst, n = -np.inf, 0
    for i, a in enumerate(kinds):
        for b in kinds[i:]:
            model, data = _two_geoms(a, b, rng)
            for _ in range(25):
                _place(model, data, 0, rng.uniform(-0.1, 0.1, 3), rng.normal(size=4))
                direction = rng.normal(size=3)
                reach = model.geom_rbound[0] + model.geom_rbound[1]
                offset = direction / np.linalg.norm(direction) * reach * rng.uniform(0.2, 1.3)
                _place(model, data, 1, data.geom_xpos[0] + offset, rng.normal(size=4))
                bound = kernels.box_gap(model, data, 0, 1)
                true = mujoco.mj_geomDistance(model, data, 0, 1, 1e3, None)
                worst, n = max(worst, bound - true), n + 1
    assert n == 28 * 25 and worst <= 0.0, worst
    for seed in range(40):  # the big mesh's outermost vertex, a sphere 0.1 um beyond its box
        model, data = _two_geoms("big", "sphere", np.random.default_rng(seed))
        verts, (centre, half) = model.mesh_vert.astype(float), np.split(model.geom_aabb[0], 2)
        out = np.abs(verts - centre) - half
        k, axis = np.unravel_index(np.argmax(out), out.shape)
        local = verts[k].copy()
        local[axis] = centre[axis] + np.sign(verts[k, axis] - centre[axis]) * (
            half[axis] + 0.0400001
        )
        _place(model, data, 0, np.zeros(3), (1, 0, 0, 0))
        _place(model, data, 1, local, (1, 0, 0, 0))
        true = mujoco.mj_geomDistance(model, data, 0, 1, 10.0, None)
        assert kernels.box_gap(model, data, 0, 1) <= true, seed
    for i, a in enumerate(kinds):  # tight for every pair of types: boxes 5 cm apart along x
        for b in kinds[i:]:
            model, data = _two_geoms(a, b, rng)
            (c0, h0), (c1, h1) = np.split(model.geom_aabb[0], 2), np.split(model.geom_aabb[1], 2)
            _place(model, data, 0, np.zeros(3), (1, 0, 0, 0))
            _place(model, data, 1, c0 - c1 + [h0[0] + h1[0] + 0.05, 0, 0], (1, 0, 0, 0))
            bound = kernels.box_gap(model, data, 0, 1)
            true = mujoco.mj_geomDistance(model, data, 0, 1, 1e3, None)
            assert 0.05 - 3e-5 <= bound <= true, (a, b, bound, true)
    plane = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><geom type="plane" size="1 1 1"/><geom type="sphere" size="0.1" '
        'pos="0 0 1"/></worldbody></mujoco>'
    )
    pdata = mujoco.MjData(plane)
    mujoco.mj_forward(plane, pdata)
    assert kernels.box_gap(plane, pdata, 0, 1) == -np.inf
    for bad in (2, -1, 1.0, True):  # the C function reads the arrays at these indices
        with pytest.raises(ParameterError, match=r"box_gap: a geom index must be an integer"):
            kernels.box_gap(plane, pdata, 0, bad)


_DISTANCE = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int,
                             ctypes.c_int, ctypes.c_double, ctypes.c_void_p)  # fmt: skip


def _record_distance_calls(monkeypatch) -> list[tuple[int, int]]:
    """From now on run()'s truth calls a wrapper in mj_geomDistance's place, which appends
    each call's (g1, g2) to the list returned."""
    real = _DISTANCE(core.mujoco_function("mj_geomDistance"))
    calls: list[tuple[int, int]] = []

    @_DISTANCE
    def counted(m, d, g1, g2, distmax, fromto):
        calls.append((g1, g2))
        return real(m, d, g1, g2, distmax, fromto)

    monkeypatch.setattr(  # the lambda keeps the wrapper alive while it is patched in
        core, "mujoco_function", lambda _: ctypes.cast(counted, ctypes.c_void_p).value
    )
    return calls


def test_the_box_bound_saves_queries_and_changes_no_value(monkeypatch):
    """run()'s truth with the bounding boxes (``"broad"``) against the bounding spheres alone
    (``"spheres"``) on a Panda scene (mesh links, eight static boxes, a fast sphere): the
    same log (every key but the timings; the ranged distances as their contract holds them),
    and at most 80 % of the distance queries (the boxes are what skips the rest)."""
    scenario = dataclasses.replace(_panda_clutter(), duration=0.4)
    calls, logs, asked = _record_distance_calls(monkeypatch), {}, {}
    for truth in ("spheres", "broad"):
        before = len(calls)
        logs[truth] = _run(scenario, truth)
        asked[truth] = len(calls) - before
    monkeypatch.undo()
    for key in logs["broad"]:
        if key not in (*TIMINGS, *RANGED):
            assert np.array_equal(logs["spheres"][key], logs["broad"][key], equal_nan=True), key
    full = _run(scenario, "full")
    near = loop.truth_near(scenario.controller)
    radii = [radius for _, radius in build_simulation(scenario).link_probes]
    for truth in ("spheres", "broad"):
        stepped = np.isfinite(logs[truth]["gpnn_distance"])
        for key in RANGED:
            assert_ranged(key, full[key], logs[truth][key], near, radii, stepped)
    assert 0 < asked["broad"] <= 0.8 * asked["spheres"], asked


def test_unknown_truth_is_refused():
    sc = dataclasses.replace(load_scenario("pa10-crossing"), duration=0.01)
    sim = build_simulation(sc)
    inputs = loop.prepare_inputs(sim)
    log = loop.new_log(inputs.n_ticks, sim.arm.n, len(sim.arm.links), len(sim.obstacles),
                       3, False, *runner._self_sizes(sim))  # fmt: skip
    with pytest.raises(ValueError, match="truth must be 'broad', 'spheres' or 'full'"):
        loop.run_loop(sim, log, inputs, truth="fast")


@pytest.mark.parametrize(
    "name, obstacles, duration",
    # the UR5e's self pairs come within the self cap of their bounding boxes after 1.9 s
    [("pa10-crossing", False, 0.02), ("ur5e-self", False, 2.5), ("panda-crossing", True, 0.02)],
)
def test_the_truth_asks_only_for_obstacle_and_self_distances(
    monkeypatch, name, obstacles, duration
):
    """Every mj_geomDistance call of run()'s ground truth is between an obstacle geom and a
    geom of the arm, or between the collision geoms of a self pair; a scene without obstacles
    asks for no obstacle distance at all.  (A lapse once queried the model's geom 0, the
    padding of the empty obstacle list, for every link at every tick, and wrote past the end
    of the empty clearance log.)"""
    calls = _record_distance_calls(monkeypatch)
    sc = dataclasses.replace(load_scenario(name), duration=duration)
    if not obstacles:
        sc = dataclasses.replace(sc, obstacles=())
    sim = build_simulation(sc)
    _run(sc, "broad")
    obst = set(sim.obstacle_geoms)
    own = {(a, b) for p, q in sim.controller.self_pairs
           for a in sim.link_collision[p] for b in sim.link_collision[q]}  # fmt: skip
    if obstacles or name == "ur5e-self":
        assert calls  # the counter sees the truth's calls (the UR5e folds into itself)
    strays = [c for c in calls if c[0] not in obst and c not in own]
    assert not strays, strays[:5]
    assert all(c[1] not in obst for c in calls)
