"""neuroavoid view: one line and exit 2 without a display; under Xvfb (skipped, with the
reason, where Xvfb or ImageMagick's `import` is missing) the live run and the replay of a
saved run open MuJoCo's viewer, whose window a screenshot shows drawn, and Ctrl-C then closes
it (exit 0, and the summary line)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest

from neuroavoid.errors import NeuroavoidError
from neuroavoid.sim.scenario import load_scenario

CLI = [sys.executable, "-m", "neuroavoid.cli"]


def _env(**extra) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.update(extra)
    return env


def test_no_display_is_one_line_and_exit_2():
    proc = subprocess.run([*CLI, "view", "pa10-crossing"], env=_env(), capture_output=True,
                          text=True, timeout=60)  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("neuroavoid: error: no display"), lines


@pytest.fixture
def xvfb():
    if shutil.which("Xvfb") is None or shutil.which("import") is None:
        pytest.skip("Xvfb and ImageMagick's import are needed (apt-get install xvfb imagemagick)")
    server = subprocess.Popen(["Xvfb", "-displayfd", "1", "-screen", "0", "1280x1024x24",
                               "-nolisten", "tcp"], stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        display = ":" + server.stdout.readline().strip()  # type: ignore[union-attr]
        yield display
    finally:
        server.terminate()
        server.wait(timeout=10)


def _scene_shown(display: str, shot: Path, deadline: float, proc: subprocess.Popen) -> np.ndarray:
    """Screenshots until the viewer's middle (between its panels) shows the scene; fails at once
    where the view ended before (its window is gone)."""
    while time.monotonic() < deadline:
        time.sleep(0.5)
        if proc.poll() is not None:
            stdout, stderr = proc.communicate()
            raise AssertionError(f"the view ended (exit {proc.returncode}) before a screenshot "
                                 f"showed the scene: {stdout!r} {stderr[-2000:]!r}")  # fmt: skip
        run = subprocess.run(["import", "-display", display, "-window", "root", str(shot)],
                             capture_output=True, timeout=30)  # fmt: skip
        if run.returncode != 0:
            continue
        image = np.asarray(imageio.imread(shot)).astype(float)
        if image.ndim == 2:  # a uniform screen is saved as grey
            image = np.repeat(image[..., None], 3, axis=2)
        image = image[..., :3]
        middle = image[100:600, 300:520]
        blue = (middle[..., 2] > middle[..., 0] + 15).mean()  # the floor and the sky
        if middle.std() > 10 and blue > 0.3:
            return image
    raise AssertionError(f"the viewer never showed the scene (last screenshot: {shot})")


@pytest.mark.slow
def test_view_live_and_replay_under_xvfb(xvfb, tmp_path):
    text = open(load_scenario("pa10-crossing").source).read()
    model = load_scenario("pa10-crossing").model_path
    text = text.replace("duration = 10.0", "duration = 3.0")
    text = text.replace('model = "pa10/scene.xml"', f'model = "{model}"')
    toml = tmp_path / "short.toml"
    toml.write_text(text)
    env = _env(DISPLAY=xvfb)
    # --seconds counts from the window's opening; the scene showed about 1 s after it (4 to 6 s
    # after the start) on a 2-core machine with software OpenGL and two other busy processes,
    # 4.6 s after it at load 8, and the window draws on one core until it closes.
    seconds = "60"  # an upper bound: Ctrl-C closes each window once the scene is seen
    saved = [*CLI, "run", str(toml), "--out", str(tmp_path / "run"), "--no-video", "--quiet"]
    saved.append("--no-figures")  # the replay reads the log
    save = None  # the run the replay shows: saved while the live window stays open
    try:
        for name, args in (
            ("live", ["view", str(toml), "--seconds", seconds]),
            ("replay", ["view", "--log", str(tmp_path / "run"), str(toml), "--seconds", seconds,
                        "--loop"]),
        ):  # fmt: skip
            if name == "replay":
                assert save is not None and save.wait(timeout=120) == 0
            proc = subprocess.Popen([*CLI, *args], env=env, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True)  # fmt: skip
            try:
                image = _scene_shown(xvfb, tmp_path / f"{name}.png", time.monotonic() + 70, proc)
                assert image.std() > 10
                if name == "live":
                    save = subprocess.Popen(saved, env=env)
                    time.sleep(1.0)  # the run to replay starts while the live window is open
                proc.send_signal(signal.SIGINT)  # Ctrl-C: the viewer closes and says what it did
                stdout, stderr = proc.communicate(timeout=120)
            finally:
                if proc.poll() is None:
                    proc.kill()
                    proc.communicate()
            assert proc.returncode == 0, (stdout, stderr)
            assert ("viewed" if name == "live" else "replayed") in stdout
    finally:
        if save is not None and save.poll() is None:
            save.kill()
            save.wait()


def test_a_log_is_not_replayed_on_another_scenario(tmp_path):
    """A PA10 run's log given with the Panda's scenario (both arms have 7 joints, so the joint
    count let it through): refused with the scenario the log names."""
    import json

    from neuroavoid.report.view import scenario_of_log

    out = tmp_path / "run"  # what `run` writes of a PA10 run, as far as the replay reads it
    out.mkdir()
    (out / "metrics.json").write_text(json.dumps({"scenario": "pa10-crossing", "method": "smooth"}))
    with pytest.raises(NeuroavoidError, match=r"is of scenario 'pa10-crossing', not 'panda-cr"):
        scenario_of_log(out, "panda-crossing")
    assert scenario_of_log(out, "pa10-crossing").name == "pa10-crossing"
    assert scenario_of_log(out, None).name == "pa10-crossing"
