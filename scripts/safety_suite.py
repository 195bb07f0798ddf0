"""Randomised safety suite: pass / infeasible / fail counts over seeded random cases.

    python scripts/safety_suite.py [--cases 200] [--first-seed 0] [--arm pa10-crossing]
                                   [--shapes polytopes|curved]

``--arm`` names the crossing scenario whose arm and settings the cases use: ``pa10-crossing``
(default), ``panda-crossing`` or ``iiwa14-crossing`` (the plug-in arms).

See neuroavoid/safety.py for the cases and the classification.
"""

from __future__ import annotations

import argparse
from collections import Counter

from neuroavoid.safety import run_case


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--arm", default="pa10-crossing", help="base crossing scenario")
    parser.add_argument("--shapes", default="polytopes", choices=("polytopes", "curved"),
                        help="random polytopes, or spheres and capsules")  # fmt: skip
    args = parser.parse_args()
    counts: Counter[str] = Counter()
    for seed in range(args.first_seed, args.first_seed + args.cases):
        case = run_case(seed, args.arm, args.shapes)
        counts[case.outcome] += 1
        print(
            f"seed {seed:4d}  {case.outcome:<10} clearance {case.min_clearance_m * 1e3:7.1f} mm  "
            f"contacts {case.contact_steps:5d}  infeasible ticks {case.infeasible_ticks:5d}  "
            f"{case.reason}",
            flush=True,
        )
    print(
        f"cases {args.cases}: pass {counts['pass']}, infeasible (flagged) "
        f"{counts['infeasible']}, unsafe (flagged) {counts['unsafe']}, "
        f"unavoidable (base hit) {counts['unavoidable']}, "
        f"blocked {counts['blocked']}, physics stopped {counts['physics']}, fail {counts['fail']}"
    )


if __name__ == "__main__":
    main()
