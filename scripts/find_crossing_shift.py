"""Search shifts of the paper's obstacle path for one that crosses a PA10 link mid-task.

    python scripts/find_crossing_shift.py [SCENARIO] [--link K]

Replays the arm motion of SCENARIO (default pa10-paper) without avoidance (the arm does not
depend on a non-colliding obstacle) and, for a grid of shifts added to the obstacle's base,
measures the ground-truth segment distance of each link every 50 ms.  Kept: shifts where link K
(default 1, the PA10's forearm) is penetrated between t = 4 s and 8 s, the last link stays
> 15 cm away, and the obstacle is > 12 cm from every link at t = 0 and t = 10 s.  Prints the
deepest crossings.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools

import mujoco
import numpy as np

from neuroavoid.runner import build_simulation, run
from neuroavoid.scenario import load_scenario, obstacle_path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="pa10-paper")
    parser.add_argument("--link", type=int, default=1)
    args = parser.parse_args()
    base = load_scenario(args.scenario)
    ob = dataclasses.replace(base.obstacles[0], shift=(0.0, 0.0, 0.0))
    sc = dataclasses.replace(base.with_method("none"), obstacle_collides=False, obstacles=(ob,))
    log = run(sc).log
    sim = build_simulation(sc)
    model, data, arm = sim.model, sim.data, sim.arm
    obstacle, mocap = sim.obstacle_geoms[0], sim.mocap_ids[0]
    ticks = np.arange(0, len(log["t"]), 50)
    found = []
    grid = np.arange(-0.3, 1.01, 0.05), np.arange(-0.2, 0.61, 0.05), np.arange(0.0, 0.81, 0.05)
    for shift in itertools.product(*grid):
        dist = np.zeros((len(ticks), len(arm.links)))
        for a, k in enumerate(ticks):
            data.qpos[arm.qpos_adr] = log["q"][k]
            data.mocap_pos[mocap] = (
                np.array(shift) + obstacle_path("paper-half-circle", log["t"][k])[0]
            )
            mujoco.mj_kinematics(model, data)
            for i, (probe, radius) in enumerate(sim.link_probes):
                dist[a, i] = mujoco.mj_geomDistance(model, data, obstacle, probe, 1.0, None)
                dist[a, i] += radius
        if dist[:, -1].min() < 0.15 or dist[0].min() < 0.12 or dist[-1].min() < 0.12:
            continue
        k = int(np.argmin(dist[:, args.link]))
        t = log["t"][ticks[k]]
        if dist[k, args.link] < 0 and 4.0 <= t <= 8.0:
            found.append((dist[k, args.link], shift, t))
    found.sort()
    for depth, shift, t in found[:10]:
        print(
            f"shift {np.round(shift, 2)}  {arm.link_names[args.link]} penetrated by "
            f"{-depth * 1e3:.1f} mm "
            f"at t = {t:.2f} s"
        )


if __name__ == "__main__":
    main()
