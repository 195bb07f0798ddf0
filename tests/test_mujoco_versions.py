"""The compiled core works with every MuJoCo release that pyproject.toml accepts.

The core reads no MuJoCo struct and calls one MuJoCo function (``mj_geomDistance``, through the
bindings' own library), so one build serves all releases.  This test runs the checkout's built
core under the lowest accepted release (``mujoco>=4.0``: 4.0.0) in a fresh virtual environment
and compares the run with the same run under the release installed here (the highest).
"""

from __future__ import annotations

import json
import os
import site
import subprocess
import sys
import textwrap
from pathlib import Path

import mujoco
import pytest

ROOT = Path(__file__).resolve().parent.parent
LOWEST = "4.0.0"

SCRIPT = textwrap.dedent(
    """
    import dataclasses, json, mujoco, neuroavoid
    from neuroavoid.sim.scenario import load_scenario
    sc = dataclasses.replace(load_scenario("pa10-crossing"), duration=3.3)
    m = neuroavoid.run(sc).metrics
    print(json.dumps({"version": mujoco.__version__, "core": neuroavoid.control.core.LIB._name,
                      "contact_steps": m["contact_steps"], "lagging": m["lagging_ticks"],
                      "clearance": m["min_clearance_m"], "error": m["max_position_error_m"]}))
    """
)


def _run(python: str, cwd: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([python, "-c", SCRIPT], cwd=cwd, env=env, capture_output=True,
                         text=True, timeout=300)  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_core_runs_under_the_lowest_accepted_mujoco(tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = str(venv / "bin" / "python")
    install = subprocess.run(
        [sys.executable, "-m", "pip", "--python", python, "install", "--quiet", "--no-deps",
         f"mujoco=={LOWEST}", f"mujoco-core=={LOWEST}"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    if install.returncode != 0:
        pytest.skip(f"could not install mujoco {LOWEST} from the package index: "
                    f"{install.stderr.strip()[-300:]}")  # fmt: skip
    # numpy and the rest from this environment; mujoco from the fresh one (it comes first).
    inner = next((venv / "lib").glob("python3*/site-packages"))
    (inner / "outer.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    low = _run(python, tmp_path)
    high = _run(sys.executable, tmp_path)
    assert (low["version"], high["version"]) == (LOWEST, mujoco.__version__)
    assert low["core"] == high["core"]  # the same built library
    assert low["contact_steps"] == high["contact_steps"] == 0
    assert low["lagging"] == high["lagging"]
    for link, value in high["clearance"].items():
        assert low["clearance"][link] == pytest.approx(value, abs=1e-6)
    assert low["error"] == pytest.approx(high["error"], abs=1e-6)
