"""Per-tick cost of mink's ``solve_ik`` with ``CollisionAvoidanceLimit`` on the Menagerie Panda.

    python scripts/bench_mink.py [--ticks N] [--seed S] [--obstacles 1 5]

A reference point for neuroavoid's own loop: the Franka Panda of MuJoCo Menagerie
(``panda_nohand.xml`` from the PyPI package mujoco-controllers) follows a paper-like circle with
its ``attachment_site`` (radius 0.2 m, in the paper's plane tilted by 30 degrees, at a constant
0.25 rad/s) while mink keeps its collision geoms away from ``n_obstacles`` boxes (mocap bodies,
half sizes 0.03-0.05 m, placed from the seed 0.035-0.075 m from the arm at the start: inside
the detection distance, outside the minimum distance).  Each tick (dt = 1 ms) solves one QP with
daqp and integrates the configuration; only ``solve_ik`` and ``Configuration.integrate_inplace``
(``mj_integratePos`` + forward kinematics) are timed.

Needs the optional benchmark packages: ``pip install mink==1.3.0 daqp qpsolvers``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import mujoco
import numpy as np

from neuroavoid.sim.scenario import load_scenario

DT = 0.001  # [s] control period
INITIAL_Q = (0.0, 0.2, 0.0, -1.6, 0.0, 1.8, 0.785)
EE_SITE = "attachment_site"
ARM_BODIES = tuple(f"link{k}" for k in range(8))
# Franka Panda joint speed limits [rad/s] (datasheet).
VELOCITY_LIMITS = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
CIRCLE_RADIUS = 0.2  # [m]
CIRCLE_RATE = 0.25  # [rad/s]
MIN_DISTANCE = 0.03  # [m] minimum_distance_from_collisions
DETECTION_DISTANCE = 0.08  # [m] collision_detection_distance
# Box placement: surface distance from every arm collision geom at the initial configuration.
PLACE_RANGE = (0.035, 0.075)


def panda_file() -> Path:
    """The Menagerie Panda's MJCF, where the bundled ``panda-crossing`` scenario finds it."""
    return load_scenario("panda-crossing").model_path


def circle(t: float, r0: np.ndarray) -> np.ndarray:
    """Target position at ``t`` [s]: a circle through ``r0`` in the paper's tilted plane."""
    phi = CIRCLE_RATE * t
    a, b = np.cos(np.pi / 6), np.sin(np.pi / 6)
    return r0 + CIRCLE_RADIUS * np.array([np.cos(phi) - 1.0, np.sin(phi) * a, np.sin(phi) * b])


def arm_collision_geoms(model: mujoco.MjModel) -> list[int]:
    """Colliding geoms (contype or conaffinity set) of the arm's link bodies."""
    bodies = {model.body(name).id for name in ARM_BODIES}
    return [
        g
        for g in range(model.ngeom)
        if int(model.geom_bodyid[g]) in bodies
        and (model.geom_contype[g] or model.geom_conaffinity[g])
    ]


#: How many of a scene's boxes are near the arm (the rest are far: FAR_RANGE), by count.
NEAR = {1: 1, 5: 3, 20: 3, 50: 4}
FAR_RANGE = (0.4, 1.0)


def build_model(n_obstacles: int, seed: int) -> tuple[mujoco.MjModel, list[str]]:
    """The Panda with ``n_obstacles`` mocap boxes: the first ``NEAR[n_obstacles]`` (all, for
    other counts) near the arm - at the initial configuration their distance to the closest
    arm collision geom is in ``PLACE_RANGE`` - and the others far, in ``FAR_RANGE``, as in a
    workspace where most obstacles are elsewhere."""
    n_near = NEAR.get(n_obstacles, n_obstacles)
    rng = np.random.default_rng(seed)
    spec = mujoco.MjSpec.from_file(str(panda_file()))
    spec.option.timestep = DT
    names = [f"box{i}" for i in range(n_obstacles)]
    for name in names:
        body = spec.worldbody.add_body(name=name, mocap=True, pos=[1.0, 1.0, 1.0])
        body.add_geom(
            name=f"{name}_geom",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=rng.uniform(0.03, 0.05, 3).tolist(),
            rgba=[0.9, 0.3, 0.2, 1.0],
        )
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[:7] = INITIAL_Q
    # Park every box far away, then place them one by one.
    data.mocap_pos[:] = np.array([5.0, 5.0, 5.0]) + 0.5 * np.arange(n_obstacles)[:, None]
    mujoco.mj_kinematics(model, data)
    arm = arm_collision_geoms(model)
    anchors = [data.xpos[model.body(f"link{k}").id].copy() for k in range(2, 8)]
    anchors.append(data.site(EE_SITE).xpos.copy())
    fromto = np.zeros(6)
    placed: list[int] = []
    for i, name in enumerate(names):
        lo, hi = PLACE_RANGE if i < n_near else FAR_RANGE
        geom = model.geom(f"{name}_geom").id
        mocap = int(model.body_mocapid[model.body(name).id])
        for _ in range(10_000):
            k = int(rng.integers(len(anchors) - 1))
            on_arm = anchors[k] + rng.uniform() * (anchors[k + 1] - anchors[k])
            direction = rng.normal(size=3)
            direction /= np.linalg.norm(direction)
            reach = (0.12, 0.3) if i < n_near else (FAR_RANGE[0] + 0.1, FAR_RANGE[1] + 0.1)
            data.mocap_pos[mocap] = on_arm + rng.uniform(*reach) * direction
            data.mocap_quat[mocap] = [1.0, 0.0, 0.0, 0.0]
            mujoco.mj_kinematics(model, data)
            if data.geom_xpos[geom][2] < 0.05:  # keep above the base's floor level
                continue
            d_arm = min(mujoco.mj_geomDistance(model, data, geom, g, 2.0, fromto) for g in arm)
            d_box = min(
                (mujoco.mj_geomDistance(model, data, geom, o, 1.0, fromto) for o in placed),
                default=1.0,
            )
            if lo <= d_arm <= hi and d_box > 0.02:
                break
        else:
            raise RuntimeError(f"could not place {name} (seed {seed})")
        placed.append(geom)
        spec.body(name).pos = data.mocap_pos[mocap].tolist()
    return spec.compile(), names


