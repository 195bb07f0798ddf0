"""Per-tick cost of ``neuroavoid.Controller.step`` called from a plain Python loop, and of mink
on the same Panda scene, in one run.

    python scripts/bench_step.py [--ticks N] [--repeat R] [--no-mink]

Scenes:
- ``pa10``: the bundled PA10-7C with the paper's tetrahedron (3 link-obstacle pairs), the
  scenario ``pa10-crossing``'s task and obstacle path; the loop steps MuJoCo's physics (velocity
  servos).  ``pa10-sphere``: the same with a 5 cm sphere on the same path
  (``pa10-crossing-sphere``), avoided exactly (the GPNN projects onto the ball), and
  ``pa10-sphere-poly``: that sphere as a circumscribed polytope (``exact_shapes=False``, error
  <= 3 mm), the way curved obstacles were handled before.  The PA10 scenes run ``--pa10-ticks``
  ticks (default: the whole 10 s task, so that the obstacle crosses the arm); besides p50 and
  p99 over all ticks, "near p50" is over the ticks with escape rows (the obstacle within d2 of
  a link: the GPNN steps that pair and the IDNN has its rows), the costly part of the task;
  "gpnn us" is the compiled tick's own GPNN stage (mean per tick, timed inside the C tick).
- ``panda-1``, ``panda-5``, ``panda-20``, ``panda-50``: the Menagerie Panda with 1, 5, 20 and
  50 boxes, of which 1, 3, 3 and 4 near the arm and the others 0.4-1 m away
  (``scripts/bench_mink.py``'s scene, the same compiled model for both), following its 20 cm
  circle; both controllers' velocities are integrated kinematically (``mj_integratePos``), as
  mink does.  neuroavoid runs with surface distances, d1 = 0.03 m, d2 = 0.08 m (mink: minimum
  distance 0.03 m, detection distance 0.08 m).  "neuroavoid geoms" is the same with
  ``links="geoms"`` (one piece per collision geom, the geom itself; mink's collision pairs are
  those geoms too).

Only the controller call is timed (neuroavoid: ``step``, which includes ``mj_kinematics``;
mink: ``solve_ik`` + ``Configuration.integrate_inplace``).  The two run alternately, ``--repeat``
times each; the medians of the per-run p50 and p99 are printed.  mink and daqp are the optional
``bench`` extra (``pip install -e '.[bench]'``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import neuroavoid  # noqa: E402
from neuroavoid.sim.scenario import load_scenario  # noqa: E402


def _stats(times) -> tuple[float, float]:
    us = np.asarray(times) * 1e6
    return float(np.percentile(us, 50)), float(np.percentile(us, 99))


def pa10_times(n_ticks: int, scenario: str = "pa10-crossing", exact: bool = True) -> dict:
    sc = load_scenario(scenario)
    sim = neuroavoid.build_simulation(sc)
    model, data = sim.model, sim.data
    geom = model.geom(sim.obstacle_geoms[0]).name
    ctrl = neuroavoid.Controller(
        model, sim.arm.ee_site, [geom], sc.controller, links=sim.arm.links, exact_shapes=exact
    )
    near = np.zeros(n_ticks, dtype=bool)
    mujoco.mj_kinematics(model, data)
    r0 = data.site(sim.arm.ee_site).xpos.copy()
    h = model.opt.timestep
    times_t = np.arange(n_ticks) * h
    ref = sc.reference_table(r0, times_t)
    frames, _ = sim.obstacle_table(times_t)
    mocap = sim.mocap_ids[0]
    times = np.empty(n_ticks)
    rows = 0
    for k in range(n_ticks):
        data.mocap_pos[mocap] = frames[k, 0]
        tic = time.perf_counter()
        out = ctrl.step(data, ref[0][k], ref[1][k])
        times[k] = time.perf_counter() - tic
        near[k] = out.active_rows > 0
        ctrl.apply(data, out)
        mujoco.mj_step(model, data)
        rows = max(rows, out.active_rows)
    p50, p99 = _stats(times)
    near_p50 = _stats(times[near])[0] if near.any() else float("nan")
    gpnn_us = ctrl.context.stage_gpnn / n_ticks * 1e6  # the compiled GPNN stage, mean
    return {"p50_us": p50, "p99_us": p99, "near_p50_us": near_p50, "pairs": ctrl.n_pairs,
            "gpnn_us": gpnn_us,
            "max_rows": rows, "near_ticks": int(near.sum())}  # fmt: skip


def panda_times(n_obstacles: int, n_ticks: int, seed: int = 0, links: str = "capsules") -> dict:
    import bench_mink

    model, boxes = bench_mink.build_model(n_obstacles, seed)
    data = mujoco.MjData(model)
    data.qpos[:7] = bench_mink.INITIAL_Q
    mujoco.mj_kinematics(model, data)
    r0 = data.site(bench_mink.EE_SITE).xpos.copy()
    cfg = neuroavoid.ControllerConfig(distance="surface", d1=0.03, d2=0.08)
    ctrl = neuroavoid.Controller(
        model,
        bench_mink.EE_SITE,
        [f"{b}_geom" for b in boxes],
        cfg,
        links=links,
        velocity_limits=bench_mink.VELOCITY_LIMITS,
    )
    dt = bench_mink.DT
    times = np.empty(n_ticks)
    qvel = np.zeros(model.nv)
    dof = ctrl.arm.dof_adr
    worst = 0.0
    for k in range(n_ticks):
        t = k * dt
        target = bench_mink.circle(t, r0)
        vel = (bench_mink.circle(t + 1e-6, r0) - bench_mink.circle(t - 1e-6, r0)) / 2e-6
        tic = time.perf_counter()
        out = ctrl.step(data, target, vel)
        times[k] = time.perf_counter() - tic
        qvel[dof] = out.qdot
        mujoco.mj_integratePos(model, data.qpos, qvel, dt)
        data.time += dt
        worst = max(worst, float(np.linalg.norm(data.site(bench_mink.EE_SITE).xpos - target)))
    p50, p99 = _stats(times)
    return {"p50_us": p50, "p99_us": p99, "pairs": ctrl.n_pairs, "max_position_error_m": worst}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--pa10-ticks", type=int, default=10000)
    parser.add_argument("--no-mink", action="store_true")
    parser.add_argument("--obstacles", type=int, nargs="+", default=[1, 5, 20, 50])
    args = parser.parse_args()
    mink_ok = not args.no_mink
    if mink_ok:
        try:
            import bench_mink
            import mink  # noqa: F401
        except ImportError:
            print("mink not installed (pip install -e '.[bench]'): neuroavoid only")
            mink_ok = False
    runs: dict[str, list[dict]] = {}
    for _ in range(args.repeat):
        runs.setdefault("pa10 neuroavoid", []).append(pa10_times(args.pa10_ticks))
        sphere = "pa10-crossing-sphere"
        runs.setdefault("pa10-sphere neuroavoid", []).append(pa10_times(args.pa10_ticks, sphere))
        runs.setdefault("pa10-sphere-poly neuroavoid", []).append(
            pa10_times(args.pa10_ticks, sphere, exact=False)
        )
        for n in args.obstacles:
            runs.setdefault(f"panda-{n} neuroavoid", []).append(panda_times(n, args.ticks))
            runs.setdefault(f"panda-{n} neuroavoid geoms", []).append(
                panda_times(n, args.ticks, links="geoms")
            )
            if mink_ok:
                runs.setdefault(f"panda-{n} mink", []).append(
                    bench_mink.mink_step_times(n, args.ticks)
                )
    print(
        f"{'scene / controller':<28} {'pairs':>5} {'p50 us':>8} {'p99 us':>8} {'near p50':>9}"
        f" {'gpnn us':>8}"
    )
    medians, near = {}, {}
    for name, results in runs.items():
        p50 = float(np.median([r["p50_us"] for r in results]))
        p99 = float(np.median([r["p99_us"] for r in results]))
        pairs = results[0].get("pairs", results[0].get("n_pairs"))
        medians[name] = p50
        extra = ""
        if "near_p50_us" in results[0]:
            near[name] = float(np.median([r["near_p50_us"] for r in results]))
            gpnn_us = float(np.median([r["gpnn_us"] for r in results]))
            extra = f" {near[name]:>9.1f} {gpnn_us:>8.2f}"
        print(f"{name:<28} {pairs:>5} {p50:>8.1f} {p99:>8.1f}{extra}")
    tet = "pa10 neuroavoid"
    for other in ("pa10-sphere neuroavoid", "pa10-sphere-poly neuroavoid"):
        print(
            f"{other.split()[0]} / pa10 (tetrahedron): p50 {medians[other] / medians[tet]:.2f}, "
            f"near p50 {near[other] / near[tet]:.2f}"
        )
    for n in args.obstacles:
        if f"panda-{n} mink" in medians:
            for links in ("", " geoms"):
                ratio = medians[f"panda-{n} neuroavoid{links}"] / medians[f"panda-{n} mink"]
                print(f"panda-{n}: neuroavoid{links} p50 / mink p50 = {ratio:.2f}")


if __name__ == "__main__":
    main()
