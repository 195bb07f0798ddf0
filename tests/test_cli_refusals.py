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
