"""The cost of run()'s ground truth with and without its broad phase, in one run each.

    python scripts/bench_truth.py [N_BOXES ...]      (default: 5 20)

Scene: panda-crossing (the Menagerie Panda, mesh collision geoms) with N static boxes of 6 cm
placed 15-45 cm from the arm's collision geoms (seeded), 2 s.  Prints, per scene, the median
microseconds per tick of the controller's tick, of the physics and of the ground truth (contact
scan at every physics step, clearance per link and obstacle, self distances) with
``truth="broad"`` (the default: pairs whose bounding spheres are beyond the query's cap are not
queried) and ``truth="full"`` (every query), whether the two logs are equal, and how many
times real time the loop ran (the scene's simulated seconds over the loop's wall time, the
model's build left out).
"""

from __future__ import annotations

import dataclasses
import sys
import time

import mujoco
import numpy as np

from neuroavoid.arm.bodies import arm_collision_geoms
from neuroavoid.sim import loop, runner
from neuroavoid.sim.build import build_simulation
from neuroavoid.sim.obstacles import ObstacleSpec
from neuroavoid.sim.scenario import load_scenario

TIMINGS = ("tick_s", "physics_s", "truth_s")


def clutter(n_boxes: int, seed: int = 0):
    sc = load_scenario("panda-crossing")
    sim = build_simulation(sc)
    mujoco.mj_forward(sim.model, sim.data)
    geoms = [g for g in arm_collision_geoms(sim.model, sim.arm.joint_ids)
             if g not in sim.obstacle_geoms]  # fmt: skip
    centres = sim.data.geom_xpos[geoms]
    rng = np.random.default_rng(seed)
    boxes: list[ObstacleSpec] = []
    while len(boxes) < n_boxes:
        p = centres.mean(axis=0) + rng.uniform(-0.6, 0.6, 3)
        if p[2] > 0.05 and 0.15 <= np.linalg.norm(centres - p, axis=1).min() <= 0.45:
            boxes.append(ObstacleSpec(name=f"box{len(boxes)}", shape="box", size=(0.03,) * 3,
                                      origin=tuple(p), path="static"))  # fmt: skip
    return dataclasses.replace(sc, obstacles=(*sc.obstacles, *boxes), duration=2.0)


def run(scenario, truth: str):
    sim = build_simulation(scenario)
    inputs = loop.prepare_inputs(sim)
    log = loop.new_log(inputs.n_ticks, sim.arm.n, len(sim.arm.links), len(sim.obstacles),
                       scenario.controller.m_task, False, *runner._self_sizes(sim))  # fmt: skip
    start = time.perf_counter()
    loop.run_loop(sim, log, inputs, truth=truth)
    log["loop_s"] = np.array(time.perf_counter() - start)
    return log


def main(counts: list[int]) -> None:
    for n in counts:
        scenario = clutter(n)
        logs = {truth: run(scenario, truth) for truth in ("full", "broad")}
        same = all(
            np.array_equal(logs["full"][k], logs["broad"][k], equal_nan=True)
            for k in logs["full"]
            if k not in (*TIMINGS, "loop_s")
        )
        b = logs["broad"]
        tick, physics = (np.median(b[k]) * 1e6 for k in ("tick_s", "physics_s"))
        full, broad = (np.median(logs[t]["truth_s"]) * 1e6 for t in ("full", "broad"))
        print(f"panda-crossing + {n:2d} boxes: controller tick {tick:4.0f} us (mean "
              f"{np.mean(b['tick_s']) * 1e6:.0f}, its first tick {b['tick_s'][0] * 1e3:.0f} ms), "
              f"physics {physics:3.0f} us; ground truth full {full:4.0f} us, broad {broad:4.0f} "
              f"us ({broad / full:.2f}x); logs equal: {same}; the loop (truth broad) at "
              f"{scenario.duration / float(b['loop_s']):.1f}x real time")  # fmt: skip


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [5, 20])
