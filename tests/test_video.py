"""The headless video: worker processes give the frames one process gives, options, Ctrl-C."""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import sys
import time

import imageio.v2 as imageio
import numpy as np
import pytest

from neuroavoid.cli import main
from neuroavoid.errors import NeuroavoidError
from neuroavoid.report import video
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario


def _short(tmp_path, duration: float):
    scenario = load_scenario("pa10-crossing")
    text = open(scenario.source).read()
    text = text.replace("duration = 10.0", f"duration = {duration}")
    text = text.replace('model = "pa10/scene.xml"', f'model = "{scenario.model_path}"')
    path = tmp_path / "short.toml"
    path.write_text(text)
    return path


def _frames(path):
    return np.stack([f for f in imageio.get_reader(path)])  # (its length is unknown: inf)


def test_parse_size():
    assert video.parse_size("640x480") == (640, 480)
    assert video.parse_size("320X240") == (320, 240)
    for bad in ("640", "641x480", "axb", "8x8", "8000x480"):
        with pytest.raises(NeuroavoidError):
            video.parse_size(bad)


@pytest.mark.slow
def test_workers_render_the_frames_one_process_renders(tmp_path, monkeypatch):
    """Frames split across two worker processes (each with its own renderer), written in
    order: the same video as one process renders; the still is the middle frame."""
    sc = dataclasses.replace(load_scenario("pa10-crossing"), duration=2.0)
    result = run(sc)
    monkeypatch.setattr(video, "MIN_POOL_FRAMES", 0)
    kw = {"fps": 15, "width": 320, "height": 240}
    n1 = video.render_video(result.simulation, result.log, tmp_path / "one.mp4", workers=1, **kw)
    n2 = video.render_video(
        result.simulation, result.log, tmp_path / "two.mp4", workers=2,
        still=tmp_path / "still.png", **kw,
    )  # fmt: skip
    assert n1 == n2 == video.frame_count(2.0, 15) == 30
    one, two = _frames(tmp_path / "one.mp4"), _frames(tmp_path / "two.mp4")
    assert one.shape == two.shape == (30, 240, 320, 3)
    assert np.abs(one.astype(int) - two.astype(int)).mean() < 1.0
    assert one[0].std() > 5  # not blank
    assert np.abs(one[5].astype(int) - one[25].astype(int)).mean() > 0.5  # the arm moves
    still = imageio.imread(tmp_path / "still.png")
    assert np.abs(still.astype(int) - one[15].astype(int)).mean() < 3.0
    assert not list(tmp_path.glob("*.part.mp4"))


@pytest.mark.slow
def test_cli_video_options(tmp_path):
    out = tmp_path / "out"
    args = ["run", str(_short(tmp_path, 1.0)), "--out", str(out), "--quiet"]
    assert main([*args, "--video-fps", "12", "--video-size", "320x240"]) == 0
    frames = _frames(out / "video.mp4")
    assert frames.shape == (12, 240, 320, 3)
    assert (out / "figures" / "still.png").is_file()
    with pytest.raises(SystemExit) as exc:
        main([*args, "--force", "--video-size", "641x480"])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        main([*args, "--force", "--video-fps", "0"])
    assert exc.value.code == 2


@pytest.mark.slow
def test_ctrl_c_while_rendering_removes_the_partial_video_and_keeps_the_rest(tmp_path):
    """Ctrl-C once the first frames are written: 4 s at 30 fps is 120 frames (rendered by the
    worker processes, as MIN_POOL_FRAMES is 90), seconds of rendering left at the signal."""
    assert video.frame_count(4.0, 30) >= video.MIN_POOL_FRAMES
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "neuroavoid.cli", "run", str(_short(tmp_path, 4.0)),
           "--out", str(out), "--quiet"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (out / "video.part.mp4").exists():  # rendering has begun
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "rendering did not start"
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, (stdout, stderr)
    assert "video interrupted" in stderr
    assert not (out / "video.mp4").exists() and not (out / "video.part.mp4").exists()
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["video"] == "interrupted"
    assert (out / "log.npz").is_file() and (out / "figures").is_dir()
    listed = json.loads((out / ".neuroavoid-run.json").read_text())["files"]
    assert "metrics.json" in listed and "video.mp4" not in listed
