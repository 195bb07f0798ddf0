"""The rule that says when the escape rows act early enough for the acceleration limit
(neuroavoid.sim.brake): its constant against a numerical integration of a pair following the
smooth bound, and its check on full logs: with the default limit every row of the crossing is
within reach of the window; with a limit the rule says is too low the rows fall out of reach
and those ticks are unsafe."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from neuroavoid.control.modes import StatusCode
from neuroavoid.control.smoothing import smoothing
from neuroavoid.sim.brake import MET, band_speed, ramp_deceleration, rows_within_reach
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario

UNSAFE = StatusCode.UNSAFE  # a tick whose rows could not all be met (least violation sent)


@pytest.mark.parametrize("u, d1, d2", [(0.1, 0.05, 0.10), (0.3, 0.01, 0.03), (1.0, 0.0, 0.2)])
def test_the_ramps_deceleration_against_a_pair_that_follows_it(u, d1, d2):
    """A pair closing at s(g) u from d2 on (explicit Euler, 2e4 steps per band-crossing time,
    down to 0.3 of the band): the largest rate of change of its closing speed is the rule's,
    and it comes a third of the way into the band."""
    dt = (d2 - d1) / u / 2e4
    g, speeds, gaps = d2 - 1e-12, [], []
    while g > d1 + 0.3 * (d2 - d1):
        c = float(smoothing(g, d1, d2)) * u
        speeds.append(c)
        gaps.append(g)
        g -= c * dt
    decel = -np.diff(speeds) / dt
    k = int(np.argmax(decel))
    assert math.isclose(decel[k], ramp_deceleration(u, d1, d2), rel_tol=2e-3)
    assert math.isclose((d2 - gaps[k]) / (d2 - d1), 1 / 3, abs_tol=5e-3)
    # band_speed inverts it: the speed whose ramp asks exactly a_max * lever
    v = band_speed(7.0, 0.2, d1, d2)
    assert math.isclose(ramp_deceleration(v, d1, d2), 7.0 * 0.2, rel_tol=1e-12)


#: The crossing's obstacle speed: the paper's path, 0.3 m at pi/10 rad/s.
OBSTACLE_SPEED = 0.3 * math.pi / 10


def _crossing(max_joint_accel):
    sc = load_scenario("pa10-crossing")
    cfg = dataclasses.replace(sc.controller, max_joint_accel=max_joint_accel)
    return dataclasses.replace(sc, controller=cfg, duration=6.0)


def _rule_limit(sc, lever):
    """[rad/s^2] the least a_max the rule asks for the obstacle's speed and the smallest lever
    of the rows."""
    cfg = sc.controller
    return ramp_deceleration(OBSTACLE_SPEED, cfg.d1, cfg.d2) / lever.min()


@pytest.mark.slow
def test_with_the_default_limit_every_row_is_within_reach():
    """pa10-crossing, full log: each tick's rows can be met from the last command within
    a_max T (the exact test of the window, row by row), and no tick is unsafe; the rule asks
    for far less than the default."""
    sc = _crossing(50.0)
    res = run(sc, log="full")
    ticks, margin, lever = rows_within_reach(res.log, 50.0 * sc.controller.control_period)
    assert ticks.size > 500  # rows act through the crossing
    assert margin.min() >= -MET, (ticks[np.argmin(margin)], margin.min())
    assert not (res.log["status"] == UNSAFE).any()
    assert _rule_limit(sc, lever) < 50.0 / 10


@pytest.mark.slow
def test_below_the_rules_limit_rows_fall_out_of_reach_and_the_ticks_are_unsafe():
    """The same crossing with 0.05 rad/s^2, about a tenth of what the rule asks: the window
    cannot follow the ramp, rows fall out of reach, and every such tick is flagged unsafe
    (none passes as ok)."""
    a_max = 0.05
    sc = _crossing(a_max)
    with pytest.warns(Warning):  # the task alone asks for more than the window gives
        res = run(sc, log="full")
    ticks, margin, lever = rows_within_reach(res.log, a_max * sc.controller.control_period)
    assert a_max < _rule_limit(sc, lever) / 5
    out = np.unique(ticks[margin < -MET])
    assert out.size > 100
    assert (res.log["status"][out] == UNSAFE).all()
