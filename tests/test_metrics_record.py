"""The metrics are declared once (``neuroavoid.sim.metrics.Metrics``): a run's metrics hold
exactly its fields, in its order, then ``null_reasons`` and ``loop``."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from neuroavoid.sim.metrics import Metrics
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario


def test_run_metrics_are_the_declared_record():
    scenario = dataclasses.replace(load_scenario("pa10-crossing"), duration=0.05)
    metrics = run(scenario).metrics
    declared = [f.name for f in dataclasses.fields(Metrics)]
    assert list(metrics) == [*declared, "null_reasons", "loop"]


def test_recovery_time_after_an_infeasible_stretch():
    """The longest time from the end of a stretch of infeasible or unsafe ticks until the hand
    error is below 1 mm: one tick here (3 mm at the stretch's end, 0.5 mm a tick later); inf
    when it never comes back; 0 without a stretch."""
    from neuroavoid.sim.metrics import _recovery_time

    bad = np.array([False, True, True, False, False, False])
    err = np.array([0.0, 5.0, 5.0, 3.0, 0.5, 0.0]) * 1e-3
    assert _recovery_time(bad, err, 0.001) == pytest.approx(0.001)
    assert _recovery_time(bad, np.full(6, 2e-3), 0.001) == float("inf")
    assert _recovery_time(np.zeros(6, dtype=bool), err, 0.001) == 0.0
    two = np.array([True, False, False, True, False, False, False])
    errs = np.array([9, 0.2, 0, 9, 5, 4, 0.1]) * 1e-3
    assert _recovery_time(two, errs, 0.01) == pytest.approx(0.02)  # the second, longer one


def test_an_obstacle_beyond_the_truths_range_reads_null_with_the_reason():
    """MuJoCo's distances are asked up to 10 m: an obstacle 173 m away logs 10 m (plus the
    link's radius), which the metrics once reported as its distance (10.04 m).  Now every
    link's minimum is null, and null_reasons says the range."""
    sc = load_scenario("pa10-crossing")
    far = dataclasses.replace(sc.obstacles[0], shift=(100.0, 100.0, 100.0))
    metrics = run(dataclasses.replace(sc, obstacles=(far,), duration=0.05)).metrics
    for key in ("min_distance_m", "min_clearance_m"):
        assert set(metrics[key].values()) == {None}, metrics[key]
        for link in metrics[key]:
            assert "up to 10 m" in metrics["null_reasons"][f"{key}.{link}"]
    near = run(dataclasses.replace(sc, duration=0.05)).metrics  # the crossing: 0.3-0.6 m away
    assert all(0.05 < v < 1.0 for v in near["min_distance_m"].values()), near["min_distance_m"]
