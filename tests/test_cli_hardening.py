"""The command line against its environment and its inputs: a bad ``MUJOCO_GL``, Ctrl-C while
it loads, a reader that closes the pipe, a file system that refuses, a device or a link where
a file goes, a damaged or foreign log to replay, an impossible time window.  Each is one line
on stderr and a clear exit code, never a traceback, and nothing of the user's is replaced."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from neuroavoid.cli import main
from neuroavoid.errors import NeuroavoidError
from neuroavoid.sim.scenario import load_scenario

CLI = [sys.executable, "-m", "neuroavoid.cli"]


def _cli(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=120,
                          env={**os.environ, **(env or {})})  # fmt: skip


def _short_run(tmp_path: Path, name: str = "run") -> Path:
    """A 0.05 s `pa10-crossing` run folder (log.npz, metrics.json)."""
    text = Path(load_scenario("pa10-crossing").source).read_text()
    scenario = tmp_path / "short.toml"
    scenario.write_text(text.replace("duration = 10.0", "duration = 0.05"))
    out = tmp_path / name
    assert main(["run", str(scenario), "--out", str(out), "--no-video", "--no-figures",
                 "--quiet"]) == 0  # fmt: skip
    return out


def test_a_bad_mujoco_gl_is_refused_in_one_line():
    """MuJoCo's bindings refuse to import with an unknown MUJOCO_GL (a RuntimeError raised at
    import): the command says which values work before it loads them."""
    done = _cli("list", env={"MUJOCO_GL": "bogus"})
    assert done.returncode == 2, done
    assert "Traceback" not in done.stderr
    assert "MUJOCO_GL='bogus'" in done.stderr and "egl" in done.stderr


def test_the_command_line_loads_mujoco_inside_main(monkeypatch, capsys):
    """`import neuroavoid.cli` (what the `neuroavoid` script runs first) loads neither MuJoCo
    nor numpy, so Ctrl-C while they load reaches main, which says so and exits 130."""
    code = "import sys, neuroavoid.cli; print(sorted({'mujoco', 'numpy'} & set(sys.modules)))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.stdout.strip() == "[]", done

    def interrupted() -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr("neuroavoid.cli.check_gl_backend", interrupted)
    assert main(["list"]) == 130
    assert "interrupted while loading; nothing was run" in capsys.readouterr().err

    def import_interrupted() -> None:  # what MuJoCo's bindings make of a Ctrl-C in their import
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise ImportError("initialization failed") from exc

    monkeypatch.setattr("neuroavoid.cli.check_gl_backend", import_interrupted)
    assert main(["list"]) == 130
    assert "interrupted while loading" in capsys.readouterr().err

    def broken() -> None:  # an ImportError of its own is not hidden
        raise ImportError("no module named x")

    monkeypatch.setattr("neuroavoid.cli.check_gl_backend", broken)
    with pytest.raises(ImportError, match="no module named x"):
        main(["list"])


def test_a_closed_pipe_ends_the_command_quietly():
    """`neuroavoid list | head -1`: the reader goes away; exit 141 (128 + SIGPIPE), no
    traceback."""
    proc = subprocess.Popen([*CLI, "list"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # before the command writes a line
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141, err
    assert "Traceback" not in err


def test_a_refusing_file_system_is_one_line(tmp_path):
    """An output folder below a file (NotADirectoryError from deep in the save) and a full
    device: the error names the path, exit 2."""
    (tmp_path / "afile").write_text("mine")
    done = _cli("arm", str(Path(load_scenario("pa10-crossing").model_path)), "--ee", "ee",
                "--picture", str(tmp_path / "afile" / "sub.png"))  # fmt: skip
    assert done.returncode == 2, done
    assert "Traceback" not in done.stderr and "afile" in done.stderr, done.stderr
    assert (tmp_path / "afile").read_text() == "mine"


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no named pipes on this system")
def test_a_special_file_or_a_link_is_never_replaced(tmp_path):
    """A file is written to a temporary name and renamed over its target: over a device, a
    pipe or a link that rename would replace it (`--csv /dev/full --force` once replaced the
    device by a plain file).  A named pipe and a link stand in for the device here: refused,
    and both are as they were."""
    from neuroavoid.campaign.engine import CampaignSpec, run_campaign

    db = tmp_path / "c.db"
    run_campaign(CampaignSpec("pa10-crossing"), 1, db, workers=0)
    fifo, link = tmp_path / "pipe.csv", tmp_path / "link.csv"
    os.mkfifo(fifo)
    link.symlink_to(tmp_path / "elsewhere.csv")
    for target in (fifo, link):
        for force in (["--force"], []):  # without --force: not the advice to pass it
            done = _cli("campaign-report", "--db", str(db), "--csv", str(target), *force)
            assert done.returncode == 2, done
            assert "not a plain file" in done.stderr and "Traceback" not in done.stderr
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert link.is_symlink() and not (tmp_path / "elsewhere.csv").exists()


def test_a_damaged_log_is_refused_before_the_viewer_opens(tmp_path):
    """A truncated log.npz: one error naming the file (it once raised BadZipFile)."""
    from neuroavoid.report.view import view_log

    out = _short_run(tmp_path)
    data = (out / "log.npz").read_bytes()
    (out / "log.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(NeuroavoidError, match=r"log\.npz.*cannot be read.*damaged"):
        view_log(out)


def test_a_log_is_not_replayed_on_another_model_under_the_same_name(tmp_path):
    """A scenario file named like the run's (`pa10-crossing`) but of another arm (the Panda,
    seven joints too): the scene digest in metrics.json tells them apart."""
    from neuroavoid.report.view import view_log

    out = _short_run(tmp_path)
    panda = Path(load_scenario("panda-crossing").source).read_text()
    fake = tmp_path / "fake.toml"
    fake.write_text(panda.replace('name = "panda-crossing"', 'name = "pa10-crossing"'))
    assert load_scenario(str(fake)).name == "pa10-crossing"
    with pytest.raises(NeuroavoidError, match="another model"):
        view_log(out, str(fake))


def test_an_impossible_crossing_window_is_refused():
    for window in (("5", "1"), ("nan", "1"), ("-1", "4"), ("2", "11")):
        done = _cli("place", "pa10-crossing", "--link", "forearm", "--window", *window)
        assert done.returncode == 2, (window, done)
        assert "--window" in done.stderr and "Traceback" not in done.stderr
