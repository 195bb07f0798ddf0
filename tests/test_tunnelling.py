"""A fast obstacle can pass through a link between two physics steps without any sampled
contact.  The ground truth's swept check (na_control) flags the steps where that cannot be
excluded: an obstacle translated by D over a step keeps a distance >= (d_prev + d_now - |D|) / 2
to a geom, so d_prev + d_now < |D| is a possible unseen contact."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from neuroavoid.campaign.cases import classify
from neuroavoid.sim.runner import build_simulation, run
from neuroavoid.sim.scenario import ObstacleSpec, load_scenario
from neuroavoid.testing import assert_collision_free

CUBE = tuple((x, y, z) for x in (-0.02, 0.02) for y in (-0.02, 0.02) for z in (-0.02, 0.02))


def _bullet(speed: float, offset=(0.0, 0.0, 0.0)):
    """A 4 cm cube on a line along y through the forearm's middle (plus ``offset``), its
    centre crossing the forearm's axis half-way between two 1 ms physics steps."""
    base = load_scenario("pa10-crossing").with_method("none")
    sim = build_simulation(base)
    seg = sim.arm.segments(sim.data)[sim.arm.link_names.index("forearm")]
    v = np.array([0.0, speed, 0.0])
    start = seg.mean(axis=0) + np.asarray(offset) - v * 0.0505
    ob = ObstacleSpec("bullet", shape="hull", vertices=CUBE, origin=tuple(start), path="line",
                      velocity=tuple(v))  # fmt: skip
    return dataclasses.replace(base, obstacles=(ob,), duration=0.1)


@pytest.mark.slow
def test_an_obstacle_at_200_mps_through_the_forearm_is_not_called_collision_free(tmp_path):
    res = run(_bullet(200.0))
    m = res.metrics
    # Every sample misses it: no contact, a positive clearance ...
    assert m["contact_steps"] == 0
    assert min(m["min_clearance_m"].values()) > 0
    # ... but the swept check sees that it may have gone through.
    assert m["swept_contact_steps"] >= 1
    with pytest.raises(AssertionError, match="cannot be excluded"):
        assert_collision_free(res, artifacts=tmp_path)
    assert classify(res).outcome == "fail"  # nothing flagged it: a failure, not a pass


def test_no_false_alarm_for_a_fast_obstacle_passing_beside_or_a_slow_one():
    beside = run(_bullet(200.0, offset=(0.0, 0.0, 0.35))).metrics  # 35 cm above the forearm
    assert beside["swept_contact_steps"] == 0
    slow = run(load_scenario("pa10-crossing")).metrics  # 0.094 m/s: below 1 mm per step
    assert slow["swept_contact_steps"] == 0
