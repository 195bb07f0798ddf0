"""Real-time factor and per-tick breakdown of a scenario run (no video).

    python scripts/bench.py [pa10-paper] [--duration 10]

The breakdown is measured inside the run: kinematics (mj_kinematics + mj_comPos, J_e, segments),
GPNN (polytope transforms, problem set-up, Euler steps), escape rows (point Jacobians, b),
IDNN (set-up, Euler steps, residual check), ground truth and logging (mj_geomDistance per pair
and the log arrays), physics (mj_step and the contact scan).  The real-time factor is simulated
time over the loop's wall time.  Run with NEUROAVOID_KERNELS=numpy to time the numpy loops.
"""

from __future__ import annotations

import argparse
import dataclasses

from neuroavoid._backend import kernels
from neuroavoid.runner import run
from neuroavoid.scenario import load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="pa10-paper")
    parser.add_argument("--duration", type=float, default=10.0, help="[s]")
    args = parser.parse_args()
    sc = dataclasses.replace(load_scenario(args.scenario), duration=args.duration)
    res = run(sc)
    m = res.metrics
    stages = m["stage_us_per_tick"]
    total = sum(stages.values())
    print(f"scenario {sc.name}, {m['duration_s']:.1f} s simulated, kernels: "
          f"{'C' if kernels() else 'numpy'}")  # fmt: skip
    print(f"{'stage':<14} {'us/tick':>9} {'share':>7}")
    for name, us in stages.items():
        print(f"{name:<14} {us:>9.1f} {us / total * 100:>6.1f}%")
    print(f"{'total':<14} {total:>9.1f}")
    tick = m["controller_tick_us"]
    print(
        f"controller tick: mean {tick['mean']:.0f} us, p50 {tick['p50']:.0f}, p99 {tick['p99']:.0f}"
    )
    print(f"real-time factor: {m['real_time_factor']:.2f} (simulated time / loop wall time)")


if __name__ == "__main__":
    main()
