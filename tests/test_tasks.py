"""Tasks beyond the paper: end-effector orientation (m = 6), user trajectories (sampled points
or a callable)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from neuroavoid import NeuroavoidError, ParameterError
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario


def _with(scenario, **controller):
    return dataclasses.replace(
        scenario, controller=dataclasses.replace(scenario.controller, **controller)
    )


@pytest.fixture(scope="module")
def circle_runs():
    sc = dataclasses.replace(load_scenario("pa10-crossing"), obstacles=())
    return {flag: run(_with(sc, orientation=flag)) for flag in (False, True)}


def test_orientation_tracking_holds_the_start_orientation(circle_runs):
    """The paper's circle with m = 6: position within 1 mm and orientation within 1 mrad of
    the start orientation; with m = 3 (the paper) the orientation is free and drifts (the
    metrics say it is not tracked)."""
    m6, m3 = circle_runs[True].metrics, circle_runs[False].metrics
    assert m6["max_position_error_m"] < 1e-3
    assert m6["max_orientation_error_rad"] < 1e-3 and m6["orientation_tracked"] is True
    assert m3["max_position_error_m"] < 1e-3
    assert m3["max_orientation_error_rad"] > 0.05 and m3["orientation_tracked"] is False


def test_orientation_tracking_with_the_crossing_obstacle():
    """pa10-crossing with m = 6 leaves one redundant joint: still no contact; the ticks where
    (8) has no solution are flagged, not hidden.  Measured: none is (every tick's problem is
    solved exactly or by the network within 1e-3 rad/s), and the position stays within 1 mm."""
    res = run(_with(load_scenario("pa10-crossing"), orientation=True))
    m = res.metrics
    assert m["infeasible_ticks"] == 0 and m["max_position_error_m"] < 1e-3
    assert m["contact_steps"] == 0
    assert min(m["min_distance_m"].values()) >= res.scenario.controller.d1 - 0.005
    big = np.linalg.norm(res.log["r_des"] - res.log["r"], axis=1) > 1e-3
    assert not np.any(big & ~_near(res.log["infeasible"], 500))  # error only after flags


def _near(flags: np.ndarray, ticks: int) -> np.ndarray:
    """True within ``ticks`` after a flagged tick (the error decays after the flag clears)."""
    out = np.zeros_like(flags)
    for k in np.flatnonzero(flags):
        out[k : k + ticks] = True
    return out


def test_sampled_points_task():
    """A user path as [t, dx, dy, dz] points: the desired path passes through them (offsets
    from the start), starts and ends at rest, and the arm follows it with the obstacle."""
    points = ((0, 0, 0, 0), (3, 0.1, 0.05, 0), (6, 0.0, 0.15, 0.1), (10, 0, 0, 0))
    sc = dataclasses.replace(load_scenario("pa10-crossing"), task="points", points=points)
    res = run(sc)
    log, m = res.log, res.metrics
    r0 = log["r_des"][0]
    for t, *offset in points[:-1]:
        k = int(round(t / sc.controller.control_period))
        np.testing.assert_allclose(log["r_des"][k], r0 + offset, atol=1e-12)
    assert np.linalg.norm(log["rdot_des"][0]) < 1e-12
    assert m["max_position_error_m"] < 1e-3
    assert m["contact_steps"] == 0


def test_callable_trajectory_task():
    """A callable gives world positions and velocities (and may give the orientation)."""
    sc = dataclasses.replace(load_scenario("pa10-crossing"), obstacles=(), duration=1.0)
    res0 = run(dataclasses.replace(sc, duration=0.01))
    start = res0.log["r"][0]

    def line(t):
        s = 0.5 - 0.5 * np.cos(np.pi * t)  # 0 -> 1 in 1 s, at rest at both ends
        ds = 0.5 * np.pi * np.sin(np.pi * t)
        return start + s * np.array([0.0, 0.1, 0.0]), ds * np.array([0.0, 0.1, 0.0])

    res = run(dataclasses.replace(sc, task="callback", trajectory=line))
    np.testing.assert_allclose(res.log["r_des"][-1], line(res.log["t"][-1])[0])
    assert res.metrics["max_position_error_m"] < 1e-3


def test_bad_trajectories_are_refused():
    sc = load_scenario("pa10-crossing")
    with pytest.raises(ParameterError, match="times must start at 0 and increase"):
        dataclasses.replace(sc, task="points", points=((0, 0, 0, 0), (0, 0.1, 0, 0)))
    with pytest.raises(ParameterError, match="first task point is the start"):
        dataclasses.replace(sc, task="points", points=((0, 0.1, 0, 0), (10, 0, 0, 0)))
    with pytest.raises(ParameterError, match="end at t = 5 s but the scenario lasts 10 s"):
        dataclasses.replace(sc, task="points", points=((0, 0, 0, 0), (5, 0, 0, 0)))
    with pytest.raises(ParameterError, match="task 'callback' and trajectory=<callable>"):
        dataclasses.replace(sc, task="callback")
    far = ((0, 0, 0, 0), (5, 3.0, 0, 0), (10, 0, 0, 0))
    with pytest.raises(NeuroavoidError, match="leaves the arm's reach"):
        run(dataclasses.replace(sc, task="points", points=far))


def _orientation_task(t):
    c, s = np.cos(0.1 * t), np.sin(0.1 * t)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return np.array([0.5, 0.1 * t, 0.6]), np.array([0.0, 0.1, 0.0]), R, np.array([0, 0, 0.1])


@pytest.mark.parametrize("task", ["paper-circle", "points", "callback"])
def test_reference_table_is_the_reference_at_each_time(task):
    """The fused loop tabulates the task in one call: the same values as per-time calls."""
    sc = load_scenario("pa10-crossing")
    if task == "points":
        points = ((0, 0, 0, 0), (2, 0.1, 0, 0.05), (10, 0, 0, 0))
        sc = dataclasses.replace(sc, task="points", points=points)
    elif task == "callback":
        sc = dataclasses.replace(sc, task="callback", trajectory=_orientation_task)
    r0 = np.array([0.4, 0.2, 0.7])
    times = np.linspace(0.0, 2.0, 37)
    table = sc.reference_table(r0, times)
    ref = sc.reference(r0)
    for k, t in enumerate(times):
        one = ref(t)
        np.testing.assert_allclose(table[0][k], one[0], rtol=0, atol=1e-15)
        np.testing.assert_allclose(table[1][k], one[1], rtol=0, atol=1e-15)
        if task == "callback":
            np.testing.assert_array_equal(table[2][k], one[2])
            np.testing.assert_array_equal(table[3][k], one[3])
    assert (table[2] is None) == (task != "callback")


@pytest.mark.parametrize("path", ["paper-half-circle", "line", "static", "callback"])
def test_obstacle_frame_table_is_the_state_at_each_time(path):
    ob = load_scenario("pa10-crossing").obstacles[0]

    def motion(t):
        return np.array([0.1 * t, 0.0, 0.5]), np.array([0.1, 0.0, 0.0])

    ob = dataclasses.replace(
        ob, path=path, velocity=(0.1, -0.2, 0.05), motion=motion if path == "callback" else None
    )
    times = np.linspace(0.0, 10.0, 41)
    pos, vel = ob.frame_table(times)
    for k, t in enumerate(times):
        p, v = ob.frame_state(t)
        np.testing.assert_allclose(pos[k], p, rtol=0, atol=1e-15)
        np.testing.assert_allclose(vel[k], v, rtol=0, atol=1e-15)
