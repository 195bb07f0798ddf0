"""Write the clutter scenarios: 10 spheres and 10 boxes on seeded loops around an arm.

    python scripts/make_clutter.py [panda|iiwa14 ...] [--seed 0] [--nearest 0.04]

The arm, its task (the paper's 20 cm circle) and its controller come from the arm's
``*-crossing`` scenario.  The hand's circle is run once without obstacles (method ``none``: the
nominal motion); then each obstacle (a sphere of radius 3-5 cm or a box of half sizes 2-4 cm,
randomly turned) gets a seeded ``oscillate`` path (amplitude 3-10 cm per axis, period 4-8 s)
around an origin drawn near a random collision geom, redrawn until its distance from the arm
(its nearest collision geom, ``mj_geomDistance``) is 9-35 cm at the start and at least 4 cm
along the nominal motion
(every 50 ms: obstacles come within the thresholds of the nominal arm, which must make way),
and it stays 2 cm clear of the obstacles already placed.  Writes ``scenarios/<arm>-clutter.toml``.

``--nearest 0.09`` writes ``<arm>-clutter-nearest9cm.toml`` instead: every obstacle at least
9 cm from the nominal arm all along (outside ``d2``; not bundled: capsules and geoms both give
0 infeasible and 0 unsafe ticks there, docs/reproduction.md).

``--clear-bodies link1 link7`` writes ``<arm>-clutter-clear.toml`` instead: as the bundled
scene, but every obstacle also at least ``--clear`` (default 9 cm, outside ``d2``) from the
geoms of those bodies along the nominal motion: the bands where (8) has no solution by
construction (a body that only joint 1 turns; the hand, which must keep its circle).  The
bundled ``panda-clutter-clear`` and ``iiwa14-clutter-clear`` are these, with ``link1 link7``
(seed 0); ``<arm>-clutter`` keeps the bands, the infeasibility case.  Other seeds can still
bring obstacles to points no joint moves away, e.g. on the iiwa14's ``link2``
(docs/reproduction.md, the seeds 0-5 of both).  A seed other than 0 adds ``-seed<N>`` to the
file's name (not bundled).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np

from neuroavoid.sim.build import build_simulation
from neuroavoid.sim.obstacles import ObstacleSpec
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
START = (0.09, 0.35)  # [m] distance from the arm at the start
NEAREST = 0.04  # [m] smallest distance from the arm along the nominal motion
SAMPLE = 0.05  # [s] between checked instants


def _shapes(rng) -> list[dict]:
    out = []
    for i in range(20):
        quat = rng.normal(size=4)
        quat = quat / np.linalg.norm(quat)
        if i < 10:
            out.append({"name": f"ball{i}", "shape": "sphere",
                        "size": (round(float(rng.uniform(0.03, 0.05)), 4),)})  # fmt: skip
        else:
            out.append({"name": f"box{i - 10}", "shape": "box",
                        "size": tuple(np.round(rng.uniform(0.02, 0.04, 3), 4).tolist()),
                        "quat": tuple(np.round(quat, 4).tolist())})  # fmt: skip
    return out


def make(arm: str, seed: int, nearest: float = NEAREST, clear_bodies: tuple[str, ...] = (),
         clear_distance: float = 0.09) -> Path:  # fmt: skip
    base = load_scenario(f"{arm}-crossing")
    rng = np.random.default_rng(seed)
    nominal = run(replace(base.with_method("none"), obstacles=()))
    t_log, q_log = nominal.log["t"], nominal.log["q"]
    times = np.arange(0.0, base.duration + 1e-9, SAMPLE)
    rows = np.searchsorted(t_log, times).clip(0, len(t_log) - 1)
    shapes = _shapes(rng)
    parked = tuple(ObstacleSpec(origin=(5.0 + i, 5.0, 5.0), path="static", **s)
                   for i, s in enumerate(shapes))  # fmt: skip
    sim = build_simulation(replace(base, obstacles=parked))
    model, data, qadr = sim.model, mujoco.MjData(sim.model), sim.arm.qpos_adr
    arm_geoms = sorted({g for gs in sim.link_collision for g in gs})
    kept = [g for g in arm_geoms if model.body(model.geom_bodyid[g]).name in clear_bodies]
    if len({model.body(model.geom_bodyid[g]).name for g in kept}) != len(set(clear_bodies)):
        raise SystemExit(f"--clear-bodies {clear_bodies}: not all are bodies with arm geoms")
    placed: list[ObstacleSpec] = []
    for i, shape in enumerate(shapes):
        geom, mocap = sim.obstacle_geoms[i], sim.mocap_ids[i]
        for _ in range(20_000):
            k = rows[rng.integers(len(rows))]
            data.qpos[qadr] = q_log[k]
            mujoco.mj_kinematics(model, data)
            g = arm_geoms[rng.integers(len(arm_geoms))]
            d = rng.normal(size=3)
            origin = data.geom_xpos[g] + d / np.linalg.norm(d) * rng.uniform(0.15, 0.3)
            spec = ObstacleSpec(
                origin=tuple(np.round(origin, 4).tolist()), path="oscillate",
                amplitude=tuple(np.round(rng.uniform(0.03, 0.10, 3), 4).tolist()),
                period=round(float(rng.uniform(4.0, 8.0)), 3),
                phase=tuple(np.round(rng.uniform(0.0, 2 * np.pi, 3), 4).tolist()), **shape,
            )  # fmt: skip
            pos, _ = spec.frame_table(times)
            if np.min(pos[:, 2]) < 0.05:  # above the floor
                continue
            ok = True
            for j, row in enumerate(rows):
                data.qpos[qadr] = q_log[row]
                data.mocap_pos[mocap] = pos[j]
                data.mocap_quat[mocap] = shape.get("quat", (1.0, 0.0, 0.0, 0.0))
                for other, ob in enumerate(placed):
                    data.mocap_pos[sim.mocap_ids[other]] = ob.frame_table(times[j : j + 1])[0][0]
                mujoco.mj_kinematics(model, data)
                near = min(mujoco.mj_geomDistance(model, data, geom, a, 1.0, None)
                           for a in arm_geoms)  # fmt: skip
                others = sim.obstacle_geoms[: len(placed)]
                other_gap = min((mujoco.mj_geomDistance(model, data, geom, o, 1.0, None)
                                 for o in others), default=1.0)  # fmt: skip
                low = START[0] if j == 0 else nearest
                banned = min((mujoco.mj_geomDistance(model, data, geom, a, 1.0, None)
                              for a in kept), default=1.0)  # fmt: skip
                if not (low <= near and (j > 0 or near <= START[1])) or other_gap < 0.02:
                    ok = False
                    break
                if banned < clear_distance:
                    ok = False
                    break
            if ok:
                placed.append(spec)
                break
        else:
            raise RuntimeError(f"{arm}: could not place {shape['name']} (seed {seed})")
    return _write(arm, base, placed, seed, nearest, clear_bodies, clear_distance)


def _write(arm: str, base, placed: list[ObstacleSpec], seed: int, nearest: float,
           clear_bodies: tuple[str, ...] = (), clear_distance: float = 0.09) -> Path:  # fmt: skip
    src = (ROOT / "scenarios" / f"{arm}-crossing.toml").read_text()
    arm_table = src[src.index("[arm]") : src.index("[task]")].strip()
    ctrl_table = src[src.index("[controller]") :].strip()  # and [physics]
    name = f"{arm}-clutter" + ("" if nearest == NEAREST else f"-nearest{nearest * 100:g}cm")
    if clear_bodies:
        name = f"{arm}-clutter-clear"
    name += "" if seed == 0 else f"-seed{seed}"  # the bundled scenes are seed 0's
    lines = [
        f"# Written by scripts/make_clutter.py {arm} --seed {seed}: 10 spheres and 10 boxes on",
        "# seeded closed loops around the arm, each 9-35 cm from its nearest collision geom at",
        "# the start and at least 4 cm from the arm along its nominal motion (the circle without",
        "# obstacles: they come within d2, the arm must make way); the hand follows the circle.",
        f'name = "{name}"',
        f'description = "{arm}: the paper\'s circle among 10 spheres and 10 boxes moving on loops"',
        f"duration = {base.duration}",
        "",
        arm_table,
        "",
        "[task]",
        'kind = "paper-circle"',
        f"radius = {base.radius}",
    ]
    for ob in placed:
        lines += ["", "[[obstacles]]", f'name = "{ob.name}"', f'shape = "{ob.shape}"',
                  f"size = {list(ob.size)}"]  # fmt: skip
        if ob.shape == "box":
            lines.append(f"quat = {list(ob.quat)}")
        lines += [f"origin = {list(ob.origin)}", 'path = "oscillate"',
                  f"amplitude = {list(ob.amplitude)}", f"period = {ob.period}",
                  f"phase = {list(ob.phase)}"]  # fmt: skip
    lines += ["", ctrl_table, ""]
    if nearest != NEAREST:
        lines[:5] = [
            f"# Written by scripts/make_clutter.py {arm} --seed {seed} --nearest {nearest:g}:",
            "# 10 spheres and 10 boxes on seeded loops, each 9-35 cm from the arm's nearest geom",
            f"# at the start and at least {nearest * 100:g} cm from it along the nominal motion.",
            "# Not bundled (docs/reproduction.md).",
            f'name = "{name}"',
        ]
    if clear_bodies:
        lines[:5] = [
            f"# Written by scripts/make_clutter.py {arm} --seed {seed} --clear-bodies "
            f"{' '.join(clear_bodies)} --clear {clear_distance:g}:",
            f"# as {arm}-clutter, and every obstacle at least {clear_distance * 100:g} cm from "
            "those bodies' geoms",
            "# along the nominal motion: the bands at the shoulder and the hand where (8) has no",
            f"# solution by construction left out ({arm}-clutter keeps them).",
            f'name = "{name}"',
            f"description = \"{arm}: the paper's circle among 10 spheres and 10 boxes moving on "
            f'loops, kept {clear_distance * 100:g} cm from {" and ".join(clear_bodies)}"',
        ]
        del lines[6]  # the bundled scene's description
    out = ROOT / "scenarios" / f"{name}.toml"
    out.write_text("\n".join(lines))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("arms", nargs="*", default=["panda", "iiwa14"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--nearest", type=float, default=NEAREST, help="[m] along the motion")
    parser.add_argument("--clear-bodies", nargs="+", default=[], help="bodies kept clear of")
    parser.add_argument("--clear", type=float, default=0.09, help="[m] from those bodies")
    args = parser.parse_args()
    for arm in args.arms:
        print(make(arm, args.seed, args.nearest, tuple(args.clear_bodies), args.clear))


if __name__ == "__main__":
    main()
