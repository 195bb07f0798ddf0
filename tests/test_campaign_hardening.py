"""Campaign inputs that used to end in a traceback or a wrong success: a damaged database, a
SQLite file of someone else's (tables of the same names or others), seeds at SQLite's limit, a
base scenario too short for the crossing draw, a database in a read-only folder, zero cases;
and local workers that outlived a killed campaign.  Each is refused with one line (exit 2) and
leaves the files as they were."""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from neuroavoid.campaign import engine
from neuroavoid.campaign.engine import MAX_SEED, CampaignSpec, run_campaign
from neuroavoid.cli import main
from neuroavoid.errors import ParameterError

SPEC = CampaignSpec("pa10-crossing")
BUNDLED = Path(__file__).resolve().parents[1] / "scenarios" / "pa10-crossing.toml"


@pytest.fixture
def fake_cases(monkeypatch):
    """Cases that pass at once (the database, not the simulation, is under test)."""

    def fake_run_one(spec, seed):
        return {"seed": seed, "status": "pass", "version": "test"}

    monkeypatch.setattr(engine, "run_one", fake_run_one)


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _campaign(db: Path, *extra: str, cases: int = 1) -> int:
    return main(["campaign", "pa10-crossing", "--cases", str(cases), "--workers", "0",
                 "--db", str(db), "--quiet", *extra])  # fmt: skip


@pytest.mark.parametrize("page", [1, 2, 3, 4])
def test_a_damaged_database_is_refused_and_nothing_written(tmp_path, fake_cases, capsys, page):
    db = tmp_path / "z.db"
    run_campaign(SPEC, 2, db, workers=0)
    assert db.stat().st_size >= 5 * 4096
    with open(db, "r+b") as f:  # a page of zeros: the campaigns' or cases' table or index
        f.seek(4096 * page)
        f.write(bytes(4096))
    before = _digest(db)
    csv_path = tmp_path / "q.csv"
    assert main(["campaign-report", "--db", str(db), "--csv", str(csv_path)]) == 2
    err = capsys.readouterr().err
    assert f"{str(db)!r} is damaged (sqlite: database disk image is malformed)" in err
    assert "restore it from a copy or start a new --db" in err
    assert not csv_path.exists()
    assert _campaign(db, cases=3) == 2
    assert "is damaged" in capsys.readouterr().err
    assert _digest(db) == before


def test_foreign_tables_named_cases_and_campaigns_are_refused_untouched(tmp_path, capsys):
    db = tmp_path / "ft.db"
    con = sqlite3.connect(str(db))
    con.executescript("CREATE TABLE campaigns (x TEXT); CREATE TABLE cases (a, b);")
    con.commit()
    con.close()
    before = _digest(db)
    assert _campaign(db) == 2
    err = capsys.readouterr().err
    assert f"--db {str(db)!r} is not a campaign database" in err
    assert "its tables ['campaigns', 'cases'] are not a campaign database's" in err
    assert _digest(db) == before


@pytest.mark.parametrize("journal", ["delete", "wal"])
def test_a_sqlite_file_with_other_tables_is_refused_untouched(tmp_path, capsys, journal):
    db = tmp_path / "f.db"
    con = sqlite3.connect(str(db))
    con.execute(f"PRAGMA journal_mode={journal}")
    con.execute("CREATE TABLE t (a)")
    con.execute("INSERT INTO t VALUES (1)")
    con.commit()
    con.close()
    before = _digest(db)
    assert _campaign(db) == 2
    err = capsys.readouterr().err
    assert f"--db {str(db)!r}" in err and "['t']" in err
    assert _digest(db) == before
    con = sqlite3.connect(str(db))
    assert [r[0] for r in con.execute("SELECT name FROM sqlite_master")] == ["t"]
    con.close()


@pytest.mark.parametrize("kind", ["missing", "empty", "ours"])
def test_a_new_or_own_database_is_still_accepted(tmp_path, fake_cases, kind):
    db = tmp_path / "c.db"
    if kind == "empty":
        db.write_bytes(b"")
    if kind == "ours":
        run_campaign(SPEC, 1, db, workers=0)
    assert _campaign(db, cases=2) == 0
    con = sqlite3.connect(str(db))
    assert con.execute("SELECT COUNT(*) FROM cases").fetchone()[0] == 2
    con.close()


@pytest.mark.parametrize(("first_seed", "cases"), [(MAX_SEED, 1), (MAX_SEED - 1, 2)])
def test_the_largest_seeds_run(tmp_path, fake_cases, first_seed, cases):
    result = run_campaign(SPEC, cases, tmp_path / "c.db", workers=0, first_seed=first_seed)
    assert (result.ran, result.done) == (cases, cases)


