"""Assertions on a run for a user's own pytest suite (:mod:`neuroavoid.testing.assertions`) and
the pytest plugin (:mod:`neuroavoid.testing.plugin`).

    from neuroavoid.testing import assert_collision_free, assert_tracks, assert_smooth
"""

from neuroavoid.testing.assertions import (
    VIDEO_ENV,
    assert_collision_free,
    assert_smooth,
    assert_tracks,
    write_artifacts,
)

__all__ = [
    "VIDEO_ENV",
    "assert_collision_free",
    "assert_tracks",
    "assert_smooth",
    "write_artifacts",
]
