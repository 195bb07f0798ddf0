"""Commands given impossible options or unreadable models end with one line naming the value
and the fix (exit 2), never a traceback or an unbounded allocation."""

from __future__ import annotations

import pytest

from neuroavoid.cli import main


@pytest.fixture()
def models(tmp_path):
    bad = tmp_path / "missing_mesh.xml"
    bad.write_text('<mujoco><worldbody><geom type="mesh" mesh="nope"/></worldbody></mujoco>')
    (tmp_path / "empty.xml").write_text("")
    (tmp_path / "not.xml").write_text("not xml at all")
    return tmp_path


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["case", "pa10-crossing", "--seed", "-1", "--out", "{tmp}/c", "--no-video"], "seed"),
        (["arm", "{tmp}/missing_mesh.xml", "--ee", "ee"], "cannot compile"),
        (["arm", "{tmp}/empty.xml", "--ee", "ee"], "cannot read"),
        (["arm", "{tmp}/not.xml", "--ee", "ee"], "cannot read"),
        (["arm", "{tmp}", "--ee", "ee"], "is a folder"),
        (["place", "pa10-crossing", "--link", "forearm", "--sample", "1e-9"], "--sample"),
        (["place", "pa10-crossing", "--link", "forearm", "--step", "1e-4"], "--step"),
        (
            [
                "place",
                "pa10-crossing",
                "--link",
                "forearm",
                "--grid",
                "1",
                "-1",
                "1",
                "-1",
                "1",
                "-1",
            ],
            "low <= high",
        ),  # fmt: skip
    ],
)
def test_refused_with_one_line(models, capsys, argv, message):
    argv = [a.replace("{tmp}", str(models)) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("neuroavoid: error:") and message in err, err
    assert "Traceback" not in err


@pytest.mark.parametrize("speed", ["nan", "inf", "-1", "0"])
def test_view_refuses_a_speed_that_is_not_a_finite_factor(capsys, speed):
    """Refused before a window opens (a NaN speed reached the viewer and crashed at exit)."""
    assert main(["view", "pa10-crossing", "--speed", speed]) == 2
    assert "--speed" in capsys.readouterr().err


def test_duration_must_be_whole_control_periods():
    import dataclasses

    from neuroavoid.errors import ParameterError
    from neuroavoid.sim.scenario import load_scenario

    scenario = load_scenario("pa10-crossing")
    with pytest.raises(ParameterError, match=r"1\.5 ticks\); give 0\.001 s or 0\.002 s"):
        dataclasses.replace(scenario, duration=0.0015)
    assert dataclasses.replace(scenario, duration=0.1 + 0.2).duration > 0.3  # rounding kept


@pytest.mark.parametrize("kind", ["folder", "missing-parent", "read-only"])
def test_db_failures_name_their_cause(tmp_path, capsys, kind):
    import os

    db = {"folder": tmp_path, "missing-parent": tmp_path / "no" / "c.db"}.get(kind)
    if kind == "read-only":
        db = tmp_path / "c.db"
        db.write_bytes(b"")
        os.chmod(db, 0o444)
        if os.access(db, os.W_OK):
            pytest.skip("running as a user who can write read-only files (root)")
    code = main(["campaign", "pa10-crossing", "--cases", "1", "--db", str(db), "--quiet"])
    assert code == 2
    err = capsys.readouterr().err
    expected = {
        "folder": "is a folder",
        "missing-parent": "does not exist",
        "read-only": "read-only",
    }
    assert expected[kind] in err, err


def test_atomic_outputs_get_the_mode_of_a_plain_file(tmp_path):
    """metrics.json, log.npz and the reports are written through a temporary file (mkstemp:
    0600); they end with the mode a plain open() gives (0666 less the umask), as the figures."""
    import os

    from neuroavoid.report.outputs import atomic_path

    umask = os.umask(0o022)
    try:
        with atomic_path(tmp_path / "metrics.json") as tmp:
            tmp.write_text("{}")
        (tmp_path / "plain.txt").write_text("x")
    finally:
        os.umask(umask)
    mode = (tmp_path / "metrics.json").stat().st_mode & 0o777
    assert mode == (tmp_path / "plain.txt").stat().st_mode & 0o777 == 0o644
