"""GPNN tracking mode with the paper's numbers against MuJoCo's distance query."""

from __future__ import annotations

import numpy as np
import pytest

from neuroavoid.reference.tracking import gpnn_tracking_run

# The obstacle moves at most 0.3 * pi / 10 = 0.094 m/s, i.e. 94 um per 1 ms tick.  The bound asks
# the network, stepped one tick at a time from its carried state, to stay within a tenth of that
# per-tick displacement of the true distance (measured: ~0.2 um near the arm, ~1.5 um far away).
TRACKING_BOUND = 1e-5  # [m]


@pytest.mark.slow
def test_gpnn_tracks_the_paper_obstacle():
    """eps = 1e-4, 1 ms ticks, 1 s of the paper's motion: |OC| within 10 um of ground truth."""
    run = gpnn_tracking_run(duration=1.0, eps=1e-4, dt=1e-3)
    err = np.abs(run.gpnn_distance - run.true_distance)
    assert run.true_distance[:, :2].min() < 0.05  # the obstacle really passes close to the arm
    assert err.max() < TRACKING_BOUND, err.max(axis=0)
