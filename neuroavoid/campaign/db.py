"""The campaign database (SQLite): its tables, one row per (campaign, seed), written once
(``INSERT OR IGNORE``), read back by campaign and exported as CSV."""

from __future__ import annotations

import csv
import os
import sqlite3
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from neuroavoid.campaign.spec import CampaignSpec
from neuroavoid.errors import NeuroavoidError
from neuroavoid.report.outputs import atomic_path

__all__ = [
    "SCHEMA",
    "CASE_COLUMNS",
    "connect",
    "register",
    "insert",
    "campaign_rows",
    "export_csv",
    "open_existing",
]

SCHEMA = """
CREATE TABLE IF NOT EXISTS campaigns (
    id TEXT PRIMARY KEY, scenario TEXT, scenario_hash TEXT, shapes TEXT, speed_lo REAL,
    speed_hi REAL, version TEXT, created TEXT);
CREATE TABLE IF NOT EXISTS cases (
    campaign TEXT NOT NULL REFERENCES campaigns(id), seed INTEGER NOT NULL, status TEXT,
    reason TEXT, first_contact_t REAL, first_contact_link TEXT, first_contact_obstacle TEXT,
    min_clearance_m REAL, min_clearance_per_link TEXT, max_position_error_m REAL,
    infeasible_ticks INTEGER, unsafe_ticks INTEGER, lagging_ticks INTEGER,
    contact_steps INTEGER, shape TEXT, size_m REAL, speed_mps REAL, params TEXT, wall_s REAL,
    version TEXT, scenario_hash TEXT, PRIMARY KEY (campaign, seed));
"""
#: Columns added since the first databases (added to an older one when it is opened to write).
ADDED_COLUMNS = {
    "campaigns": (("controller", "TEXT DEFAULT 'neuroavoid'"),),
    "cases": (
        ("max_command_step_radps", "REAL"),
        ("tick_p50_us", "REAL"),
        ("infeasible_position_error_m", "REAL"),
        ("recovery_time_s", "REAL"),
    ),
}
CASE_COLUMNS = (
    "seed",
    "status",
    "reason",
    "first_contact_t",
    "first_contact_link",
    "first_contact_obstacle",
    "min_clearance_m",
    "min_clearance_per_link",
    "max_position_error_m",
    "infeasible_ticks",
    "unsafe_ticks",
    "lagging_ticks",
    "contact_steps",
    "shape",
    "size_m",
    "speed_mps",
    "params",
    "wall_s",
    "version",
    "scenario_hash",
    "max_command_step_radps",
    "tick_p50_us",
    "infeasible_position_error_m",
    "recovery_time_s",
)
#: The columns a database must have to be read (those of the first version).
REQUIRED_COLUMNS = CASE_COLUMNS[:-4]


def connect(db: str | Path) -> sqlite3.Connection:
    """Open (or create) a campaign database."""
    path = Path(db)
    if str(db) != ":memory:":
        if path.is_dir():
            raise NeuroavoidError(f"--db {str(db)!r} is a folder; give a file name (cases.db)")
        if not path.parent.is_dir():
            raise NeuroavoidError(
                f"--db {str(db)!r}: the folder {str(path.parent)!r} does not exist; create it "
                "or give a file in an existing folder"
            )
        if path.exists() and not os.access(path, os.W_OK):
            raise NeuroavoidError(f"--db {str(db)!r} is read-only; give a file you can write")
        if not path.exists() and not os.access(path.parent, os.W_OK):
            raise NeuroavoidError(
                f"--db {str(db)!r}: the folder {str(path.parent)!r} is read-only; give a file "
                "in a folder you can write"
            )
    try:
        con = sqlite3.connect(str(db), timeout=30)
        con.executescript(SCHEMA)
        for table, columns in ADDED_COLUMNS.items():
            have = {row[1] for row in con.execute(f"PRAGMA table_info({table})")}
            for name, kind in columns:
                if name not in have:
                    con.execute(f"ALTER TABLE {table} ADD COLUMN {name} {kind}")
        if str(db) != ":memory:":
            con.execute("PRAGMA journal_mode=WAL")
    except sqlite3.DatabaseError as exc:
        raise NeuroavoidError(
            f"--db {str(db)!r} is not a campaign database ({exc}); give a new file name or one "
            "written by neuroavoid campaign"
        ) from exc
    return con


