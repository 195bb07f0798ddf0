"""Output folders: --force replaces only what an earlier run wrote, and nothing is lost when a
run is refused."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from neuroavoid.cli import main
from neuroavoid.report.outputs import MANIFEST
from neuroavoid.sim.scenario import load_scenario


def _short_scenario(folder: Path) -> Path:
    text = Path(load_scenario("pa10-crossing").source).read_text()
    path = folder / "short.toml"
    path.write_text(text.replace("duration = 10.0", "duration = 0.05"))
    return path


def _run(scenario: Path, out: Path, *extra: str) -> int:
    return main(["run", str(scenario), "--out", str(out), "--no-video", "--quiet", *extra])


@pytest.mark.slow
def test_force_replaces_a_previous_run_and_lists_its_files(tmp_path):
    scenario = _short_scenario(tmp_path)
    out = tmp_path / "out"
    assert _run(scenario, out) == 0
    listed = json.loads((out / MANIFEST).read_text())["files"]
    assert "metrics.json" in listed and "log.npz" in listed
    assert any(f.startswith("figures/") for f in listed)
    assert _run(scenario, out) == 2  # not empty, no --force
    (out / "figures" / "fig2_paths.png").unlink(missing_ok=True)  # a file the user deleted
    assert _run(scenario, out, "--force") == 0
    assert sorted(json.loads((out / MANIFEST).read_text())["files"]) == sorted(listed)


@pytest.mark.slow
def test_force_never_deletes_files_it_did_not_write(tmp_path, monkeypatch, capsys):
    """The scenario's own folder, the current directory, a folder with a user's file in it:
    --force refuses, and every file is still there."""
    scenario = _short_scenario(tmp_path)
    (tmp_path / "notes.txt").write_text("mine")
    before = sorted(p.name for p in tmp_path.iterdir())
    assert _run(scenario, tmp_path, "--force") == 2
    assert "was not written by neuroavoid" in capsys.readouterr().err
    monkeypatch.chdir(tmp_path)
    assert _run(scenario, Path("."), "--force") == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    out = tmp_path / "out"
    assert _run(scenario, out) == 0
    (out / "my_scenario.toml").write_text("mine too")
    assert _run(scenario, out, "--force") == 2
    assert "holds files no neuroavoid run wrote (['my_scenario.toml'])" in capsys.readouterr().err
    assert (out / "my_scenario.toml").read_text() == "mine too"


@pytest.mark.slow
def test_a_refused_scenario_leaves_the_previous_results(tmp_path):
    scenario = _short_scenario(tmp_path)
    out = tmp_path / "out"
    assert _run(scenario, out) == 0
    metrics = (out / "metrics.json").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(scenario.read_text().replace("d1 = 0.05", "d1 = 0.5"))
    assert "d1 = 0.5" in bad.read_text()
    assert _run(bad, out, "--force") == 2
    assert (out / "metrics.json").read_text() == metrics


@pytest.mark.parametrize("kind", ["file", "symlink"])
def test_out_that_is_not_a_folder_is_refused_before_running(tmp_path, kind, capsys):
    scenario = _short_scenario(tmp_path)
    target = tmp_path / "target"
    if kind == "file":
        target.write_text("x")
    else:
        (tmp_path / "real").mkdir()
        target.symlink_to(tmp_path / "real")
    assert _run(scenario, target, "--force") == 2
    assert ("is a file" if kind == "file" else "symbolic link") in capsys.readouterr().err


@pytest.mark.slow
def test_force_with_a_relative_out_removes_what_the_previous_run_listed(tmp_path, monkeypatch):
    """A relative --out (the common case): a file the previous run listed but this run does
    not write (here a stand-in for an earlier video) is removed, not carried over."""
    scenario = _short_scenario(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert _run(scenario, Path("out")) == 0
    manifest = json.loads((tmp_path / "out" / MANIFEST).read_text())
    (tmp_path / "out" / "video.mp4").write_text("an earlier run's video")
    manifest["files"].append("video.mp4")
    (tmp_path / "out" / MANIFEST).write_text(json.dumps(manifest))
    assert _run(scenario, Path("out"), "--force") == 0
    assert not (tmp_path / "out" / "video.mp4").exists()
    assert "video.mp4" not in json.loads((tmp_path / "out" / MANIFEST).read_text())["files"]


@pytest.mark.slow
def test_a_second_command_into_the_same_folder_is_refused_while_the_first_runs(tmp_path, capsys):
    """Two runs into one folder would mix their files: while one command holds the folder
    (the lock is held for its whole run), another is refused, and nothing of the first's is
    touched; once it is done, the folder is free again and the lock file is gone."""
    import os

    from neuroavoid.report.outputs import LOCK, locked

    out = tmp_path / "out"
    args = ["run", "pa10-crossing", "--no-video", "--quiet", "--out", str(out)]
    with locked(out):  # as a first command would, for its whole run (before it writes)
        assert main(args) == 2
        err = capsys.readouterr().err
        assert "in use by another neuroavoid command" in err and str(os.getpid()) in err
        assert sorted(p.name for p in out.iterdir()) == [LOCK]  # the second wrote nothing
    assert not out.exists()  # the lock's holder created the folder and left it empty
    assert main(args) == 0  # free again
    assert not (out / LOCK).exists() and (out / "metrics.json").exists()


@pytest.mark.slow
def test_a_file_saved_into_out_during_a_run_is_not_in_its_manifest(tmp_path, monkeypatch, capsys):
    """A file the user saves into --out while the run writes its outputs is not listed, so the
    next --force refuses the folder instead of deleting it."""
    import neuroavoid.report.save as save

    scenario = _short_scenario(tmp_path)
    out = tmp_path / "out"
    write_log = save.write_log

    def write_log_while_the_user_saves(path, log):
        write_log(path, log)
        (out / "my_notes.txt").write_text("saved meanwhile")

    monkeypatch.setattr(save, "write_log", write_log_while_the_user_saves)
    assert _run(scenario, out) == 0
    listed = json.loads((out / MANIFEST).read_text())["files"]
    assert "my_notes.txt" not in listed and "log.npz" in listed and "metrics.json" in listed
    monkeypatch.setattr(save, "write_log", write_log)
    assert _run(scenario, out, "--force") == 2
    assert "my_notes.txt" in capsys.readouterr().err
    assert (out / "my_notes.txt").read_text() == "saved meanwhile"
