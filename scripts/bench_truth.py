"""The cost of run()'s ground truth with and without its broad phase, in one run each.

    python scripts/bench_truth.py [--duration S] [--repeat R] [N_BOXES ...]
                                               (default: 10 s, 1 run; 5 20)

Scene: panda-crossing (the Menagerie Panda, mesh collision geoms, its tetrahedron crossing the
forearm) with N static boxes of 6 cm placed 15-45 cm from the arm's collision geoms (seeded),
for the scenario's own 10 s unless --duration says otherwise.  Prints, per scene, the median
and mean microseconds per tick of the controller's tick (and its first tick, every pair's
network run to its equilibrium from a cold start), of the physics and of the ground truth
(contact scan at every physics step, segment distance and clearance per link and obstacle,
self distances) with ``truth="broad"`` (the default: pairs whose bounding spheres are beyond
the query's cap are not queried, nor far pairs that are not their link's nearest, see
``loop.truth_near``) and ``truth="full"`` (every query); whether the two logs agree as the
broad phase promises (every other key bit for bit; the ranged distances as
``tests/reference_loop.py::assert_ranged`` holds them), the share of ranged distances left
out, and how many times real time the loop ran (the scene's simulated seconds over the loop's
wall time, the model's build left out).  With ``--repeat R`` the loop with ``truth="broad"``
runs R times in all: its median, best and worst speed (this shared machine's speed varies
by up to 2x from one minute to the next).
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

from neuroavoid.arm.bodies import arm_collision_geoms
from neuroavoid.sim import loop, runner
from neuroavoid.sim.build import build_simulation
from neuroavoid.sim.obstacles import ObstacleSpec
from neuroavoid.sim.scenario import load_scenario

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from reference_loop import RANGED, TIMINGS, assert_ranged  # noqa: E402  (the tests' contract)


def clutter(n_boxes: int, seed: int = 0, duration: float = 10.0):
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
    return dataclasses.replace(sc, obstacles=(*sc.obstacles, *boxes), duration=duration)


def run(scenario, truth: str):
    sim = build_simulation(scenario)
    inputs = loop.prepare_inputs(sim)
    log = loop.new_log(inputs.n_ticks, sim.arm.n, len(sim.arm.links), len(sim.obstacles),
                       scenario.controller.m_task, False, *runner._self_sizes(sim))  # fmt: skip
    start = time.perf_counter()
    loop.run_loop(sim, log, inputs, truth=truth)
    log["loop_s"] = np.array(time.perf_counter() - start)
    log["probe_radius"] = np.array([r for _, r in sim.link_probes])
    return log


def agree(full, broad, near: float) -> tuple[bool, float]:
    """Whether the broad log keeps the broad phase's promise against the full one (every other
    key bit for bit, the ranged distances as ``reference_loop.assert_ranged`` holds them), and
    the share of ranged distances it left out."""
    same = all(np.array_equal(full[k], broad[k], equal_nan=True) for k in full
               if k not in (*TIMINGS, "loop_s", *RANGED))  # fmt: skip
    stepped = np.isfinite(broad["gpnn_distance"])
    try:
        for key in RANGED:
            assert_ranged(key, full[key], broad[key], near, full["probe_radius"], stepped)
    except AssertionError:
        same = False
    out = sum(int((full[key] != broad[key]).sum()) for key in RANGED)
    return same, out / (2 * full["clearance"].size)


def main(counts: list[int], duration: float, repeat: int = 1) -> None:
    for n in counts:
        scenario = clutter(n, duration=duration)
        logs = {truth: run(scenario, truth) for truth in ("full", "broad")}
        speeds = [scenario.duration / float(logs["broad"]["loop_s"])]
        speeds += [scenario.duration / float(run(scenario, "broad")["loop_s"])
                   for _ in range(repeat - 1)]  # fmt: skip
        speed = f"{speeds[0]:.1f}x" if repeat == 1 else (
            f"median {np.median(speeds):.1f}x ({min(speeds):.1f}-{max(speeds):.1f}x "
            f"over {repeat} runs)")  # fmt: skip
        same, out = agree(logs["full"], logs["broad"], loop.truth_near(scenario.controller))
        b = logs["broad"]
        tick, physics = (np.median(b[k]) * 1e6 for k in ("tick_s", "physics_s"))
        full, broad = (np.median(logs[t]["truth_s"]) * 1e6 for t in ("full", "broad"))
        print(f"panda-crossing + {n:2d} boxes, {duration:g} s: controller tick p50 {tick:4.0f} "
              f"us (mean {np.mean(b['tick_s']) * 1e6:.0f}, its first tick "
              f"{b['tick_s'][0] * 1e3:.0f} ms), physics {physics:3.0f} us; ground truth p50 "
              f"full {full:4.0f} us, broad {broad:4.0f} us ({broad / full:.2f}x; mean "
              f"{np.mean(b['truth_s']) * 1e6:.0f} us, {out:.0%} of the ranged distances left "
              f"out); broad as promised: {same}; the loop (truth broad) at {speed} real "
              "time")  # fmt: skip


if __name__ == "__main__":
    args = sys.argv[1:]
    seconds, repeat = 10.0, 1
    while args[:1] in (["--duration"], ["--repeat"]):
        if args[0] == "--duration":
            seconds = float(args[1])
        else:
            repeat = int(args[1])
        args = args[2:]
    main([int(a) for a in args] or [5, 20], seconds, repeat)
