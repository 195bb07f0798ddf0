"""campaign-report and arm write only where they are told and never over a file they did not
write: the database is never overwritten by its CSV, a foreign SQLite file is refused and left
untouched, existing CSV, report and picture files are refused unless --force."""

from __future__ import annotations

import hashlib
import sqlite3

import pytest

from neuroavoid.campaign.engine import CampaignSpec, run_campaign
from neuroavoid.cli import main


@pytest.fixture(scope="module")
def db(tmp_path_factory):
    path = tmp_path_factory.mktemp("campaign") / "c.db"
    run_campaign(CampaignSpec("pa10-crossing"), 2, path, workers=0)
    return path


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_csv_onto_the_database_is_refused(db, capsys):
    before = _digest(db)
    assert main(["campaign-report", "--db", str(db), "--csv", str(db)]) == 2
    assert "the campaign database itself" in capsys.readouterr().err
    assert main(["campaign-report", "--db", str(db), "--csv", str(db), "--force"]) == 2
    assert _digest(db) == before
    con = sqlite3.connect(str(db))
    assert con.execute("SELECT COUNT(*) FROM cases").fetchone()[0] == 2


def test_existing_csv_and_report_are_refused_unless_forced(db, tmp_path, capsys):
    csv_path = tmp_path / "cases.csv"
    csv_path.write_text("mine\n")
    assert main(["campaign-report", "--db", str(db), "--csv", str(csv_path)]) == 2
    assert csv_path.read_text() == "mine\n"
    assert main(["campaign-report", "--db", str(db), "--csv", str(csv_path), "--force"]) == 0
    assert csv_path.read_text().startswith("campaign,seed,")
    out = tmp_path / "rep"
    out.mkdir()
    (out / "report.md").write_text("my notes\n")
    assert main(["campaign-report", "--db", str(db), "--out", str(out)]) == 2
    assert (out / "report.md").read_text() == "my notes\n"
    assert "already holds ['report.md']" in capsys.readouterr().err
    assert main(["campaign-report", "--db", str(db), "--out", str(out), "--force"]) == 0
    assert (out / "report.md").read_text().startswith("# Safety campaign")


@pytest.mark.parametrize("kind", ["foreign", "empty", "missing", "folder"])
def test_a_file_that_is_not_a_campaign_database_is_refused_untouched(tmp_path, kind, capsys):
    path = tmp_path / "other.db"
    if kind == "foreign":
        con = sqlite3.connect(str(path))
        con.execute("CREATE TABLE notes (x TEXT)")
        con.commit()
        con.close()
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "folder":
        path.mkdir()
    before = _digest(path) if path.is_file() else None
    code = main(["campaign-report", "--db", str(path), "--out", str(tmp_path / "r")])
    assert code == 2
    err = capsys.readouterr().err
    assert "neuroavoid: error:" in err and "campaign" in err
    if kind == "missing":
        assert not path.exists()
    elif before is not None:
        assert _digest(path) == before
        assert not (tmp_path / "other.db-wal").exists()
    if kind == "foreign":
        con = sqlite3.connect(str(path))
        tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        assert tables == {"notes"}


def test_arm_picture_refuses_an_existing_file(tmp_path, capsys):
    picture = tmp_path / "arm.png"
    picture.write_bytes(b"mine")
    code = main(["arm", "model.xml", "--ee", "ee", "--picture", str(picture)])
    assert code == 2 and "exists" in capsys.readouterr().err
    assert picture.read_bytes() == b"mine"
    for bad in (str(tmp_path), str(tmp_path / "noext")):
        assert main(["arm", "model.xml", "--ee", "ee", "--picture", bad]) == 2
