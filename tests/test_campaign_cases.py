"""A campaign's cases: none starts in the arm's fixed base, a scenario file's text travels with
each case to the workers (they need not see the submitting machine's files), and a case that
could not run (an ``error`` row) runs again on the next call."""

from __future__ import annotations

import pickle
import shutil
import sqlite3

import mujoco
import numpy as np
import pytest

from neuroavoid.arm.bodies import arm_collision_geoms, base_collision_geoms
from neuroavoid.campaign import engine
from neuroavoid.campaign.cases import random_case
from neuroavoid.campaign.engine import CampaignSpec, run_campaign, run_one
from neuroavoid.sim.build import build_simulation
from neuroavoid.sim.scenario import SCENARIO_DIR


@pytest.mark.parametrize("seed", [456, 602, 0, 1, 2, 3])
def test_no_case_starts_inside_the_base(seed):
    """Seeds 456 and 602 once started inside the PA10's pedestal (a contact at t = 0 that no
    controller can avoid); every drawn case now starts clear of the base, by MuJoCo's own
    distance between the obstacle's geom and each base geom."""
    sim = build_simulation(random_case(seed))
    mujoco.mj_forward(sim.model, sim.data)
    base = base_collision_geoms(sim.model, sim.arm.joint_ids)
    assert base, "the PA10 has a pedestal"
    fromto = np.zeros(6)
    for ob in sim.obstacle_geoms:
        for g in base:
            assert mujoco.mj_geomDistance(sim.model, sim.data, ob, g, 1.0, fromto) > 0.0


@pytest.mark.parametrize("seed", [8636, 366, 0, 1])
def test_no_case_starts_inside_or_touching_a_link(seed):
    """Seed 8636 once drew a 14 cm hull 15 cm from the upper arm's axis, 11.2 mm inside it at
    t = 0 (an error row that failed the campaign's gate); 366 was another draw that near.  Every
    drawn case now starts clear of every collision geom of the arm, by MuJoCo's distance."""
    sim = build_simulation(random_case(seed))
    mujoco.mj_forward(sim.model, sim.data)
    arm = arm_collision_geoms(sim.model, sim.arm.joint_ids)
    assert len(arm) >= 3  # the PA10's moving collision geoms
    fromto = np.zeros(6)
    nearest = min(
        mujoco.mj_geomDistance(sim.model, sim.data, ob, g, 1.0, fromto)
        for ob in sim.obstacle_geoms
        for g in arm
    )
    assert nearest > 0.0, nearest


@pytest.mark.slow
def test_the_scenario_text_travels_with_the_case(tmp_path):
    """A spec of a scenario file carries its text: a worker that cannot see the file (here: it
    is gone) runs the case from the text, and the pickled spec (what a process pool or a Dask
    worker receives) holds it."""
    path = tmp_path / "mine.toml"
    shutil.copy(SCENARIO_DIR / "pa10-crossing.toml", path)
    spec = CampaignSpec(str(path))
    cid = spec.campaign_id()
    path.unlink()
    shipped = pickle.loads(pickle.dumps(spec))
    assert shipped.text == spec.text and shipped.campaign_id() == cid
    row = run_one(shipped, 3)
    assert row["status"] != "error", row["reason"]


def test_error_rows_run_again(tmp_path, monkeypatch):
    """A case stored as ``error`` is no result: the next call runs it again and its new row
    replaces the error; the other rows stay as they are."""
    calls = []

    def flaky(spec, seed):
        calls.append(seed)
        bad = seed == 1 and calls.count(1) == 1
        return {"seed": seed, "status": "error" if bad else "pass", "version": "test",
                "reason": "worker could not start" if bad else ""}  # fmt: skip

    monkeypatch.setattr(engine, "run_one", flaky)
    db = tmp_path / "c.db"
    first = run_campaign(CampaignSpec("pa10-crossing"), 3, db, workers=0)
    assert first.counts == {"pass": 2, "error": 1}
    again = run_campaign(CampaignSpec("pa10-crossing"), 3, db, workers=0)
    assert sorted(calls[:3]) == [0, 1, 2] and calls[3:] == [1] and again.ran == 1
    assert again.counts == {"pass": 3}
    con = sqlite3.connect(str(db))
    assert con.execute("SELECT COUNT(*) FROM cases").fetchone()[0] == 3


def test_a_contact_of_the_base_alone_is_drawn_as_a_contact():
    """A case whose only contact was the base (its links stayed 40 mm clear) is drawn at 0 on
    the clearance axis, not at +40 mm among the passes; the others where they are."""
    from neuroavoid.campaign.report import _drawn

    base_only = {"status": "unavoidable", "min_clearance_m": 0.04, "contact_steps": 12}
    link = {"status": "fail", "min_clearance_m": -0.003, "contact_steps": 5}
    clear = {"status": "pass", "min_clearance_m": 0.02, "contact_steps": 0}
    assert (_drawn(base_only), _drawn(link), _drawn(clear)) == (0.0, -0.003, 0.02)


@pytest.mark.slow
def test_rows_hold_the_degradation_metrics(tmp_path):
    """Each neuroavoid row holds the command step, the tick cost, the hand's error while (8)
    had no solution and the time back within 1 mm, as the run's metrics give them."""
    from neuroavoid.campaign.cases import random_case
    from neuroavoid.sim.runner import run

    db = tmp_path / "c.db"
    run_campaign(CampaignSpec("pa10-crossing"), 1, db, workers=0, first_seed=1)
    con = sqlite3.connect(str(db))
    row = con.execute(
        "SELECT max_command_step_radps, tick_p50_us, infeasible_position_error_m, "
        "recovery_time_s FROM cases WHERE seed = 1"
    ).fetchone()
    m = run(random_case(1)).metrics
    assert row[0] == m["max_joint_velocity_step_radps"] and row[1] > 0
    assert row[2] == m["infeasible_position_error_m"] and row[3] == m["recovery_time_s"]
