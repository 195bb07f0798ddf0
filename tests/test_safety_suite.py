"""Randomised safety suite: with avoidance, no case touches the arm without being flagged.

Runs ``--neuroavoid-cases N`` seeded cases (default 2; ``scripts/safety_suite.py`` for counts).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from neuroavoid import runner
from neuroavoid.safety import random_case, run_case
from neuroavoid.scenario import load_scenario


def test_random_cases_never_fail_silently(neuroavoid_cases):
    """Every case has zero contacts, or the controller flagged (8) infeasible with a reason, or
    the contact is with the immovable base and is reported as such."""
    outcomes = [run_case(seed) for seed in range(neuroavoid_cases)]
    silent = [c for c in outcomes if c.outcome == "fail"]
    assert all(c.outcome != "pass" or c.contact_steps == 0 for c in outcomes)
    assert not silent, silent
    for case in outcomes:
        if case.outcome == "infeasible":
            assert "infeasible from t =" in case.reason


@pytest.mark.parametrize("arm", ["panda-crossing", "iiwa14-crossing"])
def test_random_cases_on_the_plug_in_arms(arm, neuroavoid_cases):
    """The same suite on the Panda and the iiwa14 (half of ``--neuroavoid-cases``, at least 1):
    never a silent contact."""
    import importlib.util

    package = {"panda-crossing": "mujoco_controllers", "iiwa14-crossing": "robotblockset"}[arm]
    if importlib.util.find_spec(package) is None:
        pytest.skip(f"{package} not installed (make test installs it)")
    outcomes = [run_case(seed, arm) for seed in range(max(1, neuroavoid_cases // 2))]
    assert all(c.outcome != "fail" for c in outcomes), outcomes
    assert all(c.outcome != "pass" or c.contact_steps == 0 for c in outcomes)


def test_random_cases_are_seeded_and_aimed_at_the_arm():
    """The same seed gives the same case; the obstacle starts away from the arm and moves."""
    a, b = random_case(3), random_case(3)
    assert a == b
    assert random_case(4) != a
    ob = a.obstacles[0]
    assert ob.path == "line" and 0.03 <= sum(v * v for v in ob.velocity) ** 0.5 <= 0.1


def test_a_base_contact_that_holds_the_arm_is_reported():
    """Seed 171: the obstacle first hits the base column (no link can avoid it), which holds
    joint 1; the upper arm is hit 0.5 s later.  The controller reports the blocked joints, and
    the case is classified from the first contact, not passed silently."""
    case = run_case(171)
    assert case.outcome == "unavoidable", case
    assert "'column' at t = 7.380 s" in case.reason
    assert "joints blocked from t = " in case.reason
    assert "['upper_arm']" in case.reason


def test_diverging_physics_stops_the_run_and_keeps_the_ticks(monkeypatch):
    """MuJoCo's NaN/Inf warnings stop the run with a message naming the time; the ticks before
    it are kept.  (Divergence is forced by a NaN velocity at t = 0.1 s.)"""
    real_step = mujoco.mj_step

    def step(model, data, nstep=1):
        for _ in range(nstep):
            if abs(data.time - 0.1) < 1e-9:
                data.qvel[0] = np.nan
            real_step(model, data)

    monkeypatch.setattr(runner.mujoco, "mj_step", step)
    sc = dataclasses.replace(load_scenario("pa10-crossing"), duration=0.3)
    res = runner.run(sc)  # run()'s loop calls the patched mj_step
    assert res.physics_error is not None
    # MuJoCo's check at the start of the step from t = 0.1 s warns before the control
    # callback: the ticks at t < 0.1 s are kept.
    assert "qvel" in res.physics_error and "t = 0.1000 s" in res.physics_error
    assert len(res.log["t"]) == 100
    assert np.isfinite(res.log["q"]).all()
    assert res.metrics["physics_error"] == res.physics_error
