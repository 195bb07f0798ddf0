"""The cost of run()'s ground truth with and without its broad phase.

    python scripts/bench_truth.py [--duration S] [--repeat R] [N_BOXES | SCENARIO ...]
                                               (default: 10 s, 1 run; 5 20)

Scene: panda-crossing (the Menagerie Panda, mesh collision geoms, its tetrahedron crossing the
forearm) with N static boxes of 6 cm placed 15-45 cm from the arm's collision geoms (seeded),
or a bundled scenario by name (e.g. ``iiwa14-clutter``), for the scenario's own duration
unless --duration says otherwise.  Prints, per scene, the median and mean microseconds per
tick of the controller's tick (and its first tick, every pair's network run to its
equilibrium from a cold start), of the physics and of the ground truth (contact scan at every
physics step, segment distance and clearance per link and obstacle, self distances) with
``truth="full"`` (every query), ``"spheres"`` (pairs whose bounding spheres are beyond the
query's cap are not queried, nor far pairs that are not their link's nearest, see
``loop.truth_near``) and ``"broad"`` (the default: bounding boxes too); the
``mj_geomDistance`` calls per tick of each kind (range: the per-pair distances; contact: the
contact scan and the swept check; self) with ``"spheres"`` and ``"broad"``, counted over the
first 2 s by a wrapper around the function; whether the broad log agrees with the full one as
the broad phase promises (every other key bit for bit; the ranged distances as
``tests/reference_loop.py::assert_ranged`` holds them), the share of ranged distances left
out, and how many times real time the loop ran (the scene's simulated seconds over the loop's
wall time, the model's build left out).  With ``--repeat R`` (R >= 1) the loop with
``truth="broad"`` runs R times in all: its median, best and worst speed (this shared
machine's speed varies by up to 2x from one minute to the next).
"""

from __future__ import annotations

import ctypes
import dataclasses
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

from neuroavoid.arm.bodies import arm_collision_geoms
from neuroavoid.control import core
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


_DISTANCE = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int,
                             ctypes.c_int, ctypes.c_double, ctypes.c_void_p)  # fmt: skip


def queries(scenario, truth: str, seconds: float = 2.0) -> dict[str, float]:
    """mj_geomDistance calls per tick by kind over the scenario's first ``seconds``, counted
    by a wrapper that run()'s loop calls in the function's place (as the truth-calls test
    does): ``range`` (capped at 1 m or more: the per-pair distances), ``contact`` (capped
    below the self cap: the contact scan and the swept check) and ``self``."""
    real = _DISTANCE(core.mujoco_function("mj_geomDistance"))
    counts = {"range": 0, "contact": 0, "self": 0}

    @_DISTANCE
    def counted(m, d, g1, g2, distmax, fromto):
        kind = (
            "range" if distmax >= 1.0 else ("self" if distmax == loop.SELF_TRUTH_CAP else "contact")
        )
        counts[kind] += 1
        return real(m, d, g1, g2, distmax, fromto)

    lookup = core.mujoco_function
    core.mujoco_function = lambda _: ctypes.cast(counted, ctypes.c_void_p).value
    try:
        short = dataclasses.replace(scenario, duration=min(seconds, scenario.duration))
        run(short, truth)
    finally:
        core.mujoco_function = lookup
    ticks = round(short.duration / short.controller.control_period)
    return {k: v / ticks for k, v in counts.items()}


def scene(name: str, duration: float | None):
    """``name``: a number of boxes (bench's clutter scene) or a bundled scenario's name."""
    if name.isdigit():
        return f"panda-crossing + {int(name):2d} boxes", clutter(
            int(name), duration=duration or 10.0
        )
    sc = load_scenario(name)
    return name, (dataclasses.replace(sc, duration=duration) if duration else sc)


def main(names: list[str], duration: float | None, repeat: int = 1) -> None:
    for name in names:
        label, scenario = scene(name, duration)
        logs = {truth: run(scenario, truth) for truth in ("full", "spheres", "broad")}
        asked = {truth: queries(scenario, truth) for truth in ("spheres", "broad")}
        counted = ", ".join(f"{k} {asked['spheres'][k]:.1f} -> {asked['broad'][k]:.1f}"
                            for k in ("range", "contact", "self"))  # fmt: skip
        speeds = [scenario.duration / float(logs["broad"]["loop_s"])]
        speeds += [scenario.duration / float(run(scenario, "broad")["loop_s"])
                   for _ in range(repeat - 1)]  # fmt: skip
        speed = f"{speeds[0]:.1f}x" if repeat == 1 else (
            f"median {np.median(speeds):.1f}x ({min(speeds):.1f}-{max(speeds):.1f}x "
            f"over {repeat} runs)")  # fmt: skip
        same, out = agree(logs["full"], logs["broad"], loop.truth_near(scenario.controller))
        b = logs["broad"]
        tick, physics = (np.median(b[k]) * 1e6 for k in ("tick_s", "physics_s"))
        full, spheres, broad = (np.median(logs[t]["truth_s"]) * 1e6
                                for t in ("full", "spheres", "broad"))  # fmt: skip
        print(f"{label}, {scenario.duration:g} s: controller tick p50 {tick:4.0f} "
              f"us (mean {np.mean(b['tick_s']) * 1e6:.0f}, its first tick "
              f"{b['tick_s'][0] * 1e3:.0f} ms), physics {physics:3.0f} us; ground truth p50 "
              f"full {full:4.0f} us, spheres {spheres:4.0f} us, broad {broad:4.0f} us "
              f"({broad / full:.2f}x of full; mean {np.mean(b['truth_s']) * 1e6:.0f} us, "
              f"{out:.0%} of the ranged distances left out); queries per tick, spheres -> "
              f"broad: {counted}; broad as promised: {same}; the loop (truth broad) at {speed} "
              "real time")  # fmt: skip


def _options(args: list[str]) -> tuple[float | None, int, list[str]]:
    seconds, repeat = None, 1
    while args[:1] in (["--duration"], ["--repeat"]):
        if len(args) < 2:
            raise SystemExit(f"{args[0]} needs a value")
        try:
            if args[0] == "--duration":
                seconds = float(args[1])
            else:
                repeat = int(args[1])
        except ValueError:
            raise SystemExit(f"{args[0]} needs a number, got {args[1]!r}") from None
        args = args[2:]
    if repeat < 1 or (seconds is not None and not seconds > 0):
        raise SystemExit("--repeat must be at least 1 and --duration above 0")
    return seconds, repeat, args


if __name__ == "__main__":
    seconds, repeat, rest = _options(sys.argv[1:])
    main(rest or ["5", "20"], seconds, repeat)
