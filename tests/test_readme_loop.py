"""The README's own-loop snippet runs as written: the Menagerie Panda holds its hand while a box
glides through its forearm, and the box never touches the arm (MuJoCo's contacts after every
``mj_step``); the same block without avoidance is hit (the scene is a real test)."""

from __future__ import annotations

import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_loop() -> str:
    """The first python block under the README's "In your own loop" heading."""
    text = README.read_text(encoding="utf-8")
    section = text[text.index("## In your own loop") :]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def _run(code: str, monkeypatch) -> tuple[int, float]:
    """Execute ``code``; count the physics steps with a box-arm contact, and the hand's
    largest distance from where it started [m]."""
    counted = {"steps": 0}
    step = mujoco.mj_step

    def counting_step(model, data, *args):
        step(model, data, *args)
        box = model.geom("box_geom").id
        for c in data.contact[: data.ncon]:
            other = c.geom2 if c.geom1 == box else c.geom1 if c.geom2 == box else -1
            if other >= 0 and model.body(int(model.geom_bodyid[other])).name.startswith("link"):
                counted["steps"] += 1
                break

    monkeypatch.setattr(mujoco, "mj_step", counting_step)
    scope: dict = {}
    exec(compile(code, str(README), "exec"), scope)
    data = scope["data"]
    hand0, _ = scope["target"](0.0)
    drift = float(np.linalg.norm(data.site("attachment_site").xpos - hand0))
    assert data.time >= 3.0
    return counted["steps"], drift


@pytest.mark.slow
def test_the_readme_loop_runs_as_written_and_keeps_the_box_off(monkeypatch):
    code = readme_loop()
    assert "crossing_box_scene()" in code and "ctrl.step(data, target_pos, target_vel)" in code
    hits, drift = _run(code, monkeypatch)
    assert hits == 0
    assert drift < 5e-3, drift
    unguarded = code.replace(
        "ControllerConfig(d1=0.03, d2=0.08)", 'ControllerConfig(method="none")'
    )
    assert unguarded != code
    hits, _ = _run(unguarded, monkeypatch)
    assert hits > 50, hits  # measured: 148 contact steps from 2.16 s
