"""Certified self distances of hull pieces against MuJoCo, on random configurations.

    python scripts/self_hull_accuracy.py [--configs 200] [--ticks 20] [ARM_SCENARIO ...]

For each bundled derived arm (default: the arm of every ``*-crossing`` scenario with
``preset = "auto"``), the controller (no obstacles, ``self_collision`` on, ``self_narrow``
off) is stepped ``--ticks`` times at each of ``--configs`` random configurations from a cold
start.  Each self pair with a hull piece whose distance ``mj_geomDistance`` of its two geoms
(0 when they overlap) is below ``self_d2`` is compared with the pair's certified distance
(``StepResult.self_distance``) at the first tick and at the last, and with the covering
capsules' surface distance.  Prints per arm the pairs compared, the largest excess over
MuJoCo's distance (never positive for a certified distance) and the deficits' percentiles.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np

from neuroavoid.reference.self_rows import self_points
from neuroavoid.sim.build import build_simulation
from neuroavoid.sim.scenario import load_scenario


def _geom(model, ref: str) -> int:
    if ref.startswith("#"):
        return int(ref[1:])
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, ref)


def measure(name: str, configs: int, ticks: int, seed: int) -> dict:
    sc = load_scenario(name)
    cfg = replace(sc.controller, self_collision=True, self_narrow=False)
    sim = build_simulation(replace(sc, obstacles=(), controller=cfg))
    ctrl, model, arm = sim.controller, sim.model, sim.arm
    pairs = ctrl.self_pairs
    hull = arm.link_hull[pairs].any(axis=1)
    geoms = [_geom(model, link.geom) for link in arm.links]
    lo, hi = model.jnt_range[arm.joint_ids].T
    rng = np.random.default_rng(seed)
    over, first, last, caps = [], [], [], []
    for _ in range(configs):
        data = mujoco.MjData(model)
        data.qpos[arm.qpos_adr] = rng.uniform(lo, hi)
        mujoco.mj_forward(model, data)
        truth = np.array(
            [mujoco.mj_geomDistance(model, data, geoms[i], geoms[j], 10.0, None) for i, j in pairs]
        ).clip(min=0.0)
        near = hull & (truth < cfg.self_d2)
        ctrl.reset()
        for tick in range(ticks):
            data.time = tick * cfg.control_period
            out = ctrl.step(data, target_pos=arm.ee_position(data), target_vel=np.zeros(3))
            over.append(np.max(out.self_distance[hull] - truth[hull], initial=-np.inf))
            if tick == 0:
                first.extend(truth[near] - out.self_distance[near])
        last.extend(truth[near] - out.self_distance[near])
        cap = self_points(arm.segments(data), arm.envelope_radii, pairs).surface
        caps.extend(truth[near] - cap[near])
    return {
        "hull pairs": int(hull.sum()), "compared": len(last), "excess": max(over),
        "first": np.asarray(first), "last": np.asarray(last), "capsules": np.asarray(caps),
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("arms", nargs="*", help="scenario names (default: every derived arm)")
    parser.add_argument("--configs", type=int, default=200)
    parser.add_argument("--ticks", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    names = args.arms or sorted(
        p.stem for p in (Path(__file__).parents[1] / "scenarios").glob("*-crossing.toml")
        if load_scenario(p.stem).preset == "auto"
    )  # fmt: skip
    for name in names:
        r = measure(name, args.configs, args.ticks, args.seed)
        if not r["compared"]:
            print(f"{name}: {r['hull pairs']} self pairs with a hull piece, none within self_d2")
            continue

        def pct(x):
            return " / ".join(f"{v * 1e3:.3f}" for v in np.percentile(x, [50, 99, 100]))

        print(
            f"{name}: {r['hull pairs']} hull self pairs, {r['compared']} compared; largest "
            f"excess {r['excess']:.1e} m; short of MuJoCo [mm] p50/p99/max: first tick "
            f"{pct(r['first'])}, tick {args.ticks} {pct(r['last'])}, covering capsules "
            f"{pct(r['capsules'])}"
        )


if __name__ == "__main__":
    main()
