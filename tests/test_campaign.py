"""Safety campaigns: parallel seeded cases into SQLite, exactly once, resumable, on local
processes or a Dask cluster that loses a worker; the report's bounds."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import threading
import time

import pytest

from neuroavoid.campaign.cases import run_case
from neuroavoid.campaign.engine import (
    CampaignSpec,
    campaign_rows,
    export_csv,
    run_campaign,
    run_one,
    wilson_interval,
)
from neuroavoid.campaign.report import write_report
from neuroavoid.errors import NeuroavoidError

SPEC = CampaignSpec("pa10-crossing")


def _rows(db) -> list[tuple]:
    con = sqlite3.connect(str(db))
    rows = con.execute(
        "SELECT seed, status, min_clearance_m, infeasible_ticks, contact_steps FROM cases "
        "ORDER BY seed"
    ).fetchall()
    con.close()
    return rows


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Seeds 0-11 run in this process, one after another (the one-process baseline)."""
    db = tmp_path_factory.mktemp("ref") / "ref.db"
    result = run_campaign(SPEC, 12, db, workers=0)
    assert result.ran == 12 and not result.interrupted
    return db, _rows(db)


@pytest.mark.slow
def test_rows_match_the_suite_classifier(reference):
    """A campaign row is the safety suite's own verdict for that seed (same code)."""
    _, rows = reference
    for seed in (0, 3):
        case = run_case(seed)
        assert rows[seed][1] == case.outcome
        assert rows[seed][2] == pytest.approx(case.min_clearance_m, abs=1e-12)


@pytest.mark.slow
def test_local_workers_resume_and_never_duplicate(tmp_path, reference):
    db = tmp_path / "c.db"
    first = run_campaign(SPEC, 5, db, workers=2)
    assert (first.ran, first.done) == (5, 5)
    again = run_campaign(SPEC, 12, db, workers=2)
    assert (again.ran, again.done) == (7, 12)  # the first five were skipped
    assert run_campaign(SPEC, 12, db, workers=2).ran == 0
    rows = _rows(db)
    assert [r[0] for r in rows] == list(range(12))
    assert rows == reference[1]  # deterministic from the seed, whatever process ran it


@pytest.mark.slow
def test_two_campaigns_never_mix(tmp_path):
    db = tmp_path / "c.db"
    other = CampaignSpec("pa10-crossing", speed=(0.05, 0.06))
    assert other.campaign_id() != SPEC.campaign_id()
    run_campaign(SPEC, 2, db, workers=0)
    run_campaign(other, 2, db, workers=0)
    con = sqlite3.connect(str(db))
    per = dict(con.execute("SELECT campaign, COUNT(*) FROM cases GROUP BY campaign").fetchall())
    assert per == {SPEC.campaign_id(): 2, other.campaign_id(): 2}
    speeds = [s for (s,) in con.execute(
        "SELECT speed_mps FROM cases WHERE campaign = ?", (other.campaign_id(),))]  # fmt: skip
    assert all(0.05 <= s <= 0.06 for s in speeds)
    with pytest.raises(Exception, match="name one with --campaign"):
        campaign_rows(db)


