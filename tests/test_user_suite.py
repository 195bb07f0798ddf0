"""A user's test file: only the plugin's fixtures and neuroavoid.testing's assertions."""

from neuroavoid.testing import assert_collision_free, assert_smooth, assert_tracks


def test_my_arm_avoids_the_crossing_obstacle(neuroavoid_run, neuroavoid_artifacts):
    """The PA10 follows its circle past the crossing obstacle without touching it."""
    result = neuroavoid_run("pa10-crossing", method="smooth")
    assert_collision_free(result, clearance=0.005, artifacts=neuroavoid_artifacts)
    assert_tracks(result, position_tol=1e-3, artifacts=neuroavoid_artifacts)
    assert_smooth(result, max_step=0.05, artifacts=neuroavoid_artifacts)
