"""Speed-up of a local campaign over one process, measured in one run.

    python scripts/campaign_speedup.py [--cases 60] [--workers 2] [--arm pa10-crossing]

Runs the same seeds twice into fresh databases: in this process, one case after another
(``workers = 0``), then on ``--workers`` local processes; prints both wall times, the rates
and the ratio, and checks that both give the same rows.
"""

from __future__ import annotations

import argparse
import sqlite3
import tempfile
from pathlib import Path

from neuroavoid.campaign.engine import CampaignSpec, run_campaign


def _rows(db: Path) -> list[tuple]:
    con = sqlite3.connect(str(db))
    rows = con.execute("SELECT seed, status, min_clearance_m FROM cases ORDER BY seed").fetchall()
    con.close()
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=60)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--arm", default="pa10-crossing")
    args = parser.parse_args()
    spec = CampaignSpec(args.arm)
    with tempfile.TemporaryDirectory() as tmp:
        one = run_campaign(spec, args.cases, Path(tmp) / "one.db", workers=0)
        many = run_campaign(spec, args.cases, Path(tmp) / "many.db", workers=args.workers)
        same = _rows(Path(tmp) / "one.db") == _rows(Path(tmp) / "many.db")
    print(f"{args.cases} cases of {args.arm}")
    print(f"one process        {one.wall_s:7.1f} s  {one.rate:.2f} cases/s")
    print(f"{args.workers} worker processes {many.wall_s:7.1f} s  {many.rate:.2f} cases/s")
    print(f"speed-up           {one.wall_s / many.wall_s:.2f}x   same rows: {same}")


if __name__ == "__main__":
    main()
