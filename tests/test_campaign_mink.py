"""mink in the controller's place in a campaign (``--controller mink``): its rows go into the
same database under their own campaign id (which names the controller and its resolved
configuration), and ``campaign-report --compare`` puts the controllers side by side; a database
written before these columns existed still opens and reports."""

from __future__ import annotations

import sqlite3

import pytest

from neuroavoid.campaign.db import connect
from neuroavoid.campaign.engine import CampaignSpec, run_campaign
from neuroavoid.cli import main
from neuroavoid.errors import NeuroavoidError


def test_a_campaigns_id_follows_the_controllers_resolved_defaults(monkeypatch):
    """The id names what was tested: the same spec gives the same id; mink's differs; and a
    default changed in the code (not in the scenario's file), or a new version of the case
    generator, gives a new id, so that rows of the old code never join the new campaign's.
    mink's id follows them too: its cases are aimed at the arm's motion without obstacles,
    which neuroavoid's controller computes with its whole configuration."""
    from dataclasses import replace

    import neuroavoid.campaign.cases as cases

    spec = CampaignSpec("pa10-crossing")
    before = spec.campaign_id()
    assert CampaignSpec("pa10-crossing").campaign_id() == before
    assert CampaignSpec("pa10-crossing", controller="mink").campaign_id() != before
    assert spec.scenario_hash() == CampaignSpec("pa10-crossing").scenario_hash()

    load = cases._load_base

    def other_default(name, text=""):
        base = load(name, text)
        return replace(base, controller=replace(base.controller, self_d2=0.04))

    mink = CampaignSpec("pa10-crossing", controller="mink")
    mink_before = mink.campaign_id()
    monkeypatch.setattr(cases, "_load_base", other_default)
    assert spec.scenario_hash() == CampaignSpec("pa10-crossing").scenario_hash()
    assert spec.campaign_id() != before
    assert mink.campaign_id() != mink_before  # self-collision moves the nominal motion

    def other_d2(name, text=""):
        base = load(name, text)
        return replace(base, controller=replace(base.controller, d2=base.controller.d2 + 0.01))

    monkeypatch.setattr(cases, "_load_base", other_d2)
    assert mink.campaign_id() != mink_before  # its detection distance
    monkeypatch.undo()
    assert spec.campaign_id() == before
    monkeypatch.setattr(cases, "GENERATOR", cases.GENERATOR + 1)  # other cases for some seeds
    assert spec.campaign_id() != before


@pytest.mark.slow
def test_mink_cases_go_beside_neuroavoids(tmp_path, capsys):
    pytest.importorskip("mink", reason="mink is the bench extra: pip install -e '.[bench]'")
    db = tmp_path / "c.db"
    ours = run_campaign(CampaignSpec("pa10-crossing"), 2, db, workers=0)
    theirs = run_campaign(CampaignSpec("pa10-crossing", controller="mink"), 2, db, workers=0)
    assert ours.campaign != theirs.campaign
    assert sum(theirs.counts.values()) == 2 and "error" not in theirs.counts, theirs.counts
    con = sqlite3.connect(str(db))
    rows = con.execute(
        "SELECT status, contact_steps, first_contact_t, tick_p50_us, max_command_step_radps "
        "FROM cases WHERE campaign = ?",
        (theirs.campaign,),
    ).fetchall()
    for status, contacts, first, tick, step in rows:
        assert status in ("pass", "fail", "infeasible", "unavoidable")
        assert (contacts > 0) == (status != "pass") == (first is not None)
        assert tick > 0 and step >= 0
    assert con.execute("SELECT controller FROM campaigns ORDER BY controller").fetchall() == [
        ("mink",), ("neuroavoid",)]  # fmt: skip
    assert main(["campaign-report", "--db", str(db), "--compare"]) == 0
    out = capsys.readouterr().out
    assert f"| {ours.campaign} | neuroavoid | pa10-crossing" in out
    assert f"| {theirs.campaign} | mink | pa10-crossing" in out
    assert "seeds tested by every campaign: 2" in out


@pytest.mark.slow
def test_the_peer_truths_cull_changes_no_row():
    """The peer loop's ground truth leaves out the pairs whose bounding spheres are too far
    apart to matter: its row is the full scan's, field by field (the tick's time aside).
    iiwa14 seed 1 (46 arm geoms) has contacts of a link while the case's clearance is already
    below zero: a cull that compares with the clearance alone misses them (974 -> 858 steps)."""
    pytest.importorskip("mink", reason="mink is the bench extra: pip install -e '.[bench]'")
    from neuroavoid.campaign.cases import random_case
    from neuroavoid.campaign.peers import mink_case

    scenario = random_case(1, "iiwa14-crossing")
    broad, full = mink_case(scenario), mink_case(scenario, truth="full")
    assert full["contact_steps"] > 0 and full["min_clearance_m"] < 0
    broad.pop("tick_p50_us"), full.pop("tick_p50_us")
    assert broad == full
    with pytest.raises(NeuroavoidError, match="truth must be 'broad' or 'full'"):
        mink_case(scenario, truth="none")


def test_a_database_from_before_the_new_columns_opens_and_reports(tmp_path, capsys):
    """The first schema (no controller, command-step or tick columns): writing to it adds
    them, and its rows read as neuroavoid's."""
    db = tmp_path / "old.db"
    con = sqlite3.connect(str(db))
    con.executescript(
        "CREATE TABLE campaigns (id TEXT PRIMARY KEY, scenario TEXT, scenario_hash TEXT, "
        "shapes TEXT, speed_lo REAL, speed_hi REAL, version TEXT, created TEXT);"
        "CREATE TABLE cases (campaign TEXT NOT NULL REFERENCES campaigns(id), seed INTEGER NOT "
        "NULL, status TEXT, reason TEXT, first_contact_t REAL, first_contact_link TEXT, "
        "first_contact_obstacle TEXT, min_clearance_m REAL, min_clearance_per_link TEXT, "
        "max_position_error_m REAL, infeasible_ticks INTEGER, unsafe_ticks INTEGER, "
        "lagging_ticks INTEGER, contact_steps INTEGER, shape TEXT, size_m REAL, speed_mps "
        "REAL, params TEXT, wall_s REAL, version TEXT, scenario_hash TEXT, PRIMARY KEY "
        "(campaign, seed));"
        "INSERT INTO campaigns VALUES ('abc', 'pa10-crossing', 'h', 'polytopes', 0.03, 0.1, "
        "'0', 't');"
        "INSERT INTO cases (campaign, seed, status, max_position_error_m, wall_s) VALUES "
        "('abc', 0, 'pass', 0.001, 1.0);"
    )
    con.commit()
    con.close()
    assert main(["campaign-report", "--db", str(db), "--compare"]) == 0
    assert "| abc | neuroavoid | pa10-crossing (polytopes) | 1 |" in capsys.readouterr().out
    connect(db).close()  # opened to write: the new columns are added
    con = sqlite3.connect(str(db))
    cols = {row[1] for row in con.execute("PRAGMA table_info(cases)")}
    assert {"max_command_step_radps", "tick_p50_us", "infeasible_position_error_m",
            "recovery_time_s"} <= cols  # fmt: skip
    assert con.execute("SELECT controller FROM campaigns").fetchall() == [("neuroavoid",)]
