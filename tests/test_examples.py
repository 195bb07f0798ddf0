"""The examples ship in the package: ``neuroavoid examples`` lists every module of
``neuroavoid/examples``, and they run with ``python -m`` from a folder outside the checkout."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from neuroavoid.cli import main
from neuroavoid.examples import EXAMPLES

FOLDER = Path(__file__).resolve().parents[1] / "neuroavoid" / "examples"


def test_the_command_lists_every_shipped_example(capsys):
    assert main(["examples"]) == 0
    out = capsys.readouterr().out
    shipped = {p.stem for p in FOLDER.glob("*.py") if p.stem != "__init__"}
    assert set(EXAMPLES) == shipped
    for name in shipped:
        assert f"python -m neuroavoid.examples.{name} " in out


def _example(name: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl"}
    return subprocess.run(
        [sys.executable, "-m", f"neuroavoid.examples.{name}", *args],
        cwd=cwd, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip


@pytest.mark.slow
def test_examples_run_from_outside_the_checkout(tmp_path):
    """The own-loop ball (the arm avoids it: 0 contact steps) and the scene's throw check (the
    arm held still: the ball hits the forearm, link5)."""
    done = _example("own_loop", "--method", "smooth", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "method=smooth arm_ball_contact_steps=0 " in done.stdout, done.stdout
    done = _example("scene", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "first arm contact at t = " in done.stdout and "'link5'" in done.stdout, done.stdout


@pytest.mark.slow
def test_the_iiwa_example_passes_its_own_assertion(tmp_path):
    """The iiwa example ends with ``assert_collision_free`` (self-contact included): its start
    pose is far enough from the model's link5/link7 self-contact (joint 6 at about 1.79 rad)
    that the free null-space motion does not fold the wrist into link5 (from joint 6 at
    1.0 rad it did: 941 self-contact ticks)."""
    done = _example("iiwa", cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "collision-free" in done.stdout and "contact steps 0," in done.stdout, done.stdout