def open_existing(db: str | Path) -> sqlite3.Connection:
    """Open a campaign database read-only, for reports and exports: a missing file, a folder,
    or a SQLite file without the campaign tables is refused, and nothing is written to it (no
    tables added, no journal mode changed)."""
    path = Path(db)
    if not path.is_file():
        what = "is a folder" if path.is_dir() else "does not exist"
        raise NeuroavoidError(
            f"--db {str(db)!r} {what}; give the database file a campaign wrote "
            "(neuroavoid campaign ... --db FILE)"
        )
    try:
        con = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True, timeout=30)
        tables = {
            name: {row[1] for row in con.execute(f"PRAGMA table_info({name})")}
            for name in ("campaigns", "cases")
        }
    except sqlite3.DatabaseError as exc:
        raise NeuroavoidError(
            f"--db {str(db)!r} is not a readable campaign database ({exc}); give the file a "
            "campaign wrote"
        ) from exc
    missing = {"cases": set(REQUIRED_COLUMNS) | {"campaign"}, "campaigns": {"id", "scenario"}}
    lacking = {name: sorted(cols - tables[name]) for name, cols in missing.items()}
    if any(lacking.values()):
        con.close()
        raise NeuroavoidError(
            f"--db {str(db)!r} is not a campaign database (its tables lack "
            f"{ {k: v for k, v in lacking.items() if v} }); give the file a campaign wrote"
        )
    return con


def register(con: sqlite3.Connection, spec: CampaignSpec, cid: str) -> None:
    from neuroavoid.version import __version__

    con.execute(
        "INSERT OR IGNORE INTO campaigns (id, scenario, scenario_hash, shapes, speed_lo, "
        "speed_hi, version, created, controller) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
        (
            cid,
            spec.scenario,
            spec.scenario_hash(),
            spec.shapes,
            spec.speed[0],
            spec.speed[1],
            __version__,
            time.strftime("%Y-%m-%dT%H:%M:%S"),
            spec.controller,
        ),
    )
    con.commit()


def insert(con: sqlite3.Connection, cid: str, row: dict[str, Any], scenario_hash: str) -> bool:
    row = {**row, "scenario_hash": scenario_hash}
    values = [cid] + [row.get(c) for c in CASE_COLUMNS]
    # A stored error row gives way to the case's new row; any other stored row stands.
    con.execute(
        "DELETE FROM cases WHERE campaign = ? AND seed = ? AND status = 'error'",
        (cid, row["seed"]),
    )
    cur = con.execute(
        f"INSERT OR IGNORE INTO cases (campaign, {', '.join(CASE_COLUMNS)}) VALUES "
        f"({', '.join('?' * (len(CASE_COLUMNS) + 1))})",
        values,
    )
    con.commit()
    return cur.rowcount == 1


def campaign_rows(db: str | Path, campaign: str | None = None) -> tuple[dict, list[dict]]:
    """The campaign's row of ``campaigns`` and its cases (the only campaign when ``campaign``
    is None), ordered by seed."""
    con = open_existing(db)
    con.row_factory = sqlite3.Row
    found = [dict(r) for r in con.execute("SELECT * FROM campaigns")]
    if campaign is not None:
        found = [c for c in found if c["id"] == campaign]
    if len(found) != 1:
        ids = [c["id"] for c in con.execute("SELECT id FROM campaigns")]
        con.close()
        raise NeuroavoidError(
            f"--db {str(db)!r} holds campaigns {ids}; name one with --campaign"
            if campaign is None and ids
            else f"campaign {campaign!r} is not in {str(db)!r} (it holds {ids})"
        )
    rows = [
        dict(r)
        for r in con.execute(
            "SELECT * FROM cases WHERE campaign = ? ORDER BY seed", (found[0]["id"],)
        )
    ]
    con.close()
    return found[0], rows


def export_csv(
    rows: Iterable[dict], path: str | Path, force: bool = False, db: str | Path | None = None
) -> None:
    """Write case rows to a CSV file (one line per case, the database's columns).  An existing
    file is refused unless ``force``; the database itself (``db``) always is."""
    target = Path(path)
    if db is not None and target.exists() and target.resolve() == Path(db).resolve():
        raise NeuroavoidError(
            f"--csv {str(path)!r} is the campaign database itself; give another file name"
        )
    if target.is_dir():
        raise NeuroavoidError(f"--csv {str(path)!r} is a folder; give a file name (cases.csv)")
    if target.exists() and not force:
        raise NeuroavoidError(
            f"--csv {str(path)!r} exists; give a new file name, or --force to replace it"
        )
    if not target.parent.is_dir():
        raise NeuroavoidError(
            f"--csv {str(path)!r}: the folder {str(target.parent)!r} does not exist; create it "
            "or give a file in an existing folder"
        )
    rows = list(rows)
    with atomic_path(target) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["campaign", *CASE_COLUMNS])
        writer.writeheader()
        writer.writerows(rows)
