"""Randomised safety suite: with avoidance, no case touches the arm without being flagged.

Runs ``--neuroavoid-cases N`` seeded cases (default 2; ``scripts/safety_suite.py`` for counts).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from neuroavoid.arm.pa10 import VELOCITY_LIMITS
from neuroavoid.campaign.cases import FLAG_WINDOW_S, classify, random_case, run_case
from neuroavoid.sim import loop, runner
from neuroavoid.sim.scenario import load_scenario


def _unflagged_link_contacts(res) -> list[int]:
    """From the log, independently of the classifier: ticks where an avoided link's clearance
    (MuJoCo's distance to its collision geoms) is negative and neither (8) was flagged
    (status infeasible/unsafe) nor joints blocked within FLAG_WINDOW_S before, up to the first
    contact of any kind (a base contact is judged by its geom, below)."""
    log = res.log
    window = int(round(FLAG_WINDOW_S / res.scenario.controller.control_period))
    touching = np.flatnonzero(log["clearance"].min(axis=(1, 2)) < 0)
    bad = []
    for k in touching[:1]:  # the first contact decides
        lo = max(0, k - window)
        if not (np.any(log["status"][lo : k + 1] >= 2) or np.any(log["blocked"][lo : k + 1])):
            bad.append(int(k))
    return bad


def test_random_cases_never_fail_silently(neuroavoid_cases):
    """Every case's first link contact (from the logged clearances) is preceded by a flag
    within the window, or the classifier calls it a failure; and no case fails."""
    for seed in range(neuroavoid_cases):
        res = runner.run(random_case(seed))
        case = classify(res, seed)
        assert (case.outcome == "fail") == bool(_unflagged_link_contacts(res)) or (
            case.outcome == "unavoidable"
        ), case
        assert case.outcome != "fail", case
        # Every command inside the PA10's velocity limits (an exact-QP breakdown once sent
        # 1e8 rad/s in such cases).
        assert np.all(np.abs(res.log["qdot_cmd"]) <= VELOCITY_LIMITS + 1e-9)


def test_random_spheres_and_capsules_never_fail_silently(neuroavoid_cases):
    """The same cases with a sphere or a capsule (avoided exactly, judged against the exact
    shape by MuJoCo): every first contact flagged in the window, or base."""
    for seed in range(neuroavoid_cases):
        sc = random_case(seed, shapes="curved")
        assert sc.obstacles[0].shape in ("sphere", "capsule")
        res = runner.run(sc)
        case = classify(res, seed)
        assert case.outcome != "fail", case
        assert (case.outcome == "fail") == bool(_unflagged_link_contacts(res)) or (
            case.outcome == "unavoidable"
        ), case


def test_a_controller_without_avoidance_fails_the_suite():
    """The suite can fail: the same random cases with the escape rows off (method none) give
    unflagged contacts, which the classifier reports as failures."""
    outcomes = [classify(runner.run(random_case(seed).with_method("none")), seed)
                for seed in (0, 3, 4)]  # fmt: skip
    assert any(case.outcome == "fail" for case in outcomes), outcomes
    for case in outcomes:
        if case.outcome == "fail":
            assert case.contact_steps > 0 and "unflagged contact" in case.reason


def test_an_old_flag_does_not_excuse_a_contact():
    """A flag more than FLAG_WINDOW_S before the contact does not count: the classifier looks
    at the window only (a log edited to move the flags 3 s earlier is a failure)."""
    res = runner.run(random_case(11))  # measured: flagged at 1.81 s, contact at 2.64 s
    case = classify(res, 11)
    assert case.outcome in ("infeasible", "unsafe"), case
    first = int(np.flatnonzero(res.log["clearance"].min(axis=(1, 2)) < 0)[0])
    dt = res.scenario.controller.control_period
    early = first - int(round(3.0 / dt))
    status = np.zeros_like(res.log["status"])
    status[max(early - 10, 0) : max(early, 1)] = 2
    quiet = np.zeros_like(res.log["blocked"])
    edited = dataclasses.replace(res, log={**res.log, "status": status, "blocked": quiet})
    assert classify(edited, 11).outcome == "fail"


@pytest.mark.slow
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
    res = runner.run(random_case(171))
    case = classify(res, 171)
    assert case.outcome == "unavoidable", case
    log = res.log
    # From the log: the first contact is with a geom of no avoided link (the column) ...
    first_any = int(np.flatnonzero(log["contacts"] > 0)[0])
    geom = res.simulation.model.geom(int(log["contact_geom"][first_any])).name
    assert geom == "column"
    # ... before any link's clearance goes negative, and joints are blocked in between.
    first_link = int(np.flatnonzero(log["clearance"].min(axis=(1, 2)) < 0)[0])
    assert first_any < first_link
    assert np.any(log["blocked"][first_any : first_link + 1])
    assert "joints blocked from t = " in case.reason


def test_diverging_physics_stops_the_run_and_keeps_the_ticks(monkeypatch):
    """MuJoCo's NaN/Inf warnings stop the run with a message naming the time; the ticks before
    it are kept.  (Divergence is forced by a NaN velocity at t = 0.1 s.)"""
    real_step = mujoco.mj_step

    def step(model, data, nstep=1):
        for _ in range(nstep):
            if abs(data.time - 0.1) < 1e-9:
                data.qvel[0] = np.nan
            real_step(model, data)

    monkeypatch.setattr(loop.mujoco, "mj_step", step)
    sc = dataclasses.replace(load_scenario("pa10-crossing"), duration=0.3)
    res = runner.run(sc)  # run()'s loop calls the patched mj_step
    assert res.physics_error is not None
    # MuJoCo's check at the start of the step from t = 0.1 s warns before the control
    # callback: the ticks at t < 0.1 s are kept.
    assert "qvel" in res.physics_error and "t = 0.1000 s" in res.physics_error
    assert len(res.log["t"]) == 100
    assert np.isfinite(res.log["q"]).all()
    assert res.metrics["physics_error"] == res.physics_error
