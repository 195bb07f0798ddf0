"""Search for an end-effector task that folds an arm into itself (a self-collision test case).

    python scripts/find_self_task.py ur5e-hold --seed 7 --trials 1000

The arm of SCENARIO (its obstacles dropped) starts at random joint angles near its
``initial_q`` (normal, 0.4 rad) and moves its hand in 3 s to a random point near its base (0.2
to 0.6 m from the world's z axis, where these arms stand; 0.05 to 0.8 m high; at most 0.7 m
away), then holds it for 1 s.  A trial is kept when, without self-collision rows, two links of
a self pair (every pair of non-adjacent links) overlap (MuJoCo's collision geoms at negative
distance), no overlapping pair includes the last link (the hand itself: the task would take it
there) and no tick is infeasible; it is then run again with self rows on the overlapping pairs.
Prints both runs.
``ur5e-self`` is trial 408 of seed 7.
"""

from __future__ import annotations

import argparse
import dataclasses
import warnings

import mujoco
import numpy as np

from neuroavoid.sim.runner import build_simulation, run
from neuroavoid.sim.scenario import load_scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--trials", type=int, default=1000)
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    base_sc = dataclasses.replace(load_scenario(args.scenario), obstacles=())
    sim = build_simulation(base_sc)
    model, arm = sim.model, sim.arm
    rng = np.random.default_rng(args.seed)
    data = mujoco.MjData(model)
    if base_sc.initial_q:
        q_start = np.array(base_sc.initial_q)
    else:
        q_start = data.qpos[arm.qpos_adr].copy()
    lo, hi = model.jnt_range[arm.joint_ids].T
    base = np.zeros(3)  # the world's z axis
    last = arm.link_names[-1]
    for trial in range(args.trials):
        q0 = np.clip(q_start + rng.normal(0, 0.4, arm.n), 0.9 * lo, 0.9 * hi)
        data.qpos[arm.qpos_adr] = q0
        mujoco.mj_kinematics(model, data)
        ee = arm.ee_position(data)
        angle, radius = rng.uniform(0, 2 * np.pi), rng.uniform(0.2, 0.6)
        height = rng.uniform(0.05, 0.8)
        target = np.array(
            [base[0] + radius * np.cos(angle), base[1] + radius * np.sin(angle), height]
        )
        off = target - ee
        if np.linalg.norm(off) > 0.7:
            continue
        points = ((0.0, 0.0, 0.0, 0.0), (3.0, *off), (4.0, *off))
        sc = dataclasses.replace(base_sc, initial_q=tuple(q0), points=points, duration=4.0)
        try:
            without = run(sc)
        except Exception:  # noqa: BLE001 - a refused task (reach, ground plane): next trial
            continue
        m0 = without.metrics
        pairs = m0["self_pairs"]
        overlap = without.log["self_distance"].min(axis=0) < 0
        hit = [tuple(pairs[i]) for i in np.flatnonzero(overlap)]
        if not hit or any(last in pair for pair in hit) or m0["infeasible_ticks"]:
            continue
        rows = dataclasses.replace(sc.controller, self_collision=True, self_pairs=tuple(hit))
        m1 = run(dataclasses.replace(sc, controller=rows)).metrics
        print(
            f"trial {trial}: initial_q {np.round(q0, 3).tolist()} points to "
            f"{np.round(off, 3).tolist()}; pairs {hit}\n"
            f"  without rows: min self distance {m0['min_self_distance_m'] * 1e3:.1f} mm, "
            f"{m0['self_contact_steps']} self-contact ticks, error "
            f"{m0['max_position_error_m'] * 1e3:.2f} mm\n"
            f"  with rows:    min self distance {m1['min_self_distance_m'] * 1e3:.1f} mm, "
            f"{m1['self_contact_steps']} self-contact ticks, error "
            f"{m1['max_position_error_m'] * 1e3:.3f} mm, infeasible {m1['infeasible_ticks']}",
            flush=True,
        )


if __name__ == "__main__":
    main()