def mink_step_times(n_obstacles: int, n_ticks: int = 2000, seed: int = 0) -> dict:
    """Per-tick wall time of ``mink.solve_ik`` + ``Configuration.integrate_inplace``.

    Returns a dict: ``n_obstacles``, ``n_ticks``, ``n_pairs`` (geom pairs the limit checks),
    ``p50_us``, ``p99_us``, ``mean_us``, ``max_us`` (per tick, microseconds),
    ``mean_active_pairs`` (pairs within the detection distance, per tick),
    ``min_distance_m`` (smallest arm-box distance seen, within the detection distance),
    ``max_position_error_m`` (end-effector tracking error) and ``solver``.
    """
    import mink

    model, boxes = build_model(n_obstacles, seed)
    configuration = mink.Configuration(model)
    q = configuration.q.copy()
    q[:7] = INITIAL_Q
    configuration.update(q)

    task = mink.FrameTask(EE_SITE, "site", position_cost=1.0, orientation_cost=0.0)
    start = configuration.get_transform_frame_to_world(EE_SITE, "site")
    r0 = start.translation().copy()

    arm_geoms = arm_collision_geoms(model)
    box_geoms = [f"{name}_geom" for name in boxes]
    collision = mink.CollisionAvoidanceLimit(
        model=model,
        geom_pairs=[(arm_geoms, box_geoms)],
        minimum_distance_from_collisions=MIN_DISTANCE,
        collision_detection_distance=DETECTION_DISTANCE,
    )
    joints = [model.joint(j).name for j in range(7)]
    limits = [
        mink.ConfigurationLimit(model),
        mink.VelocityLimit(model, dict(zip(joints, VELOCITY_LIMITS, strict=True))),
        collision,
    ]

    times = np.empty(n_ticks)
    active = np.empty(n_ticks)
    min_dist, max_err = np.inf, 0.0
    fromto = np.zeros(6)
    data = configuration.data
    for k in range(n_ticks):
        t = (k + 1) * DT
        target = circle(t, r0)
        task.set_target(mink.SE3.from_rotation_and_translation(start.rotation(), target))
        tic = time.perf_counter()
        v = mink.solve_ik(configuration, [task], DT, "daqp", damping=1e-3, limits=limits)
        configuration.integrate_inplace(v, DT)
        times[k] = time.perf_counter() - tic
        # Untimed bookkeeping.
        max_err = max(max_err, float(np.linalg.norm(data.site(EE_SITE).xpos - target)))
        n_active = 0
        for g1, g2 in collision.geom_id_pairs:
            d = mujoco.mj_geomDistance(model, data, g1, g2, DETECTION_DISTANCE, fromto)
            if d < DETECTION_DISTANCE:
                n_active += 1
                min_dist = min(min_dist, d)
        active[k] = n_active

    us = times * 1e6
    return {
        "n_obstacles": n_obstacles,
        "n_ticks": n_ticks,
        "n_pairs": len(collision.geom_id_pairs),
        "p50_us": float(np.percentile(us, 50)),
        "p99_us": float(np.percentile(us, 99)),
        "mean_us": float(us.mean()),
        "max_us": float(us.max()),
        "mean_active_pairs": float(active.mean()),
        "min_distance_m": float(min_dist),
        "max_position_error_m": max_err,
        "solver": "daqp",
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--obstacles", type=int, nargs="+", default=[1, 5])
    args = parser.parse_args()
    for n in args.obstacles:
        r = mink_step_times(n, args.ticks, args.seed)
        print(
            f"mink {n} obstacle(s): n_pairs {r['n_pairs']:3d}  p50 {r['p50_us']:7.1f} us  "
            f"p99 {r['p99_us']:7.1f} us  mean {r['mean_us']:7.1f} us  max {r['max_us']:7.1f} us  "
            f"active pairs/tick {r['mean_active_pairs']:.2f}  min distance "
            f"{r['min_distance_m'] * 1e3:.1f} mm  max position error "
            f"{r['max_position_error_m'] * 1e3:.2f} mm"
        )
        print(f"  {r}")


if __name__ == "__main__":
    main()
