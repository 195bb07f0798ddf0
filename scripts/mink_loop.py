"""mink in run()'s place: the same scenario, servos, physics and ground truth, mink's command.

    python scripts/mink_loop.py SCENARIO [--links geoms|capsules] [--duration S]

The scenario is built as ``run()`` builds it (the rewritten arm with velocity servos, the
obstacles as mocap bodies on their paths).  Every control period mink 1.3 (``solve_ik``, daqp,
damping 1e-3) gets the measured configuration and the task's target (``FrameTask`` on the end
effector, position only, ``position_cost`` 1), with ``ConfigurationLimit``, ``VelocityLimit``
(the servos' ctrlrange) and ``CollisionAvoidanceLimit`` over every (arm collision geom,
obstacle geom) pair with the scenario's ``d1`` as its minimum distance and ``d2`` as its
detection distance; the returned velocity is the servos' command, and MuJoCo steps the
physics.  The ground truth is run()'s: the smallest ``mj_geomDistance`` between every arm
collision geom and every obstacle at every physics step.  The same scenario through ``run()``
is printed beside it (``--links``: the controller's link pieces).  Needs the ``bench`` extra.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import mujoco
import numpy as np

from neuroavoid.sim.build import build_simulation
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario


def mink_run(scenario) -> dict:
    import mink

    sim = build_simulation(scenario)
    model, data, arm = sim.model, sim.data, sim.arm
    cfg = scenario.controller
    substeps = int(round(cfg.control_period / model.opt.timestep))
    arm_geoms = sorted({g for gs in sim.link_collision for g in gs})
    configuration = mink.Configuration(model)
    task = mink.FrameTask(arm.ee_site, "site", position_cost=1.0, orientation_cost=0.0)
    collision = mink.CollisionAvoidanceLimit(
        model=model, geom_pairs=[(arm_geoms, list(sim.obstacle_geoms))],
        minimum_distance_from_collisions=cfg.d1, collision_detection_distance=cfg.d2,
    )  # fmt: skip
    limits = dict(zip(arm.joint_names, sim.controller.velocity_limits, strict=True))
    limits_all = [mink.ConfigurationLimit(model), mink.VelocityLimit(model, limits), collision]
    mujoco.mj_forward(model, data)
    r0 = data.site(arm.ee_site).xpos.copy()
    reference = scenario.reference(r0)
    n_ticks = int(round(scenario.duration / cfg.control_period))
    actuators = sim.controller.actuators
    errors, steps, ticks, clearance, contact_steps = [], [], [], np.inf, 0
    last = np.zeros(arm.n)
    for k in range(n_ticks):
        t = k * cfg.control_period
        target = np.asarray(reference(t + cfg.control_period)[0], dtype=float)
        configuration.update(data.qpos.copy())
        rot = configuration.get_transform_frame_to_world(arm.ee_site, "site").rotation()
        task.set_target(mink.SE3.from_rotation_and_translation(rot, target))
        tic = time.perf_counter()
        v = mink.solve_ik(configuration, [task], cfg.control_period, "daqp", damping=1e-3,
                          limits=limits_all)  # fmt: skip
        ticks.append(time.perf_counter() - tic)
        qdot = v[arm.dof_adr]
        data.ctrl[actuators] = qdot
        steps.append(float(np.abs(qdot - last).max()))
        last = qdot
        pos, _ = sim.obstacle_state(t)
        for j, m in enumerate(sim.mocap_ids):
            if m >= 0:
                data.mocap_pos[m] = pos[j]
        for _ in range(substeps):
            mujoco.mj_step(model, data)
            d = min(mujoco.mj_geomDistance(model, data, a, o, 0.5, None)
                    for a in arm_geoms for o in sim.obstacle_geoms)  # fmt: skip
            clearance = min(clearance, d)
            contact_steps += int(d < 0)
        errors.append(float(np.linalg.norm(data.site(arm.ee_site).xpos - target)))
    return {"contact_steps": contact_steps, "clearance_mm": clearance * 1e3,
            "hand_error_mm": max(errors) * 1e3, "command_step": max(steps),
            "tick_p50_us": float(np.median(ticks)) * 1e6}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("--links", default="geoms", choices=("geoms", "capsules"))
    parser.add_argument("--duration", type=float)
    args = parser.parse_args()
    sc = load_scenario(args.scenario)
    if args.duration:
        sc = replace(sc, duration=args.duration)
    sc = replace(sc, links=args.links)
    res = run(sc)
    log, m = res.log, res.metrics
    ours = {"contact_steps": m["contact_steps"],
            "clearance_mm": float(np.nanmin(log["clearance"])) * 1e3,
            "hand_error_mm": float(np.linalg.norm(log["r_des"] - log["r"], axis=1).max()) * 1e3,
            "command_step": float(np.abs(np.diff(log["qdot_cmd"], axis=0)).max()),
            "tick_p50_us": m["controller_tick_us"]["p50"],
            "infeasible_ticks": m["infeasible_ticks"]}  # fmt: skip
    theirs = mink_run(sc)
    print(f"{sc.name} ({sc.duration:g} s, neuroavoid links={args.links})")
    for key in ("contact_steps", "clearance_mm", "hand_error_mm", "command_step", "tick_p50_us",
                "infeasible_ticks"):  # fmt: skip
        a, b = ours.get(key, float("nan")), theirs.get(key, float("nan"))
        print(f"  {key:18s} neuroavoid {a:10.3f}   mink {b:10.3f}")


if __name__ == "__main__":
    main()
