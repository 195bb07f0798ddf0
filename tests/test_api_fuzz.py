"""API fuzz: seeded random calls of the public API (tests/api_fuzz_driver.py) with arguments that
mix valid values with wrong types, shapes, NaN/inf, huge and negative ids and unknown or the
arm's own names (ControllerConfig, Controller on the PA10 and the Panda, Controller.step with
bad targets and odd data.time, apply, array, ObstacleFrame, LinkSpec, prepare_arm) end in a
result or a NeuroavoidError: never another exception, a hang or a signal.

Each seed runs in its own subprocess (a segfault must not take pytest down): the test checks
that the driver exits with 0 (a negative code is the signal that killed it), within the time
limit (else: a hang), and that its list of other exceptions is empty.  On a crash the last
calls the driver traced are shown.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DRIVER = ROOT / "tests" / "api_fuzz_driver.py"
CALLS = 300  # per seed
TIMEOUT_S = 120


def _tail(text: str, lines: int = 30) -> str:
    """The end of the driver's stderr: its last traced calls and any faulthandler stack."""
    kept = [line for line in text.strip().splitlines() if not line.startswith("Extension modules")]
    return "\n".join(kept[-lines:])


@pytest.mark.slow
@pytest.mark.parametrize("seed", [11, 12])
def test_api_fuzz(seed):
    env = dict(os.environ, MUJOCO_GL="egl", NEUROAVOID_FUZZ_TRACE="1")
    try:
        proc = subprocess.run(
            [sys.executable, str(DRIVER), str(seed), str(CALLS)],
            cwd=ROOT, env=env, capture_output=True, text=True, timeout=TIMEOUT_S,
        )  # fmt: skip
    except subprocess.TimeoutExpired as exc:
        err = exc.stderr.decode(errors="replace") if isinstance(exc.stderr, bytes) else exc.stderr
        pytest.fail(
            f"seed {seed}: hang, no answer within {TIMEOUT_S} s; last calls:\n{_tail(err or '')}"
        )
    if proc.returncode < 0:
        name = signal.Signals(-proc.returncode).name
        pytest.fail(f"seed {seed}: killed by {name}; last calls:\n{_tail(proc.stderr)}")
    assert proc.returncode == 0, f"seed {seed}: exit code {proc.returncode}\n{_tail(proc.stderr)}"
    outcome = json.loads(proc.stdout.strip().splitlines()[-1])
    assert outcome["result"] + outcome["package_error"] + len(outcome["other"]) == CALLS
    others = "\n".join(f"  case {o['case']}: {o['call']}\n    -> {o['exception']} ({o['where']})"
                       for o in outcome["other"])  # fmt: skip
    assert not outcome["other"], (
        f"seed {seed}: {len(outcome['other'])} of {CALLS} calls raised something other than "
        f"a NeuroavoidError:\n{others}"
    )
