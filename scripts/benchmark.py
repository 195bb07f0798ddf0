"""The benchmark against mink: neuroavoid and mink on the same random crossings, per arm, and
the page that reports them (docs/benchmark.md).

    python scripts/benchmark.py [--cases 1000] [--workers 2] [--arms pa10 panda iiwa14]
                                [--dir bench] [--out docs/benchmark.md] [--report-only]

For each arm, ``{arm}-crossing`` is the base scenario of two campaigns in one database
(``DIR/{arm}.db``): ``neuroavoid campaign {arm}-crossing --cases N`` and the same with
``--controller mink`` (the same seeds, so the same cases; the campaign engine's rows, resumed
where a database already holds some).  The page puts them side by side
(``campaign-report --compare``: any contact and silent failures with 95 % Wilson intervals,
hand error, command step, cost per tick) with the versions that produced them.
``--report-only`` writes the page from the databases as they are (a campaign still short of
``--cases`` says so).  Needs the bench extra (mink, daqp, qpsolvers): ``pip install -e
'.[bench]'``.  Measured on 2026-12-25 (one worker each, two or three campaigns on 2 cores),
the mean per case: neuroavoid 0.2 / 0.6 / 1.5 s and mink 1.6 / 2.4 / 2.4 s (PA10 / Panda /
iiwa14): about 2 h 15 min of one core for the three arms.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import platform
import sqlite3
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from neuroavoid.campaign.engine import CampaignSpec, run_campaign
from neuroavoid.campaign.report import compare_campaigns

PACKAGES = ("neuroavoid", "mujoco", "numpy", "mink", "daqp", "qpsolvers")


def _versions() -> str:
    found = []
    for name in PACKAGES:
        try:
            found.append(f"{name} {version(name)}")
        except PackageNotFoundError:
            found.append(f"{name} (not installed)")
    return ", ".join(found) + f"; Python {platform.python_version()}"


def _counts(db: Path) -> list[tuple[str, str, int]]:
    """(campaign, controller, rows) of each campaign in ``db``."""
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        return con.execute(
            "SELECT c.id, COALESCE(c.controller, 'neuroavoid'), COUNT(k.seed) FROM campaigns c "
            "LEFT JOIN cases k ON k.campaign = c.id GROUP BY c.id ORDER BY c.created"
        ).fetchall()
    finally:
        con.close()


def _overlap(db: Path, counts: list[tuple[str, str, int]], arm: str) -> str:
    """Seed by seed, where each controller's case had a contact (each controller's campaign
    as the code now defines it, else its first in the database), and how neuroavoid flagged
    its own contacts."""
    ids: dict[str, str] = {}
    for cid, ctrl, _ in counts:
        ids.setdefault(ctrl, cid)
    present = {cid for cid, _, _ in counts}
    for ctrl in ("neuroavoid", "mink"):
        current = CampaignSpec(f"{arm}-crossing", controller=ctrl).campaign_id()
        if current in present:
            ids[ctrl] = current
    if not {"neuroavoid", "mink"} <= set(ids):
        return ""
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        pairs = con.execute(
            "SELECT a.contact_steps > 0, b.contact_steps > 0, COUNT(*) FROM cases a JOIN cases "
            "b ON a.seed = b.seed WHERE a.campaign = ? AND b.campaign = ? AND a.status != "
            "'error' AND b.status != 'error' GROUP BY 1, 2",
            (ids["neuroavoid"], ids["mink"]),
        ).fetchall()
        flagged = con.execute(
            "SELECT status, COUNT(*) FROM cases WHERE campaign = ? AND contact_steps > 0 GROUP "
            "BY status ORDER BY status",
            (ids["neuroavoid"],),
        ).fetchall()
        params = con.execute(
            "SELECT a.params, b.params FROM cases a JOIN cases b ON a.seed = b.seed WHERE "
            "a.campaign = ? AND b.campaign = ?",
            (ids["neuroavoid"], ids["mink"]),
        ).fetchall()
    finally:
        con.close()
    moved = [_moved(a, b) for a, b in params if a and b]
    n = {(bool(a), bool(b)): k for a, b, k in pairs}
    by = ", ".join(f"{status} {k}" for status, k in flagged) or "none"
    return (
        f"Seed by seed: both hit {n.get((True, True), 0)}, only neuroavoid "
        f"{n.get((True, False), 0)}, only mink {n.get((False, True), 0)}, neither "
        f"{n.get((False, False), 0)}. neuroavoid's contacts by outcome: {by} (`unavoidable`: "
        "the arm's fixed base alone was touched; `infeasible`/`unsafe`: flagged before)."
    ) + _moved_note(moved, ids)


def _moved(a: str, b: str) -> float:
    """How far apart the two rows' obstacles start [m] (their stored ``params``)."""
    oa, ob = json.loads(a), json.loads(b)
    if (oa["velocity"], oa["vertices"], oa["size"]) != (ob["velocity"], ob["vertices"], ob["size"]):
        return math.inf
    return math.dist(oa["origin"], ob["origin"])


