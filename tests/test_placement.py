"""neuroavoid place: any path kind and any link, and a reason when nothing is found."""

from __future__ import annotations

import dataclasses

import numpy as np

from neuroavoid.sim.placement import find_crossings
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario


def test_a_line_path_is_placed_across_the_forearm_and_really_crosses_it():
    """A 5 cm/s straight line (not the paper's half circle): the shift found makes the
    obstacle penetrate the forearm when replayed without avoidance (our own run, not the
    search's arithmetic)."""
    base = load_scenario("pa10-crossing")
    ob = dataclasses.replace(base.obstacles[0], path="line", velocity=(0.0, -0.05, 0.0))
    sc = dataclasses.replace(base, obstacles=(ob,), duration=6.0)
    found = find_crossings(sc, "forearm", step=0.1, sample=0.5, hand_clear=0.1)
    assert found.crossings, found.reason
    best = found.crossings[0]
    placed = dataclasses.replace(ob, shift=best.shift)
    replay = run(dataclasses.replace(sc.with_method("none"), obstacles=(placed,),
                                     obstacle_collides=False))  # fmt: skip
    forearm = list(replay.link_names).index("forearm")
    clearance = replay.log["clearance"][:, forearm, 0]
    assert clearance.min() < 0
    t = replay.log["t"][int(np.argmin(clearance))]
    assert abs(t - best.time) <= 0.5


def test_nothing_found_says_why():
    base = load_scenario("pa10-crossing")
    ob = dataclasses.replace(base.obstacles[0], path="static")
    sc = dataclasses.replace(base, obstacles=(ob,), duration=1.0)
    found = find_crossings(sc, "hand", grid=((2.0, 2.2), (2.0, 2.2), (0.0, 0.1)), step=0.1)
    assert not found.crossings
    assert "no shift in the grid brings the obstacle onto 'hand'" in found.reason
