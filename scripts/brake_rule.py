"""Do the escape rows act early enough for the acceleration limit?  (neuroavoid.sim.brake)

    python scripts/brake_rule.py [SCENARIO ...] [--accel A ...] [--duration S]

Runs each scenario (default: pa10-crossing, panda-clutter, iiwa14-clutter) with a full log at
each ``max_joint_accel`` given (default: the scenario's own) and prints, from the log: the
escape rows, how many ticks had a row out of reach of the acceleration window around the last
command (the exact test, row by row), how many of those were flagged unsafe, the unsafe and
infeasible ticks, the smallest lever ||l||_1 of the rows and the fastest closing speed the
rule lets that lever brake (``band_speed``), contacts and the hand's largest error.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import warnings

import numpy as np

from neuroavoid.control.config import accel_limits
from neuroavoid.control.modes import StatusCode
from neuroavoid.sim.brake import MET, band_speed, rows_within_reach
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("scenarios", nargs="*", default=["pa10-crossing", "panda-clutter",
                                                        "iiwa14-clutter"])  # fmt: skip
    parser.add_argument("--accel", type=float, nargs="*", default=[None])
    parser.add_argument("--duration", type=float, default=None)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    for name in args.scenarios:
        for accel in args.accel:
            sc = load_scenario(name)
            cfg = sc.controller
            if accel is not None:
                cfg = dataclasses.replace(cfg, max_joint_accel=accel)
            sc = dataclasses.replace(sc, controller=cfg, duration=args.duration or sc.duration)
            start = time.perf_counter()
            res = run(sc, log="full")
            wall = time.perf_counter() - start
            limits = accel_limits(cfg, res.simulation.arm.joint_names)  # one per joint
            a = float(limits.min())  # the rule's estimate with the smallest (a list: per joint)
            ticks, margin, lever = rows_within_reach(res.log, limits * cfg.control_period)
            status = res.log["status"]
            out = np.unique(ticks[margin < -MET])
            unsafe = status == StatusCode.UNSAFE
            smallest = float(lever.min()) if lever.size else float("nan")
            speed = band_speed(a, smallest, cfg.d1, cfg.d2) if lever.size else float("nan")
            m = res.metrics
            print(
                f"{name:16s} a_max {a:g} rad/s^2: {ticks.size} rows, ticks with a row out of "
                f"reach {out.size} (unsafe {int(unsafe[out].sum())}), unsafe {int(unsafe.sum())}, "
                f"infeasible {int((status == StatusCode.INFEASIBLE).sum())}; smallest lever "
                f"{smallest * 1e3:.1f} mm (brakes {speed:.3f} m/s); contacts "
                f"{m['contact_steps']}, hand {m['max_position_error_m'] * 1e3:.2f} mm, step "
                f"{m['max_joint_velocity_step_radps']:.4f} rad/s ({wall:.0f} s)"
            )


if __name__ == "__main__":
    main()
