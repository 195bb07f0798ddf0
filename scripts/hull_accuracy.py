"""Certified distances of the arm's own geoms (hull pieces) and of fitted capsules, against MuJoCo.

    python scripts/hull_accuracy.py [--configs 1000] [--ticks 100] [ARM_SCENARIO ...]

For each bundled derived arm (default: the arm of every ``*-crossing`` scenario with
``preset = "auto"``), four obstacles (a box, a 300-vertex mesh hull the network prunes, an exact
sphere and an exact capsule) are placed, in each of ``--configs`` random configurations, within
10 cm of a random collision geom of the arm.  A controller with ``links = "geoms"`` (method
``none``, the default broad phase, which keeps every pair within 10 cm live) steps
``--ticks`` times on the static scene from a cold start; its certified pair
distance is compared with ``mj_geomDistance`` between the piece's geom and the obstacle (MuJoCo
collides a mesh's convex hull) at the first tick and at the last.  The same cases with
``links = "capsules"``: the capsule's surface distance against the smallest ``mj_geomDistance``
of the body's geoms.  Prints per arm the pairs closer than 10 cm, the largest excess over
MuJoCo's distance (never positive for a certified distance) and the deficits' percentiles.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np

from neuroavoid import Controller, ControllerConfig
from neuroavoid.sim.build import build_simulation
from neuroavoid.sim.obstacles import ObstacleSpec
from neuroavoid.sim.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
NEAR = 0.10  # [m] pairs whose true distance is below this are counted


def _scene(name: str):
    """The arm of scenario ``name`` as run() builds it, with four static obstacles far away
    (mocap bodies; moved per case): a box, a 300-vertex hull, a sphere and a capsule."""
    rng = np.random.default_rng(7)
    pts = rng.normal(size=(300, 3))
    pts = 0.04 * pts / np.linalg.norm(pts, axis=1)[:, None] * [1.0, 0.8, 1.3]
    kinds = {
        "na_box": {"shape": "box", "size": (0.03, 0.04, 0.05)},
        "na_blob": {"shape": "hull", "vertices": tuple(map(tuple, pts.tolist()))},
        "na_ball": {"shape": "sphere", "size": (0.04,)},
        "na_rod": {"shape": "capsule", "size": (0.025, 0.06)},
    }
    obstacles = tuple(ObstacleSpec(name=n, origin=(3.0 + k, 0.0, 0.0), path="static", **kw)
                      for k, (n, kw) in enumerate(kinds.items()))  # fmt: skip
    sim = build_simulation(replace(load_scenario(name), obstacles=obstacles))
    return sim.model, sim, [f"{n}_geom" for n in kinds]


def measure(name: str, configs: int, ticks: int) -> None:
    model, sim, obstacles = _scene(name)
    arm = sim.arm
    joints, ee, vel = list(arm.joint_names), arm.ee_site, sim.controller.velocity_limits
    # The broad phase as shipped.  A hull pair (links = "geoms") pauses from its second tick
    # only where a certified lower bound of its distance exceeds min(the broad phase's reach,
    # its threshold + NA_HULL_PAUSE) (hull_paused, control/_pairs.c); with method "none" the
    # threshold is hard_threshold, so 0.10 + 0.01 = 110 mm, and every pair truly within
    # NEAR = 100 mm runs its network.  A paused pair reports its bound (never above the truth).
    cfg = ControllerConfig(d1=0.03, d2=0.08, method="none", control_period=model.opt.timestep)
    hull_pause = 0.01  # NA_HULL_PAUSE, control/_hull.h
    assert min(cfg.broad_phase_reach, cfg.hard_threshold + hull_pause) > NEAR
    ctrls = {links: Controller(model, ee, obstacles, cfg, joints=joints, links=links,
                               velocity_limits=vel) for links in ("geoms", "capsules")}  # fmt: skip
    data = mujoco.MjData(model)
    obst = [model.geom(g).id for g in obstacles]
    all_geoms = sorted({g for gs in sim.link_collision for g in gs})
    rng = np.random.default_rng(11)
    rec = {"first": [], "last": [], "capsules": []}
    over = 0.0
    qpos = [model.jnt_qposadr[model.joint(j).id] for j in joints]
    lo, hi = model.jnt_range[[model.joint(j).id for j in joints]].T
    lo, hi = np.where(lo < hi, lo, -np.pi), np.where(lo < hi, hi, np.pi)
    for _ in range(configs):
        data.qpos[qpos] = rng.uniform(lo, hi)
        mujoco.mj_kinematics(model, data)
        for k in range(len(obst)):
            g = all_geoms[rng.integers(len(all_geoms))]
            d = rng.normal(size=3)
            data.mocap_pos[k] = data.geom_xpos[g] + d / np.linalg.norm(d) * rng.uniform(0.05, 0.2)
        mujoco.mj_forward(model, data)
        target = data.site_xpos[model.site(ee).id].copy()
        for links, ctrl in ctrls.items():
            if links == "geoms":
                groups = [[g] for g in ctrl.arm.link_geom_ids]
            else:
                groups = covered(model, data, ctrl.arm)
            pairs = zip(ctrl.pair_link, ctrl.pair_obstacle, strict=True)
            truth = np.array([
                min(mujoco.mj_geomDistance(model, data, obst[int(o)], g, 10.0, None)
                    for g in groups[int(li)])
                for li, o in pairs
            ])  # fmt: skip
            near = (truth > 0) & (truth < NEAR)
            radius = ctrl.arm.radii[ctrl.pair_link]  # a capsule's surface (0 for a hull piece)
            ctrl.reset()
            data.time = 0.0
            for tick in range(ticks if links == "geoms" else 1):
                out = ctrl.step(data, target, np.zeros(3))
                data.time += cfg.control_period
                dist = out.distance - radius
                if links == "geoms":
                    over = max(over, float(np.max(dist - np.maximum(truth, 0.0))))
                if tick == 0 and links == "geoms":
                    rec["first"].extend(truth[near] - dist[near])
            key = "last" if links == "geoms" else "capsules"
            rec[key].extend(truth[near] - dist[near])
    print(f"{name.split('-')[0]:10s} pairs < 10 cm: {len(rec['last']):6d}, largest excess over "
          f"mj_geomDistance {over * 1e3:+.2e} mm")  # fmt: skip
    for key, what in (("first", "geoms, first tick"), ("last", f"geoms, tick {ticks}"),
                      ("capsules", "capsules")):  # fmt: skip
        v = np.array(rec[key]) * 1e3
        p = np.percentile(v, [50, 90, 99, 100])
        print(f"    {what:18s} deficit mm: p50 {p[0]:7.3f}  p90 {p[1]:7.3f}  p99 {p[2]:7.3f}  "
              f"max {p[3]:7.3f}  (> 1 mm: {np.mean(v > 1) * 100:.2f} %)")  # fmt: skip


def covered(model: mujoco.MjModel, data: mujoco.MjData, arm) -> list[list[int]]:
    """Per capsule link: the collision geoms of its body inside it (a body whose one capsule
    would be much larger than one per geom has a capsule per geom)."""
    from neuroavoid.arm.bodies import link_collision_geoms
    from neuroavoid.arm.capsules import geom_balls

    out = []
    for seg, body, radius in zip(arm.segments(data), arm.link_body_ids, arm.envelope_radii,
                                 strict=True):  # fmt: skip
        inside = []
        for g in link_collision_geoms(model, int(body)):
            centres, radii = geom_balls(model, data, g)
            d = seg[1] - seg[0]
            t = np.clip((centres - seg[0]) @ d / max(float(d @ d), 1e-300), 0.0, 1.0)
            reach = np.linalg.norm(centres - (seg[0] + t[:, None] * d), axis=1) + radii
            if np.all(reach <= radius + 1e-9):
                inside.append(g)
        out.append(inside or link_collision_geoms(model, int(body)))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configs", type=int, default=1000)
    parser.add_argument("--ticks", type=int, default=100)
    parser.add_argument("scenarios", nargs="*")
    args = parser.parse_args()
    names = args.scenarios or sorted(
        p.stem for p in SCENARIOS.glob("*-crossing.toml") if 'preset = "auto"' in p.read_text()
    )
    for name in names:
        measure(name, args.configs, args.ticks)


if __name__ == "__main__":
    main()
