"""Search shifts of the paper's obstacle path for one that crosses a PA10 link mid-task.

    python scripts/find_crossing_shift.py

Replays the arm motion of `pa10-paper` without avoidance (the arm does not depend on a
non-colliding obstacle) and, for a grid of shifts, measures the ground-truth segment distance
of each link every 50 ms.  Kept: shifts where the upper arm or forearm is penetrated, the hand
stays > 15 cm away, and the obstacle is > 12 cm from every link at t = 0 and t = 10 s.  Prints
the deepest crossings of the forearm between t = 4 s and 8 s.
"""

from __future__ import annotations

import dataclasses
import itertools

import mujoco
import numpy as np

from neuroavoid.runner import build_simulation, run
from neuroavoid.scenario import load_scenario, obstacle_path


def main() -> None:
    sc = dataclasses.replace(
        load_scenario("pa10-paper").with_method("none"), obstacle_collides=False
    )
    log = run(sc).log
    sim = build_simulation(sc)
    model, data, arm = sim.model, sim.data, sim.arm
    obstacle, mocap = sim.obstacle_geoms[0], sim.mocap_ids[0]
    ticks = np.arange(0, len(log["t"]), 50)
    found = []
    grid = np.arange(-0.3, 0.61, 0.05), np.arange(-0.2, 0.61, 0.05), np.arange(0.0, 0.81, 0.05)
    for shift in itertools.product(*grid):
        dist = np.zeros((len(ticks), len(arm.links)))
        for a, k in enumerate(ticks):
            data.qpos[arm.qpos_adr] = log["q"][k]
            data.mocap_pos[mocap] = (
                np.array(shift) + obstacle_path("paper-half-circle", log["t"][k])[0]
            )
            mujoco.mj_kinematics(model, data)
            for i, geom in enumerate(arm.link_geom_ids):
                dist[a, i] = mujoco.mj_geomDistance(model, data, obstacle, geom, 1.0, None)
                dist[a, i] += arm.radii[i]
        if dist[:, 2].min() < 0.15 or dist[0].min() < 0.12 or dist[-1].min() < 0.12:
            continue
        k, link = np.unravel_index(np.argmin(dist[:, :2]), dist[:, :2].shape)
        t = log["t"][ticks[k]]
        if dist[k, link] < 0 and link == 1 and 4.0 <= t <= 8.0:
            found.append((dist[k, link], shift, t))
    found.sort()
    for depth, shift, t in found[:10]:
        print(
            f"shift {np.round(shift, 2)}  forearm penetrated by {-depth * 1e3:.1f} mm "
            f"at t = {t:.2f} s"
        )


if __name__ == "__main__":
    main()
