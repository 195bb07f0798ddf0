"""The campaign database's file, before and while it is used: where it may be written, whether
a file is a campaign database (its tables, checked without writing a byte to it), whether it is
damaged, and SQLite's errors as one line that names the file and what to do."""

from __future__ import annotations

import contextlib
import os
import sqlite3
from collections.abc import Iterator
from pathlib import Path

from neuroavoid.errors import NeuroavoidError

__all__ = ["check_place", "read_tables", "foreign_tables", "refusal", "guarded"]

#: SQLite's primary result codes that the messages tell apart.
_READONLY, _CORRUPT, _FULL, _CANTOPEN, _NOTADB = 8, 11, 13, 14, 26
_BUSY, _LOCKED, _PERM = 5, 6, 3


def _name(db: str | Path) -> str:
    return f"--db {str(db)!r}"


def damaged(db: str | Path, detail: str = "database disk image is malformed") -> NeuroavoidError:
    return NeuroavoidError(
        f"{_name(db)} is damaged (sqlite: {detail}); restore it from a copy or start a new --db"
    )


def unwritable(db: str | Path, why: str) -> NeuroavoidError:
    return NeuroavoidError(
        f"{_name(db)} cannot be written: {why}; make it writable, or copy the database to a "
        "folder you can write and give that --db"
    )


def refusal(db: str | Path, exc: sqlite3.Error) -> NeuroavoidError:
    """SQLite's error about ``db`` as the message the command prints."""
    code = (getattr(exc, "sqlite_errorcode", None) or 0) & 0xFF
    if code == _CORRUPT or "malformed" in str(exc):
        return damaged(db, str(exc))
    if code == _NOTADB:
        return NeuroavoidError(
            f"{_name(db)} is not a campaign database (sqlite: {exc}); give a new file name or "
            "one written by neuroavoid campaign"
        )
    if code in (_READONLY, _CANTOPEN, _PERM):
        where = Path(db).resolve().parent
        return unwritable(db, f"sqlite: {exc} (it, or its journal in {str(where)!r})")
    if code == _FULL:
        return NeuroavoidError(f"{_name(db)}: the disk is full (sqlite: {exc}); free space")
    if code in (_BUSY, _LOCKED):
        return NeuroavoidError(
            f"{_name(db)} is locked by another process (sqlite: {exc}); wait for it to end"
        )
    return NeuroavoidError(f"{_name(db)} cannot be used (sqlite: {exc})")


@contextlib.contextmanager
def guarded(db: str | Path) -> Iterator[None]:
    """SQLite's errors inside the block become the command's one-line refusal."""
    try:
        yield
    except sqlite3.Error as exc:
        raise refusal(db, exc) from exc


def check_place(db: str | Path) -> None:
    """Refuse a ``db`` that cannot hold a database this process writes: a folder, a device, a
    missing or read-only folder (SQLite writes its -wal and -shm files beside the database),
    a read-only file."""
    path = Path(db)
    if path.is_dir():
        raise NeuroavoidError(f"{_name(db)} is a folder; give a file name (cases.db)")
    if path.exists() and not path.is_file():
        raise NeuroavoidError(f"{_name(db)} is not a regular file; give a file name (cases.db)")
    folder = path.parent
    if not folder.is_dir():
        raise NeuroavoidError(
            f"{_name(db)}: the folder {str(folder)!r} does not exist; create it or give a file "
            "in an existing folder"
        )
    if not os.access(folder, os.W_OK | os.X_OK):
        raise unwritable(
            db,
            f"its folder {str(folder)!r} is read-only (SQLite writes its journal, the -wal and "
            "-shm files, beside the database)",
        )
    if path.exists() and not os.access(path, os.W_OK):
        raise NeuroavoidError(
            f"{_name(db)} is read-only, so no case can be written to it; make it writable "
            "(chmod u+w) or copy the database to a file you can write"
        )


def open_read_only(db: str | Path) -> sqlite3.Connection:
    """A connection that writes nothing to ``db`` nor beside it.  Without a -wal file no
    process is writing it (a campaign's database is in WAL mode while open), so it is opened
    as immutable: SQLite then creates no -wal or -shm file either (a foreign WAL-mode file stays
    as it was, a database in a read-only folder can be read)."""
    path = Path(db).resolve()
    live = Path(f"{path}-wal").exists()
    uri = f"{path.as_uri()}?mode=ro" + ("" if live else "&immutable=1")
    con = sqlite3.connect(uri, uri=True, timeout=30)
    try:
        con.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()
    except sqlite3.Error:
        con.close()
        raise
    return con


def read_tables(con: sqlite3.Connection, db: str | Path) -> dict[str, set[str]]:
    """The tables of an open database and their columns, after SQLite's quick check of the
    whole file (a damaged page is refused here, before a row is read or written)."""
    with guarded(db):
        verdict = con.execute("PRAGMA quick_check(1)").fetchone()
        if not verdict or verdict[0] != "ok":
            raise damaged(db)
        names = [
            name
            for (name,) in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")
            if not name.startswith("sqlite_")  # SQLite's own (statistics, sequences)
        ]
        return {
            name: {row[1] for row in con.execute(f"PRAGMA table_info({_quoted(name)})")}
            for name in names
        }


def _quoted(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


def foreign_tables(
    tables: dict[str, set[str]], required: dict[str, set[str]], to_write: bool
) -> str:
    """Why ``tables`` are not a campaign database's ('' when they are): tables of our names
    without the columns of the first schema (``required``).  To write (``to_write``), tables of
    other names too, and a database may lack ours (they are created); to read, both must be
    there and others are let be."""
    others = sorted(set(tables) - set(required))
    if others and to_write:
        return f"it holds other tables ({others})"
    absent = sorted(set(required) - set(tables))
    if absent and not to_write:
        return f"it has no table {absent}"
    lacking = {name: sorted(required[name] - cols) for name, cols in tables.items()}
    lacking = {name: cols for name, cols in lacking.items() if cols and name in required}
    if not lacking:
        return ""
    what = "; ".join(f"{name} lacks {_some(cols)}" for name, cols in sorted(lacking.items()))
    return f"its tables {sorted(lacking)} are not a campaign database's: {what}"


def _some(names: list[str], shown: int = 3) -> str:
    """A few of ``names`` and how many there are."""
    text = ", ".join(names[:shown])
    return f"{len(names)} columns ({text}, ...)" if len(names) > shown else text
