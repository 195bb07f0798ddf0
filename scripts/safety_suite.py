"""Randomised safety suite: pass / infeasible / fail counts over seeded random cases.

    python scripts/safety_suite.py [--cases 200] [--first-seed 0] [--arm pa10-crossing]
                                   [--shapes polytopes|curved] [--workers K] [--db FILE]

``--arm`` names the crossing scenario whose arm and settings the cases use: ``pa10-crossing``
(default), ``panda-crossing`` or ``iiwa14-crossing`` (the plug-in arms).  The cases run through
the campaign code (``neuroavoid campaign``): in parallel, each row kept in ``--db`` (a
temporary file by default), a rerun with the same ``--db`` skips the seeds already there.

See neuroavoid/campaign/cases.py for the cases and the classification.
"""

from __future__ import annotations

import argparse
import tempfile
from collections import Counter
from pathlib import Path

from neuroavoid.campaign.engine import CampaignSpec, campaign_rows, run_campaign


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--arm", default="pa10-crossing", help="base crossing scenario")
    parser.add_argument("--shapes", default="polytopes", choices=("polytopes", "curved"),
                        help="random polytopes, or spheres and capsules")  # fmt: skip
    parser.add_argument("--workers", type=int, help="local processes (default: all cores)")
    parser.add_argument("--db", help="SQLite file for the rows (default: a temporary one)")
    args = parser.parse_args()
    spec = CampaignSpec(args.arm, args.shapes)
    with tempfile.TemporaryDirectory() as tmp:
        db = args.db or str(Path(tmp) / "suite.db")
        result = run_campaign(spec, args.cases, db, workers=args.workers,
                              first_seed=args.first_seed, progress=True)  # fmt: skip
        rows = [r for r in campaign_rows(db, result.campaign)[1]
                if args.first_seed <= r["seed"] < args.first_seed + args.cases]  # fmt: skip
    counts: Counter[str] = Counter()
    for r in rows:
        counts[r["status"]] += 1
        clear = r["min_clearance_m"] * 1e3 if r["min_clearance_m"] is not None else float("nan")
        print(
            f"seed {r['seed']:4d}  {r['status']:<10} clearance {clear:7.1f} mm  "
            f"contacts {r['contact_steps'] or 0:5d}  infeasible ticks "
            f"{r['infeasible_ticks'] or 0:5d}  {r['reason']}"
        )
    print(
        f"cases {len(rows)}: pass {counts['pass']}, infeasible (flagged) "
        f"{counts['infeasible']}, unsafe (flagged) {counts['unsafe']}, "
        f"unavoidable (base hit) {counts['unavoidable']}, "
        f"blocked {counts['blocked']}, physics stopped {counts['physics']}, fail {counts['fail']}"
        f", error {counts['error']}  ({result.wall_s:.1f} s)"
    )


if __name__ == "__main__":
    main()
