"""One acceleration limit for every joint against a datasheet's limit per joint: each scenario
run with ``max_joint_accel`` 50 (the default), 7.5 on every joint (a Franka arm's smallest)
and a Franka arm's per joint (libfranka: 15, 7.5, 10, 12.5, 15, 20, 20 rad/s^2).

    python scripts/accel_limits.py [SCENARIO ...]      (default: panda-clutter fr3-crossing)

Prints contact steps, the hand's largest error, infeasible and unsafe ticks, and each joint's
largest change of the command in one tick (in rad/s^2, i.e. divided by the control period).
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np

from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario

FRANKA = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)


def main(names: list[str]) -> None:
    for name in names:
        compare(name)


def compare(name: str) -> None:
    base = load_scenario(name)
    for label, a in (("50 (default)", 50.0), ("7.5 every joint", 7.5),
                     ("Franka per joint", FRANKA)):  # fmt: skip
        cfg = dataclasses.replace(base.controller, max_joint_accel=a)
        result = run(dataclasses.replace(base, controller=cfg))
        m, log = result.metrics, result.log
        steps = np.abs(np.diff(log["qdot_cmd"], axis=0)).max(axis=0) / cfg.control_period
        print(f"{name:14s} {label:17s} contacts {m['contact_steps']:4d}  hand "
              f"{m['max_position_error_m'] * 1e3:7.2f} mm  infeasible {m['infeasible_ticks']:5d} "
              f"unsafe {m['unsafe_ticks']:5d}  step per joint {np.round(steps, 2).tolist()} "
              "rad/s^2", flush=True)  # fmt: skip


if __name__ == "__main__":
    main(sys.argv[1:] or ["panda-clutter", "fr3-crossing"])
