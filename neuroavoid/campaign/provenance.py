"""Which code computed a campaign's rows: a digest of the package's sources that compute a case.

A campaign's id names its scenario, settings, generator and package version, not the code: an
edit that changes no setting can still change what a case gives (a better certified bound, say,
moves one case's outcome and some hand errors).  Each row records :func:`code_digest`, and a
campaign whose stored rows another code computed is not continued (:func:`check_same_code`):
rows of two codes must not be counted as one campaign.  Each row also records its
:func:`host` (the same code can give another result for a borderline case on another CPU:
the C library picks its maths functions' implementation per CPU), which is not checked.
"""

from __future__ import annotations

import hashlib
import platform
from functools import lru_cache
from pathlib import Path

from neuroavoid.errors import NeuroavoidError

__all__ = ["check_row_code", "check_same_code", "code_digest", "host"]

#: The package's parts that do not compute a case (reports, the command line, examples, the
#: pytest plugin, the database files), left out of the digest.
NOT_COMPUTING = ("report", "cli", "examples", "testing", "campaign/report.py", "campaign/db.py",
                 "campaign/dbfile.py", "campaign/provenance.py")  # fmt: skip


@lru_cache(maxsize=1)
def code_digest() -> str:
    """16 hex digits of SHA-256 over the path and text of every Python and C source of the
    package that computes a case (the controller, the arm, the geometry, the simulation, the
    campaign's cases, engine and peers)."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root).as_posix()
        if path.suffix not in (".py", ".c", ".h") or rel.startswith(NOT_COMPUTING):
            continue
        h.update(rel.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


@lru_cache(maxsize=1)
def host() -> str:
    """The machine a row was computed on: its architecture and CPU model (Linux's
    /proc/cpuinfo, else what the platform module says) and its CPU's vector extensions."""
    model, flags = "", ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and not model:
                model = value.strip()
            if key.strip() == "flags" and not flags:
                have = set(value.split())
                flags = " ".join(f for f in ("avx2", "fma", "avx512f") if f in have)
    except OSError:
        pass
    model = model or platform.processor()
    return " ".join(p for p in (platform.machine(), model, flags) if p)


def check_same_code(con, cid: str, db, digest: str) -> None:
    """Refuse to continue campaign ``cid`` where any stored row was computed by another code
    than ``digest`` (rows that record none, written before rows recorded it, are not
    compared).  No case is run and no row is written."""
    found = con.execute(
        "SELECT code, COUNT(*) FROM cases WHERE campaign = ? AND code IS NOT NULL "
        "AND code != ? GROUP BY code",
        (cid, digest),
    ).fetchall()
    if found:
        other = ", ".join(f"{n} by {code}" for code, n in found)
        raise NeuroavoidError(
            f"campaign {cid} in {db}: stored rows were computed by other code ({other}; this "
            f"code is {digest}): an edit that changes no setting can change a case's result, "
            "so new rows would not be of the same campaign. Keep its rows and run this code's "
            "into another database (--db OTHER.db)"
        )


def check_row_code(row: dict, cid: str, digest: str) -> None:
    """Refuse a row that another code computed than this process's (a cluster worker running
    another version of the package), before it is written."""
    code = row.get("code")
    if code is not None and code != digest:
        raise NeuroavoidError(
            f"campaign {cid}: the row of seed {row.get('seed')} was computed by other code "
            f"({code}) than this process's ({digest}): install the same neuroavoid on every "
            "worker; the rows before it are kept"
        )
