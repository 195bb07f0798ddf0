"""mink in run()'s place: the same scenario, servos, physics and ground truth, mink's command.

    python scripts/mink_loop.py SCENARIO [--links geoms|capsules] [--duration S]

The scenario is built as ``run()`` builds it (the rewritten arm with velocity servos, the
obstacles as mocap bodies on their paths).  Every control period mink 1.3 (``solve_ik``, daqp,
damping 1e-3) gets the measured configuration and the task's target (``FrameTask`` on the end
effector, position only, ``position_cost`` 1), with ``ConfigurationLimit``, ``VelocityLimit``
(the servos' ctrlrange) and ``CollisionAvoidanceLimit`` over every (arm collision geom,
obstacle geom) pair with the scenario's ``d1`` as its minimum distance and ``d2`` as its
detection distance; the returned velocity is the servos' command, and MuJoCo steps the
physics (``neuroavoid.campaign.peers``, what ``neuroavoid campaign --controller mink`` runs).
The ground truth is run()'s: the smallest ``mj_geomDistance`` between every arm collision geom
(the fixed base's too) and every obstacle at every physics step.  The same scenario through
``run()`` is printed beside it (``--links``: the controller's link pieces).  Needs the ``bench``
extra.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from neuroavoid.campaign.peers import mink_case
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario


def mink_run(scenario) -> dict:
    """mink in run()'s place (neuroavoid.campaign.peers.mink_case), in this script's units."""
    row = mink_case(scenario)
    return {"contact_steps": row["contact_steps"], "clearance_mm": row["min_clearance_m"] * 1e3,
            "hand_error_mm": row["max_position_error_m"] * 1e3,
            "command_step": row["max_command_step_radps"],
            "tick_p50_us": row["tick_p50_us"],
            "infeasible_ticks": row["infeasible_ticks"]}  # fmt: skip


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
            "infeasible_ticks": m["infeasible_ticks"],
            "unsafe_ticks": m["unsafe_ticks"]}  # fmt: skip
    theirs = mink_run(sc)
    print(f"{sc.name} ({sc.duration:g} s, neuroavoid links={args.links})")
    # mink's infeasible ticks: those its problem had no solution (NoSolutionFound: the arm
    # stopped); it has no unsafe ticks (nan)
    for key in ("contact_steps", "clearance_mm", "hand_error_mm", "command_step", "tick_p50_us",
                "infeasible_ticks", "unsafe_ticks"):  # fmt: skip
        a, b = ours.get(key, float("nan")), theirs.get(key, float("nan"))
        print(f"  {key:18s} neuroavoid {a:10.3f}   mink {b:10.3f}")


if __name__ == "__main__":
    main()
