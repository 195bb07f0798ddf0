"""Carry mink's rows from a campaign of an earlier id to the one the code now defines, where
they are provably the same cases and the same loop.

    python scripts/adopt_mink_rows.py DB OLD_ID [--replay N]

mink's campaign id now follows neuroavoid's whole configuration (its cases are aimed at the
arm's motion without obstacles, which neuroavoid computes), so a default changed in
neuroavoid gives mink a new id even where its cases did not move.  A row of ``OLD_ID`` is
copied to the new id only where:

- ``OLD_ID`` is the id mink's earlier definition gives this spec under this code: the same
  scenario text, shapes, speeds, package version, case generator, ``d1``, ``d2``, control
  period (what mink's loop reads) and mink/daqp/qpsolvers versions (else nothing is copied);
- this code draws, for the row's seed, exactly the case the row stores (``params``, every
  float; :func:`neuroavoid.campaign.cases.case_params`).

Before anything is written, ``N`` of those rows (default 3, spread over the seeds) are run
again with this code and must agree with the stored row in every field but the times; one
that does not stops the script.  Rows whose case moved are left out (and counted): the
campaign runs them again.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sqlite3
import sys

from neuroavoid.campaign.cases import case_params, random_case
from neuroavoid.campaign.db import CASE_COLUMNS, connect, insert, register
from neuroavoid.campaign.peers import mink_case
from neuroavoid.campaign.spec import CampaignSpec

#: Fields of the stored row that the replay's mink_case gives (the rest is the case's own).
COMPARED = (
    "status", "reason", "first_contact_t", "first_contact_link", "first_contact_obstacle",
    "min_clearance_m", "max_position_error_m", "infeasible_ticks", "contact_steps",
    "max_command_step_radps",
)  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("db")
    ap.add_argument("old_id")
    ap.add_argument("--replay", type=int, default=3)
    args = ap.parse_args(argv)
    if args.replay < 1:
        sys.exit(f"--replay {args.replay}: give 1 or more (the replays are the check)")
    con = sqlite3.connect(args.db)
    con.row_factory = sqlite3.Row
    old = con.execute("SELECT * FROM campaigns WHERE id = ?", (args.old_id,)).fetchone()
    if old is None:
        sys.exit(f"no campaign {args.old_id} in {args.db}")
    old = dict(old)
    spec = CampaignSpec(
        old["scenario"], old["shapes"], (old["speed_lo"], old["speed_hi"]), controller="mink"
    )
    new_id = spec.campaign_id()

    # The id that mink's earlier definition (d1, d2, the period and the versions; see
    # CampaignSpec.controller_key) gives this spec under this code: equal to OLD_ID only where
    # the scenario text, shapes, speeds, package version, case generator, what mink's loop
    # reads and mink's versions are all the same.
    key_now = json.loads(spec.controller_key())
    config = dict(key_now[0])
    earlier = json.dumps([[config[k] for k in ("d1", "d2", "control_period")], *key_now[1:]])
    digest = hashlib.sha256(earlier.encode()).hexdigest()[:16]
    if spec.campaign_id(digest) != args.old_id:
        sys.exit(f"{args.old_id} is not mink's campaign of this spec under the earlier id: its "
                 "scenario, settings, versions or generator differ; nothing copied")  # fmt: skip
    if new_id == args.old_id:
        sys.exit(f"{args.old_id} is already the id this code defines")
    rows = [dict(r) for r in con.execute(
        "SELECT * FROM cases WHERE campaign = ? AND status != 'error' ORDER BY seed",
        (args.old_id,))]  # fmt: skip
    kept = []
    for row in rows:
        case = random_case(row["seed"], spec.scenario, spec.shapes, spec.speed, spec.text)
        if case_params(case) == row["params"]:
            kept.append((row, case))
    print(f"{args.old_id} -> {new_id}: {len(kept)} of {len(rows)} rows draw the same case")
    step = max(1, len(kept) // args.replay)
    for row, case in kept[::step][: args.replay]:
        again = mink_case(case)
        diff = {k: (row[k], again.get(k)) for k in COMPARED if row[k] != again.get(k)}
        print(f"  seed {row['seed']} replayed: {'the same row' if not diff else diff}")
        if diff:
            sys.exit("a replayed row differs: nothing copied")
    out = connect(args.db)
    register(out, spec, new_id)
    copied = sum(
        insert(out, new_id, {c: row[c] for c in CASE_COLUMNS}, row["scenario_hash"])
        for row, _ in kept
    )
    out.close()
    print(f"copied {copied} rows to {new_id} (left out: {len(rows) - len(kept)})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
