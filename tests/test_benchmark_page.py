"""scripts/benchmark.py's page: a campaign short of the asked cases (or not run at all) says
so, an arm without a database says it was not run, and the versions that produced the rows
are named."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from neuroavoid.campaign.engine import CampaignSpec, run_campaign

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "benchmark.py"


def _script():
    spec = importlib.util.spec_from_file_location("benchmark_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_page_states_what_the_databases_hold(tmp_path):
    bench = _script()
    result = run_campaign(CampaignSpec("pa10-crossing"), 2, tmp_path / "pa10.db", workers=0)
    assert result.ran == 2
    text = bench.page(["pa10", "panda"], tmp_path, 5)
    cid = CampaignSpec("pa10-crossing").campaign_id()
    mink = CampaignSpec("pa10-crossing", controller="mink").campaign_id()
    assert f"Not yet 5 cases: {cid} (neuroavoid, 2 of 5), {mink} (mink, 0 of 5)." in text
    assert f"Not run yet at this scale (no {tmp_path / 'panda.db'})" in text
    assert "## pa10" in text and "## panda" in text
    assert "mujoco " in text and "numpy " in text and "Python " in text  # the versions line
    # asked for what is there: only the campaign that never ran is short
    assert f"Not yet 2 cases: {mink} (mink, 0 of 2)." in bench.page(["pa10"], tmp_path, 2)
    assert "earlier defaults" not in text  # only the current campaign is in the database
    # a campaign the code no longer defines (here: other scenario text) is named as such
    from neuroavoid.sim.scenario import SCENARIO_DIR

    other = (SCENARIO_DIR / "pa10-crossing.toml").read_text() + "\n# another campaign\n"
    old = CampaignSpec("pa10-crossing", text=other)
    assert run_campaign(old, 1, tmp_path / "pa10.db", workers=0).ran == 1
    assert f"{old.campaign_id()}: campaigns of earlier defaults" in bench.page(
        ["pa10"], tmp_path, 2
    )


def test_the_page_says_how_far_two_campaigns_cases_are_apart():
    """Two campaigns' cases compared from their stored params: the same, an obstacle that
    starts elsewhere on the same path (how far, in um), or another path; no shared seed."""
    import json
    import math

    bench = _script()
    row = {"origin": [0.1, 0.2, 0.3], "velocity": [0.0, 0.05, 0.0], "shape": "hull",
           "size": [], "vertices": [[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]]}  # fmt: skip
    moved = {**row, "origin": [0.1 + 3e-6, 0.2, 0.3 + 4e-6]}
    other = {**row, "velocity": [0.0, 0.06, 0.0]}
    a, b, c = (json.dumps(r) for r in (row, moved, other))
    assert bench._moved(a, a) == 0.0
    assert math.isclose(bench._moved(a, b), 5e-6, rel_tol=1e-9)
    assert bench._moved(a, c) == math.inf
    ids = {"neuroavoid": "N", "mink": "M"}
    assert "Every seed's case is the same" in bench._moved_note([0.0, 0.0], ids)
    note = bench._moved_note([0.0, bench._moved(a, b), bench._moved(a, c)], ids)
    assert "not exactly the same" in note and "largest 5.0 um" in note
    assert "in 1 seeds the path, shape or size differ" in note
    assert "No seed is in both campaigns" in bench._moved_note([], ids)
