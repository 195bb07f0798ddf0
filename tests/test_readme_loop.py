"""The README's own-loop snippet runs as written: the Menagerie Panda holds its hand while a box
glides through its forearm, and the box never touches the arm (MuJoCo's contacts after every
``mj_step``); the same block without avoidance is hit (the scene is a real test).  The runner
here also serves tests/test_packaging.py, which runs the snippet with an installed wheel."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"

#: Runs a snippet (``SNIPPET``, its source) and prints the physics steps with a box-arm
#: contact, the hand's distance at the end from where it started [m] and the neuroavoid used.
RUNNER = """
import mujoco
import numpy as np
step, hits = mujoco.mj_step, [0]
def counting_step(model, data, *args):
    step(model, data, *args)
    box = model.geom("box_geom").id
    for c in data.contact[: data.ncon]:
        other = c.geom2 if c.geom1 == box else c.geom1 if c.geom2 == box else -1
        if other >= 0 and model.body(int(model.geom_bodyid[other])).name.startswith("link"):
            hits[0] += 1
            break
mujoco.mj_step = counting_step
scope = {}
exec(SNIPPET, scope)
data = scope["data"]
assert data.time >= 3.0
hand0, _ = scope["target"](0.0)
import neuroavoid
drift = float(np.linalg.norm(data.site("attachment_site").xpos - hand0))
print(hits[0], drift, neuroavoid.__file__)
"""


def readme_loop() -> str:
    """The first python block under the README's "In your own loop" heading."""
    text = README.read_text(encoding="utf-8")
    section = text[text.index("## In your own loop") :]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def run_snippet(code: str, python: str | Path, cwd: Path) -> tuple[int, float, str]:
    """Run ``code`` with ``python`` in ``cwd``: (box-arm contact steps, the hand's final
    distance from its start [m], the file of the neuroavoid it imported)."""
    script = cwd / "readme_loop.py"
    script.write_text(RUNNER.replace("SNIPPET", repr(code)))
    done = subprocess.run([str(python), str(script)], cwd=cwd, capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr
    hits, drift, used = done.stdout.split()
    return int(hits), float(drift), used


@pytest.mark.slow
def test_the_readme_loop_runs_as_written_and_keeps_the_box_off(tmp_path):
    code = readme_loop()
    assert "crossing_box_scene()" in code and "ctrl.step(data, target_pos, target_vel)" in code
    hits, drift, _ = run_snippet(code, sys.executable, tmp_path)
    assert hits == 0
    assert drift < 5e-3, drift
    unguarded = code.replace(
        "ControllerConfig(d1=0.03, d2=0.08)", 'ControllerConfig(method="none")'
    )
    assert unguarded != code
    hits, _, _ = run_snippet(unguarded, sys.executable, tmp_path)
    assert hits > 50, hits  # measured: 148 contact steps from 2.16 s
