"""Tick cost with many obstacles: the PA10 with 20 moving spheres, and a 7-link arm with mixed
obstacles (spheres, capsules, boxes, a 200-facet mesh) and self-collision on, 1 to 50 of
them, a few crossing the arm and the rest far; a scaling plot.

    python scripts/bench_many.py [--counts 1 5 10 20 35 50] [--duration 10] [--arm panda-crossing]
                                 [--plot docs/img/scaling.png]

Every run is ``neuroavoid.run`` (compiled tick, MuJoCo physics, ground truth); printed per
run: controller tick p50 / p99 [µs], contact steps (obstacle and self), the largest
end-effector position error [mm] and the infeasible ticks.  The crossing obstacles are the
safety suite's seeded cases (a straight path through a random point of a random link at a
random time, at 0.03-0.1 m/s; seeds the arm avoids keeping its task, ``CROSSING``); the far
ones move on lines 1.2-2 m from the arm's base.  Self-collision: every non-adjacent pair of
links, with self_d1 = 0.01 m and self_d2 = 0.03 m: the Panda's wrist pieces (link5_*) come
within 21.8 mm of link7 on the task (their capsules nearly touch by design), and the default
self_d2 = 0.06 m made their rows conflict with the task (panda-crossing without obstacles:
275 infeasible ticks, 3.2 mm error; with these thresholds 0 and 0.063 mm).
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
from pathlib import Path

import numpy as np

from neuroavoid.campaign.cases import random_case
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import ObstacleSpec, load_scenario

SHAPES = ("sphere", "capsule", "box", "mesh")


def _mesh(folder: Path) -> str:
    """A 200-facet convex mesh (the hull of 102 points on a 4 cm ball)."""
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(5)
    p = rng.normal(size=(102, 3))
    p = p / np.linalg.norm(p, axis=1)[:, None] * 0.04
    hull = ConvexHull(p)
    lines = [f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in p]
    for s in hull.simplices:
        a, b, c = p[s]
        s = s if np.cross(b - a, c - a) @ a > 0 else s[[0, 2, 1]]
        lines.append(f"f {s[0] + 1} {s[1] + 1} {s[2] + 1}")
    path = folder / "blob200.obj"
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def _shape(kind: str, rng, mesh: str) -> dict:
    if kind == "sphere":
        return {"shape": "sphere", "size": (float(rng.uniform(0.03, 0.05)),)}
    if kind == "capsule":
        q = rng.normal(size=4)
        return {"shape": "capsule", "size": (float(rng.uniform(0.02, 0.03)),
                float(rng.uniform(0.03, 0.06))), "quat": tuple(q / np.linalg.norm(q))}  # fmt: skip
    if kind == "box":
        return {"shape": "box", "size": tuple(float(x) for x in rng.uniform(0.02, 0.04, 3))}
    return {"shape": "mesh", "mesh": mesh}


#: Safety-suite seeds whose single obstacle the arm avoids with the task kept (campaign rows:
#: pass, no infeasible tick, position error < 1 mm): the crossing obstacles of the scenes.
CROSSING = {"pa10-crossing": (0, 3, 4), "panda-crossing": (0, 7, 8)}


def scene(base: str, n: int, n_near: int, shapes, mesh: str, seed: int = 0, self_on=False):
    """``n`` obstacles: ``n_near`` crossing the arm (safety-suite paths), the rest far."""
    rng = np.random.default_rng(seed)
    sc = load_scenario(base)
    obstacles = []
    for i in range(n):
        kind = shapes[i % len(shapes)]
        extra = _shape(kind, rng, mesh)
        if i < n_near:
            path = random_case(CROSSING[base][i], base).obstacles[0]
            ob = ObstacleSpec(f"ob{i}", origin=path.origin, path="line",
                              velocity=path.velocity, **extra)  # fmt: skip
        else:
            angle, radius = rng.uniform(0, 2 * np.pi), rng.uniform(1.2, 2.0)
            start = (radius * np.cos(angle), radius * np.sin(angle), rng.uniform(0.2, 1.0))
            v = rng.normal(size=3) * [0.05, 0.05, 0.0]
            ob = ObstacleSpec(f"ob{i}", origin=start, path="line", velocity=tuple(v), **extra)
        obstacles.append(ob)
    cfg = sc.controller
    if self_on:  # every non-adjacent pair; thresholds below the wrist's built-in 21.8 mm
        cfg = dataclasses.replace(cfg, self_collision=True, self_d1=0.01, self_d2=0.03)
    return dataclasses.replace(sc, name=f"{base}-{n}", obstacles=tuple(obstacles), controller=cfg)


def measure(sc, duration: float) -> dict:
    res = run(dataclasses.replace(sc, duration=duration))
    m = res.metrics
    return {
        "p50": m["controller_tick_us"]["p50"],
        "p99": m["controller_tick_us"]["p99"],
        "contacts": m["contact_steps"] + m.get("self_contact_steps", 0),
        "pos_err_mm": m["max_position_error_m"] * 1e3,
        "infeasible": m["infeasible_ticks"] + m["unsafe_ticks"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[1, 5, 10, 20, 35, 50])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--arm", default="panda-crossing", choices=sorted(CROSSING))
    parser.add_argument("--plot", help="PNG of tick p50 against the number of obstacles")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        mesh = _mesh(Path(tmp))
        pa10 = measure(scene("pa10-crossing", 20, 3, ("sphere",), mesh), args.duration)
        print(f"pa10, 20 spheres (3 crossing)   p50 {pa10['p50']:7.1f} us  p99 {pa10['p99']:7.1f}"
              f"  contacts {pa10['contacts']}  pos err {pa10['pos_err_mm']:.3f} mm  "
              f"infeasible {pa10['infeasible']}")  # fmt: skip
        rows = {}
        for label, near in (("3 crossing, rest far", 3), ("all far", 0)):
            for n in args.counts:
                sc = scene(args.arm, n, min(near, n), SHAPES, mesh, self_on=True)
                r = measure(sc, args.duration)
                rows[(label, n)] = r
                print(f"{args.arm} {n:3d} mixed, {label:<20} self on  p50 {r['p50']:7.1f} us  "
                      f"p99 {r['p99']:8.1f}  contacts {r['contacts']}  pos err "
                      f"{r['pos_err_mm']:.3f} mm  infeasible {r['infeasible']}",
                      flush=True)  # fmt: skip
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        for label in ("3 crossing, rest far", "all far"):
            ax.plot(args.counts, [rows[(label, n)]["p50"] for n in args.counts], "o-",
                    label=label)  # fmt: skip
        ax.set_xlabel("obstacles (spheres, capsules, boxes, a 200-facet mesh)")
        ax.set_ylabel("controller tick p50 [µs]")
        ax.set_title(f"{args.arm}, self-collision on")
        ax.legend()
        fig.tight_layout()
        fig.savefig(args.plot, dpi=110)
        print(f"plot: {args.plot}")


if __name__ == "__main__":
    main()
