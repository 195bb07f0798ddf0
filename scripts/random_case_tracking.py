"""Tracking, contacts and command steps over the campaign's random PA10 crossings.

    python scripts/random_case_tracking.py [--first 0] [--cases 60] [--base pa10-crossing]

Each seed is ``neuroavoid.campaign.cases.random_case`` (a random convex obstacle crossing the
arm's links while the hand follows the paper's circle), run with ``run()``.  Prints per seed
the largest hand error, the contact steps, the infeasible ticks and the largest change of the
command in one tick, then the summary: the median and worst of the per-case largest hand error
(over all cases and over those with infeasible ticks), the cases above 10 mm, the cases with a
contact, the infeasible ticks, the largest command step.
"""

from __future__ import annotations

import argparse

import numpy as np

from neuroavoid.campaign.cases import random_case
from neuroavoid.sim.runner import run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--first", type=int, default=0)
    parser.add_argument("--cases", type=int, default=60)
    parser.add_argument("--base", default="pa10-crossing")
    args = parser.parse_args()
    rows = []
    for seed in range(args.first, args.first + args.cases):
        result = run(random_case(seed, args.base))
        log = result.log
        err = float(np.linalg.norm(log["r_des"] - log["r"], axis=1).max())
        step = float(np.abs(np.diff(log["qdot_cmd"], axis=0)).max())
        infeasible = int(np.sum(log["status"] == 2))
        contacts = int(result.metrics["contact_steps"])
        rows.append((seed, err, contacts, infeasible, step))
        print(f"seed {seed:4d}: hand error {err * 1e3:7.1f} mm, contact steps {contacts:5d}, "
              f"infeasible ticks {infeasible:5d}, command step {step:.2f} rad/s")  # fmt: skip
    err = np.array([r[1] for r in rows]) * 1e3
    hit = np.array([r[3] > 0 for r in rows])
    print(f"{len(rows)} cases: hand error (largest per case) median {np.median(err):.1f} mm, "
          f"worst {err.max():.1f} mm; cases with infeasible ticks {hit.sum()}: median "
          f"{np.median(err[hit]) if hit.any() else float('nan'):.1f} mm; cases > 10 mm "
          f"{(err > 10).sum()}; cases with contacts {sum(r[2] > 0 for r in rows)}; infeasible "
          f"ticks {sum(r[3] for r in rows)}; largest command step "
          f"{max(r[4] for r in rows):.2f} rad/s")  # fmt: skip


if __name__ == "__main__":
    main()