def test_seeds_past_the_largest_are_refused_before_anything_is_written(tmp_path, capsys):
    db = tmp_path / "c.db"
    assert _campaign(db, "--first-seed", str(MAX_SEED), cases=2) == 2
    err = capsys.readouterr().err
    assert f"the largest --first-seed for --cases 2 is {MAX_SEED - 1}" in err
    assert not db.exists()


@pytest.mark.parametrize("duration", [1.0, 2.0])
def test_a_base_scenario_too_short_for_the_crossing_draw_is_refused(tmp_path, capsys, duration):
    text = BUNDLED.read_text().replace("duration = 10.0", f"duration = {duration}")
    assert f"duration = {duration}" in text
    short = tmp_path / "short.toml"
    short.write_text(text)
    out = tmp_path / "x"
    assert main(["case", str(short), "--seed", "0", "--out", str(out), "--no-video"]) == 2
    err = capsys.readouterr().err
    assert f"runs {duration:g} s" in err and "at least 2.2 s" in err
    assert not out.exists()
    db = tmp_path / "c.db"
    assert main(["campaign", str(short), "--cases", "1", "--workers", "0", "--db", str(db),
                 "--quiet"]) == 2  # fmt: skip
    assert f"runs {duration:g} s" in capsys.readouterr().err
    assert not db.exists()


@contextlib.contextmanager
def _read_only(folder: Path):
    """``folder`` made read-only: chmod for a user, the immutable flag for root (who ignores
    the permission bits); skipped where neither holds."""
    root = os.geteuid() == 0
    if root:
        if not shutil.which("chattr"):
            pytest.skip("root ignores permissions and chattr is missing")
        if subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode:
            pytest.skip("root ignores permissions and this file system has no immutable flag")
    else:
        folder.chmod(0o555)
    try:
        probe = folder / "probe"
        try:
            probe.touch()
        except OSError:
            pass
        else:
            probe.unlink()
            pytest.skip("the folder could not be made read-only")
        yield
    finally:
        if root:
            subprocess.run(["chattr", "-i", str(folder)], check=True)
        else:
            folder.chmod(0o755)


def test_a_database_in_a_read_only_folder_says_it_cannot_be_written(tmp_path, fake_cases,
                                                                    capsys):  # fmt: skip
    folder = tmp_path / "ro"
    folder.mkdir()
    db = folder / "c.db"
    run_campaign(SPEC, 2, db, workers=0)
    before = _digest(db)
    with _read_only(folder):
        assert _campaign(db, cases=3) == 2
        err = capsys.readouterr().err
        assert "cannot be written" in err and "not a campaign database" not in err
        assert "copy the database" in err
        # reading it needs no write: its report and CSV still come out
        csv_path = tmp_path / "q.csv"
        assert main(["campaign-report", "--db", str(db), "--csv", str(csv_path)]) == 0
        assert len(csv_path.read_text().splitlines()) == 3
    assert _digest(db) == before


def test_zero_cases_are_refused(tmp_path, capsys):
    db = tmp_path / "c0.db"
    assert _campaign(db, cases=0) == 2
    assert "--cases must be >= 1, got 0" in capsys.readouterr().err
    assert not db.exists()
    with pytest.raises(ParameterError, match="--cases must be >= 1"):
        run_campaign(SPEC, 0, db, workers=0)


def _children(pid: int) -> set[int]:
    found = set()
    for task in Path(f"/proc/{pid}/task").glob("*/children"):
        with contextlib.suppress(OSError):
            found |= {int(c) for c in task.read_text().split()}
    return found


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with contextlib.suppress(OSError):  # a zombie (reaped later by init) is gone
        if Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z":
            return False
    return True


@pytest.mark.slow
@pytest.mark.skipif(sys.platform != "linux", reason="PR_SET_PDEATHSIG and /proc are Linux's")
def test_every_worker_dies_with_a_killed_command_line_campaign(tmp_path):
    """The command line's SIGTERM handler (SIGTERM like Ctrl-C) is inherited by the forked
    workers, so a parent-death SIGTERM only interrupted their case: one then waited forever on
    the pipe of the dead campaign.  SIGKILL cannot be caught."""
    command = [sys.executable, "-m", "neuroavoid", "campaign", "pa10-crossing", "--cases", "40",
               "--db", str(tmp_path / "k.db"), "--workers", "2", "--quiet"]  # fmt: skip
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    children: set[int] = set()
    try:
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and len(children) < 2:
            time.sleep(0.2)
            children = _children(proc.pid)
        assert len(children) == 2, "the campaign's workers did not start"
        time.sleep(2.0)  # the workers are inside their cases
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5)
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and any(map(_alive, children)):
            time.sleep(0.1)
        alive = sorted(c for c in children if _alive(c))
        assert not alive, f"workers {alive} still run after their campaign was killed"
    finally:
        if proc.poll() is None:
            proc.kill()
        for child in children:
            with contextlib.suppress(ProcessLookupError):
                os.kill(child, signal.SIGKILL)
