"""GPNN in tracking mode with the paper's numbers: error of |OC| against MuJoCo over the motion.

The PA10 stands at theta(0); the paper's tetrahedron moves on its 0.3 m half circle (10 s) with the
frame origin at the shoulder, where it passes within a few centimetres of the upper arm and the
forearm.  Each 1 ms tick the GPNN (eps = 1e-4) is advanced by one control period from its carried
state, and |OC| is compared with mj_geomDistance (capsule radius added back).

    python scripts/gpnn_tracking.py [--duration 10] [--eps 1e-4] [--dt 1e-3]
"""

from __future__ import annotations

import argparse
import time

from neuroavoid.reference.tracking import gpnn_tracking_run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="[s]")
    parser.add_argument("--eps", type=float, default=1e-4, help="network time scale [s]")
    parser.add_argument("--dt", type=float, default=1e-3, help="control period [s]")
    args = parser.parse_args()
    start = time.perf_counter()
    run = gpnn_tracking_run(duration=args.duration, eps=args.eps, dt=args.dt)
    wall = time.perf_counter() - start
    print(f"ticks {len(run.time)}, eps {args.eps:g} s, dt {args.dt:g} s, wall {wall:.1f} s")
    for k, name in enumerate(run.link_names):
        err = run.gpnn_distance[:, k] - run.true_distance[:, k]
        print(
            f"{name:<10} min true |OC| {run.true_distance[:, k].min() * 1e3:7.2f} mm   "
            f"max |error| {abs(err).max() * 1e3:.4f} mm   (after first 10 ticks "
            f"{abs(err[10:]).max() * 1e3:.4f} mm)   max residual {run.residual[10:, k].max():.2e}"
        )


if __name__ == "__main__":
    main()
