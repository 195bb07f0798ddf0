"""The campaign database (SQLite): its tables, one row per (campaign, seed), written once
(``INSERT OR IGNORE``), read back by campaign and exported as CSV."""

from __future__ import annotations

import csv
import sqlite3
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from neuroavoid.campaign.dbfile import (
    check_place,
    foreign_tables,
    guarded,
    open_read_only,
    read_tables,
)
from neuroavoid.campaign.spec import CampaignSpec
from neuroavoid.errors import NeuroavoidError
from neuroavoid.report.outputs import atomic_path, refuse_special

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
    "campaigns": (
        ("controller", "TEXT DEFAULT 'neuroavoid'"),
        ("controller_digest", "TEXT"),
        ("controller_config", "TEXT"),
        ("generator", "TEXT"),
    ),
    "cases": (
        ("max_command_step_radps", "REAL"),
        ("tick_p50_us", "REAL"),
        ("infeasible_position_error_m", "REAL"),
        ("recovery_time_s", "REAL"),
        ("code", "TEXT"),
        ("host", "TEXT"),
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
    "code",
    "host",
)
#: The columns a database must have to be read (those of the first version).
REQUIRED_COLUMNS = CASE_COLUMNS[:-6]
_REQUIRED = {"cases": set(REQUIRED_COLUMNS) | {"campaign"}, "campaigns": {"id", "scenario"}}


def connect(db: str | Path) -> sqlite3.Connection:
    """Open (or create) a campaign database to write.  A file that is not one is refused before
    a byte of it changes: a damaged one, a SQLite file with other tables or with tables of our
    names but other columns; a missing or empty file becomes a new database, and one of an
    older schema gets the columns added since."""
    if str(db) != ":memory:":
        check_place(db)
        if Path(db).exists():
            _check_ours(db)
    with guarded(db):
        con = sqlite3.connect(str(db), timeout=30)
        try:
            _create(con, wal=str(db) != ":memory:")
        except BaseException:
            con.close()
            raise
    return con


def _check_ours(db: str | Path) -> None:
    """Refuse an existing ``db`` that is damaged or is not a campaign database (read only)."""
    with guarded(db):
        con = open_read_only(db)
    try:
        problem = foreign_tables(read_tables(con, db), _REQUIRED, to_write=True)
    finally:
        con.close()
    if problem:
        raise NeuroavoidError(
            f"--db {str(db)!r} is not a campaign database ({problem}); it was left untouched; "
            "give a new file name or one written by neuroavoid campaign"
        )


def _create(con: sqlite3.Connection, wal: bool) -> None:
    """The tables (where missing), the columns added since the first schema, WAL mode."""
    con.executescript(SCHEMA)
    for table, columns in ADDED_COLUMNS.items():
        have = {row[1] for row in con.execute(f"PRAGMA table_info({table})")}
        for name, kind in columns:
            if name not in have:
                con.execute(f"ALTER TABLE {table} ADD COLUMN {name} {kind}")
    if wal:
        con.execute("PRAGMA journal_mode=WAL")


def open_existing(db: str | Path) -> sqlite3.Connection:
    """Open a campaign database read-only, for reports and exports: a missing file, a folder,
    a damaged file or a SQLite file without the campaign tables is refused, and nothing is
    written to it (no tables added, no journal mode changed)."""
    path = Path(db)
    if not path.is_file():
        what = "is a folder" if path.is_dir() else "is not a regular file"
        what = what if path.exists() else "does not exist"
        raise NeuroavoidError(
            f"--db {str(db)!r} {what}; give the database file a campaign wrote "
            "(neuroavoid campaign ... --db FILE)"
        )
    with guarded(db):
        con = open_read_only(path)
    try:
        problem = foreign_tables(read_tables(con, db), _REQUIRED, to_write=False)
    except BaseException:
        con.close()
        raise
    if problem:
        con.close()
        raise NeuroavoidError(
            f"--db {str(db)!r} is not a campaign database ({problem}); give the file a "
            "campaign wrote"
        )
    return con


def register(con: sqlite3.Connection, spec: CampaignSpec, cid: str) -> None:
    """The campaign's row: besides its scenario, shapes, speeds and versions, the controller,
    the digest and the JSON text of its resolved configuration (``controller_config``: for
    neuroavoid every setting as the base scenario resolves it, for mink the same and the
    versions of mink and its solver) and the case generator's version: everything the
    campaign's id is taken of, so a row says what produced it."""
    from neuroavoid.campaign.cases import GENERATOR
    from neuroavoid.version import __version__

    con.execute(
        "INSERT OR IGNORE INTO campaigns (id, scenario, scenario_hash, shapes, speed_lo, "
        "speed_hi, version, created, controller, controller_digest, controller_config, "
        "generator) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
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
            spec.controller_digest(),
            spec.controller_key(),
            str(GENERATOR),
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
    try:
        with guarded(db):
            return _rows(con, db, campaign)
    finally:
        con.close()


def _rows(con: sqlite3.Connection, db: str | Path, campaign: str | None):
    con.row_factory = sqlite3.Row
    found = [dict(r) for r in con.execute("SELECT * FROM campaigns")]
    if campaign is not None:
        found = [c for c in found if c["id"] == campaign]
    if len(found) != 1:
        ids = [c["id"] for c in con.execute("SELECT id FROM campaigns")]
        raise NeuroavoidError(
            f"--db {str(db)!r} holds campaigns {ids}; name one with --campaign"
            if campaign is None and ids
            else f"campaign {campaign!r} is not in {str(db)!r} (it holds {ids})"
        )
    cases = con.execute("SELECT * FROM cases WHERE campaign = ? ORDER BY seed", (found[0]["id"],))
    return found[0], [dict(r) for r in cases]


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
    refuse_special(target)  # a device, pipe or link: --force would not help either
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
