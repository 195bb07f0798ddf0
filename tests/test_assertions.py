"""The collision-free assertions can fail, and say when, which link and where the figures are."""

from __future__ import annotations

import re

import pytest

from neuroavoid.testing import assert_collision_free, assert_smooth, assert_tracks


@pytest.mark.slow
def test_run_without_avoidance_fails_collision_free(neuroavoid_run, tmp_path):
    """Method none on pa10-crossing: the message names the link, the time and the artifacts."""
    result = neuroavoid_run("pa10-crossing", method="none", duration=4.5)
    with pytest.raises(AssertionError) as info:
        assert_collision_free(result, clearance=0.0, artifacts=tmp_path / "art")
    message = str(info.value)
    assert re.search(r"link '(upper_arm|forearm)'", message)
    assert re.search(r"obstacle 'tetrahedron' at t = \d+\.\d{3} s", message)
    assert str(tmp_path / "art") in message
    assert (tmp_path / "art" / "figures" / "fig4_min_distance.png").exists()
    assert not (tmp_path / "art" / "video.mp4").exists()  # videos only when asked
    with pytest.raises(AssertionError, match="end-effector error"):
        assert_tracks(result, position_tol=1e-3, artifacts=tmp_path / "art")
    with pytest.raises(AssertionError, match=r"joint \d command jumps"):
        assert_smooth(result, max_step=1e-4, artifacts=tmp_path / "art")


@pytest.mark.slow
def test_artifacts_render_a_video_when_asked(neuroavoid_run, tmp_path):
    """video=True renders the run's video (the suite renders headless: MUJOCO_GL=egl); a note
    in place of the video fails."""
    import imageio.v2 as imageio
    import numpy as np

    from neuroavoid.testing import write_artifacts

    result = neuroavoid_run("pa10-crossing", method="none", duration=0.2)
    folder = write_artifacts(result, tmp_path / "art", video=True)
    note = folder / "video-not-rendered.txt"
    assert not note.exists(), note.read_text()
    frames = [np.asarray(f) for f in imageio.get_reader(folder / "video.mp4")]
    assert abs(len(frames) - 0.2 * 30) <= 1, len(frames)  # 0.2 s at the default 30 fps
    assert frames[0].shape == (480, 640, 3)  # the default size
    assert all(f.std() > 10 for f in frames)  # drawn, not blank


@pytest.mark.slow
def test_a_clearance_beyond_the_truths_range_names_the_links_nearest_obstacle(neuroavoid_run):
    """Asked for more clearance than the ground truth measures every pair within (far pairs
    log a lower bound there), the assertion still names each link's nearest obstacle and its
    exact distance: panda-clutter's 20 obstacles, 0.5 m asked."""
    result = neuroavoid_run("panda-clutter", duration=0.05)
    with pytest.raises(AssertionError) as info:
        assert_collision_free(result, clearance=0.5)
    found = re.search(r"link '(\w+)' comes within (-?[\d.]+) mm of obstacle '(\w+)' at "
                      r"t = ([\d.]+) s", str(info.value))  # fmt: skip
    assert found, str(info.value)
    link, mm, obstacle, t = found.groups()
    clear = result.log["clearance"]
    k = int(round(float(t) / result.scenario.controller.control_period))
    i = result.link_names.index(link)
    j = result.obstacle_names.index(obstacle)
    assert clear[k, i, j] == clear[k, i].min()  # the nearest, not the first below 0.5 m
    assert float(mm) == pytest.approx(clear[k, i].min() * 1e3, abs=0.01)