def _moved_note(moved: list[float], ids: dict[str, str]) -> str:
    """What the comparison is of where the two campaigns' cases are not the same."""
    if not moved:
        return " No seed is in both campaigns."
    if max(moved) == 0:
        return " Every seed's case is the same in both campaigns."
    other = sum(1 for m in moved if math.isinf(m))
    near = sorted(m for m in moved if not math.isinf(m))
    note = f" The two campaigns' cases are not exactly the same ({ids['mink']} was drawn while "
    note += "the arm's motion without obstacles, which the generator aims the obstacles at, "
    note += "was another):"
    if near:
        note += (
            f" in {len(near)} seeds the obstacles start {near[len(near) // 2] * 1e6:.1f} um "
            f"(median; largest {near[-1] * 1e6:.1f} um) from those of {ids['neuroavoid']}, on "
            "the same paths, shapes and speeds"
        )
    if other:
        note += f"{';' if near else ''} in {other} seeds the path, shape or size differ"
    return note + "."


def page(arms: list[str], folder: Path, cases: int) -> str:
    lines = [
        "# neuroavoid against mink: how often a moving obstacle hits the arm",
        "",
        f"Written by `python scripts/benchmark.py --cases {cases}` on "
        f"{datetime.date.today().isoformat()} from the databases in `{folder}/`, whose rows "
        f"are those of `neuroavoid campaign ARM-crossing --cases {cases} --db {folder}/ARM.db` "
        "and the same with `--controller mink` (what the script runs; a database holding "
        f"some of them resumes). Versions: {_versions()}.",
        "",
        "Each arm's crossing scenario is the base of two campaigns over the same seeds (the "
        "same random obstacle, path and speed per seed): neuroavoid with its defaults, and "
        "mink's `solve_ik` in the controller's place, in the same loop, servos, physics and "
        "ground truth (every moving arm geom against the obstacle at every physics step; "
        "`neuroavoid/campaign/peers.py`, docs/reproduction.md). *Any contact*: cases where "
        "the obstacle touched the arm or its base; *silent failures*: contacts of a moving "
        "link that the controller did not flag (for mink: no `NoSolutionFound` within 2 s "
        "before). Intervals: 95 % Wilson.",
        "",
    ]
    for arm in arms:
        db = folder / f"{arm}.db"
        lines += [f"## {arm}", ""]
        if not db.exists():
            lines += [f"Not run yet at this scale (no {db}); the smaller comparisons measured "
                      "earlier are in docs/reproduction.md, \"Against mink, on the same "
                      "cases\".", ""]  # fmt: skip
            continue
        counts = _counts(db)
        current = {ctrl: CampaignSpec(f"{arm}-crossing", controller=ctrl).campaign_id()
                   for ctrl in ("neuroavoid", "mink")}  # fmt: skip
        present = {cid for cid, _, _ in counts}
        short = [f"{c} ({ctrl}, {n} of {cases})" for c, ctrl, n in counts
                 if n < cases and c in current.values()]  # fmt: skip
        short += [f"{cid} ({ctrl}, 0 of {cases})" for ctrl, cid in current.items()
                  if cid not in present]  # fmt: skip
        earlier = [cid for cid, _, _ in counts if cid not in current.values()]
        lines += [compare_campaigns(db), ""]
        if earlier:
            lines += [f"The code as it is now defines {current['neuroavoid']} (neuroavoid) and "
                      f"{current['mink']} (mink); {', '.join(earlier)}: campaigns of earlier "
                      "defaults or of mink's earlier id, kept in the database (each "
                      "campaign stores the settings it ran with: `neuroavoid "
                      "campaign-report`).", ""]  # fmt: skip
        lines += [_overlap(db, counts, arm), ""]
        if short:
            lines += [f"Not yet {cases} cases: {', '.join(short)}.", ""]
        lines += [f"`python scripts/benchmark.py --arms {arm} --cases {cases}` resumes it.", ""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--arms", nargs="+", default=["pa10", "panda", "iiwa14"])
    parser.add_argument("--dir", type=Path, default=Path("bench"))
    parser.add_argument("--out", type=Path, default=Path("docs/benchmark.md"))
    parser.add_argument("--report-only", action="store_true")
    args = parser.parse_args()
    args.dir.mkdir(parents=True, exist_ok=True)
    if not args.report_only:
        for arm in args.arms:
            for controller in ("neuroavoid", "mink"):
                spec = CampaignSpec(f"{arm}-crossing", controller=controller)
                result = run_campaign(spec, args.cases, args.dir / f"{arm}.db", args.workers,
                                      progress=True)  # fmt: skip
                print(f"{arm} {controller}: {result.done} of {args.cases} cases")
                if result.interrupted:
                    break
    args.out.write_text(page(args.arms, args.dir, args.cases) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