@pytest.mark.slow
def test_interrupt_and_resume(tmp_path, reference):
    """Ctrl-C part way: exit 130 with every finished case kept; the rerun completes the
    campaign with each seed once and the same results as the uninterrupted run."""
    db = tmp_path / "c.db"
    cmd = [sys.executable, "-m", "neuroavoid", "campaign", "pa10-crossing", "--cases", "12",
           "--db", str(db), "--workers", "2", "--quiet"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline:
        if db.exists() and len(_safe_rows(db)) >= 3:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (out, err)
    kept = _rows(db)
    assert 3 <= len(kept) < 12, "interrupt came too late to test anything"
    assert "Traceback" not in err
    run_campaign(SPEC, 12, db, workers=2)
    rows = _rows(db)
    assert rows == reference[1]


def _safe_rows(db) -> list:
    try:
        return _rows(db)
    except sqlite3.OperationalError:  # not created yet
        return []


@pytest.mark.slow
def test_dask_cluster_loses_a_worker_and_still_gets_every_case_once(tmp_path):
    """A 2-worker local Dask cluster; one worker is killed (SIGKILL) once some cases are in:
    the scheduler reruns its cases elsewhere and the database gets all 20 rows exactly once."""
    distributed = pytest.importorskip("distributed")
    db = tmp_path / "c.db"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:  # fmt: skip
        with distributed.Client(cluster) as client:
            pids = client.run(os.getpid)
        killed = []

        def killer() -> None:
            deadline = time.time() + 300
            while time.time() < deadline and len(_safe_rows(db)) < 4:
                time.sleep(0.1)
            victim = sorted(pids.values())[0]
            os.kill(victim, signal.SIGKILL)
            killed.append(victim)

        thread = threading.Thread(target=killer, daemon=True)
        thread.start()
        result = run_campaign(SPEC, 20, db, cluster=cluster)
        thread.join(timeout=5)
    assert killed, "no worker was killed"
    assert result.ran == 20 and result.done == 20 and not result.interrupted
    rows = _rows(db)
    assert [r[0] for r in rows] == list(range(20))
    assert all(r[1] != "error" for r in rows), rows


def test_report_and_export(tmp_path, reference):
    db, rows = reference
    path = write_report(db, tmp_path / "report")
    text = path.read_text()
    assert "| pass |" in text and "95 % Wilson interval" in text
    assert "neuroavoid case pa10-crossing --seed" in text
    from neuroavoid.campaign.provenance import code_digest, host

    assert f"Rows computed by code `{code_digest()}` ({len(rows)}); on `{host()}`" in text
    assert (tmp_path / "report" / "campaign.png").stat().st_size > 10_000
    export_csv(campaign_rows(db)[1], tmp_path / "cases.csv")
    lines = (tmp_path / "cases.csv").read_text().splitlines()
    assert len(lines) == 1 + len(rows) and lines[0].startswith("campaign,seed,status")


def test_wilson_interval_textbook_values():
    """Wilson score intervals, 95 %: 0/10 -> [0, 0.2775], 5/10 -> [0.2366, 0.7634]
    (Brown, Cai & DasGupta 2001, Table values); 0/10000 -> upper 3.84e-4."""
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson_interval(0, 10000)[1] == pytest.approx(3.84e-4, rel=1e-3)


def test_a_case_that_raises_is_a_row_not_a_crash(monkeypatch):
    import neuroavoid.campaign.cases

    def broken(*args, **kwargs):
        raise RuntimeError("planted")

    monkeypatch.setattr(neuroavoid.campaign.cases, "random_case", broken)
    row = run_one(SPEC, 7)
    assert row["status"] == "error" and "planted" in row["reason"] and row["seed"] == 7


@pytest.mark.slow
def test_case_command_replays_a_row(tmp_path, reference, capsys):
    """The report's replay command runs the same case: same verdict inputs as the row."""
    import json

    from neuroavoid.cli import main

    out = tmp_path / "case-3"
    assert main(["case", "pa10-crossing", "--seed", "3", "--out", str(out), "--no-video",
                 "--quiet"]) == 0  # fmt: skip
    metrics = json.loads((out / "metrics.json").read_text())
    row = reference[1][3]
    assert metrics["contact_steps"] == row[4] and metrics["infeasible_ticks"] == row[3]
    assert min(v for v in metrics["min_clearance_m"].values() if v is not None) == pytest.approx(
        row[2], abs=1e-12
    )


def test_error_rows_are_no_trials_of_the_bounds():
    """An all-error campaign bounds nothing ([0, 1]); errors beside passes do not shrink the
    bound: 2 passes and 2 errors give the bound of 0 failures in 2 cases."""
    from neuroavoid.campaign.report import summary

    def rows(*statuses):
        return [{"status": s, "wall_s": 1.0} for s in statuses]

    all_error = summary(rows("error", "error", "error", "error"))
    assert all_error["tested"] == 0
    assert all_error["silent_failure_rate_95"] == [0.0, 1.0]
    mixed = summary(rows("pass", "pass", "error", "error"))
    assert mixed["tested"] == 2 and mixed["cases"] == 4
    assert mixed["silent_failure_rate_95"] == list(wilson_interval(0, 2))
    assert mixed["silent_failure_rate_95"][1] == pytest.approx(0.658, abs=1e-3)  # 0 of 2


def test_the_campaign_row_stores_what_its_id_is_taken_of(reference):
    """The campaigns row holds the controller's resolved configuration (the scenario's own
    settings and the code's defaults for the rest), its digest and the generator's version,
    and the report prints them."""
    import json
    import tomllib
    from pathlib import Path

    db, _ = reference
    info, _ = campaign_rows(db)
    scenario = tomllib.loads(
        (Path(__file__).parent.parent / "scenarios" / "pa10-crossing.toml").read_text()
    )
    stored = dict(json.loads(info["controller_config"])[0])
    assert stored["d1"] == scenario["controller"]["d1"]
    assert stored["d2"] == scenario["controller"]["d2"]
    assert "max_joint_accel" not in scenario["controller"]  # a default the file leaves out
    assert stored["max_joint_accel"] == 50.0
    assert info["controller_digest"] == SPEC.controller_digest()
    assert info["generator"] == "2"
    text = write_report(db, Path(str(db) + "-report"), force=True).read_text()
    assert info["controller_digest"] in text and '"max_joint_accel", 50.0' in text


def test_a_campaign_whose_cases_moved_is_not_continued(tmp_path, reference):
    """Where this code draws another case for a stored seed than its row holds (the code that
    aims the obstacles changed; the id cannot see it), a rerun refuses before it runs or
    writes anything, naming the seed and the way out, also one that asks only for seeds past
    the stored ones; untouched rows continue as before."""
    import shutil

    db = tmp_path / "c.db"
    shutil.copy(reference[0], db)
    assert run_campaign(SPEC, 13, db, workers=0).ran == 1  # the generator's cases: continued
    con = sqlite3.connect(str(db))
    with con:
        # the row of another generator: its obstacle 1 um elsewhere
        (params,) = con.execute("SELECT params FROM cases WHERE seed = 0").fetchone()
        con.execute("UPDATE cases SET params = ? WHERE seed = 0", (_moved(params),))
    before = con.execute("SELECT COUNT(*) FROM cases").fetchone()[0]
    con.close()
    with pytest.raises(NeuroavoidError, match=r"seed 0 now draws another case.*--db OTHER"):
        run_campaign(SPEC, 14, db, workers=0)
    with pytest.raises(NeuroavoidError, match=r"seed 0 now draws another case"):
        run_campaign(SPEC, 2, db, workers=0, first_seed=13)  # past the stored seeds: too
    con = sqlite3.connect(str(db))
    assert con.execute("SELECT COUNT(*) FROM cases").fetchone()[0] == before
    con.close()


def _moved(params: str) -> str:
    """``params`` with the obstacle's origin 1 um farther along x."""
    import json

    p = json.loads(params)
    p["origin"][0] += 1e-6
    return json.dumps(p)


@pytest.mark.slow
def test_a_campaign_whose_rows_other_code_computed_is_not_continued(
    tmp_path, reference, monkeypatch
):
    """Each row records the code that computed it (``code_digest``).  Where a stored row's is
    another (an edit that changes no setting can change results: a better certified bound once
    moved a Panda case's outcome and some hand errors under the same id), a rerun refuses
    before it runs or writes anything, naming both codes and the way out, also one that asks
    only for seeds past the stored ones; a row another code computed (a cluster worker with
    another version) is not written."""
    import shutil

    from neuroavoid.campaign import engine
    from neuroavoid.campaign.provenance import code_digest, host

    db = tmp_path / "c.db"
    shutil.copy(reference[0], db)
    con = sqlite3.connect(str(db))
    assert {c for (c,) in con.execute("SELECT DISTINCT code FROM cases")} == {code_digest()}
    assert {h for (h,) in con.execute("SELECT DISTINCT host FROM cases")} == {host()}
    con.close()
    assert run_campaign(SPEC, 13, db, workers=0).ran == 1  # this code's rows: continued
    con = sqlite3.connect(str(db))
    with con:
        con.execute("UPDATE cases SET code = 'feedfacefeedface' WHERE seed = 5")
    before = con.execute("SELECT COUNT(*) FROM cases").fetchone()[0]
    con.close()
    with pytest.raises(NeuroavoidError, match=r"1 by feedfacefeedface; this code is .*--db OTHER"):
        run_campaign(SPEC, 14, db, workers=0)
    with pytest.raises(NeuroavoidError, match=r"computed by other code"):
        run_campaign(SPEC, 2, db, workers=0, first_seed=13)
    con = sqlite3.connect(str(db))
    assert con.execute("SELECT COUNT(*) FROM cases").fetchone()[0] == before
    con.close()

    real = engine.run_one

    def another_worker(spec, seed):
        return {**real(spec, seed), "code": "0123456789abcdef"}

    monkeypatch.setattr(engine, "run_one", another_worker)
    fresh = tmp_path / "fresh.db"
    with pytest.raises(NeuroavoidError, match=r"seed 0 was computed by other code"):
        run_campaign(SPEC, 1, fresh, workers=0)
    con = sqlite3.connect(str(fresh))
    assert con.execute("SELECT COUNT(*) FROM cases").fetchone()[0] == 0
    con.close()
