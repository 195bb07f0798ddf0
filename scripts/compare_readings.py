"""Measure the three readings of b_hat (self, measured, nominal) on a scenario.

    python scripts/compare_readings.py [pa10-crossing] [--control-period 0.001 0.002]

Prints, per reading and control period: minimum ground-truth segment distance, contact steps,
maximum end-effector position error, largest command step and infeasible ticks.  The default
reading of ``ControllerConfig`` was chosen from this table (see docs/reproduction.md).
"""

from __future__ import annotations

import argparse
import dataclasses

from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="pa10-crossing")
    parser.add_argument("--control-period", type=float, nargs="+", default=[0.001, 0.002])
    args = parser.parse_args()
    base = load_scenario(args.scenario)
    print(
        f"{'reading':<10} {'dt [ms]':>7} {'min dist [mm]':>14} {'contacts':>9} "
        f"{'max pos err [mm]':>17} {'max step [rad/s]':>17} {'infeasible':>10}"
    )
    for period in args.control_period:
        for reading in ("self", "measured", "nominal"):
            ctrl = dataclasses.replace(base.controller, reading=reading, control_period=period)
            sc = dataclasses.replace(base, controller=ctrl)
            m = run(sc).metrics
            print(
                f"{reading:<10} {period * 1e3:>7.1f} "
                f"{min(m['min_distance_m'].values()) * 1e3:>14.1f} "
                f"{m['contact_steps']:>9d} {m['max_position_error_m'] * 1e3:>17.3f} "
                f"{m['max_joint_velocity_step_radps']:>17.4f} {m['infeasible_ticks']:>10d}"
            )


if __name__ == "__main__":
    main()
