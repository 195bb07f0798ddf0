"""The paper's scenario end to end: real runs of the bundled scenarios (video off)."""

from __future__ import annotations

import dataclasses
import json

import imageio.v2 as imageio
import numpy as np
import pytest

from neuroavoid.cli import main
from neuroavoid.report.figures import FIGURES
from neuroavoid.report.video import frame_count
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario


@pytest.fixture(scope="module")
def crossing_runs():
    scenario = load_scenario("pa10-crossing")
    return {m: run(scenario.with_method(m)) for m in ("none", "smooth", "hard-threshold")}


def test_broad_phase_pauses_only_pairs_beyond_reach(crossing_runs):
    """pa10-crossing, smooth: pairs pause their network (NaN network distance in the log) only
    where MuJoCo's segment distance is beyond d2 + margin, and some do (the hand for most of
    the run)."""
    res = crossing_runs["smooth"]
    log, cfg = res.log, res.scenario.controller
    paused = np.isnan(log["gpnn_distance"])
    assert paused.sum() > 1000
    reach = cfg.d2 + cfg.broad_phase_margin
    assert np.all(log["segment_distance"][paused] > reach)
    # A paused pair reports its bound: never above the truth.
    assert np.all(log["gpnn_bound"][paused] <= log["segment_distance"][paused] + 1e-9)


def test_crossing_without_avoidance_hits_the_arm(crossing_runs):
    """pa10-crossing, method none: a link touches the obstacle (clearance <= 0, contacts)."""
    m = crossing_runs["none"].metrics
    assert min(m["min_clearance_m"].values()) <= 0.0
    assert m["contact_steps"] > 0


def test_crossing_with_avoidance_is_safe_and_tracks(crossing_runs):
    """pa10-crossing, smooth: distance >= d1 - 5 mm, no contact, tracking < 1 mm, GPNN < 1 mm."""
    res = crossing_runs["smooth"]
    m, cfg = res.metrics, res.scenario.controller
    assert min(m["min_distance_m"].values()) >= cfg.d1 - 0.005
    assert m["contact_steps"] == 0
    assert m["max_position_error_m"] < 1e-3
    assert m["max_gpnn_distance_error_m"] < 1e-3
    # The controller never saw the obstacle farther than it was (its certified distance).
    assert m["max_certified_distance_excess_m"] <= 1e-9
    # The avoidance was really exercised: a link came inside the outer threshold d2.
    assert min(m["min_distance_m"].values()) < cfg.d2


def test_blocked_joints_are_reported_only_when_the_arm_is_held(crossing_runs):
    """A link pushed by the obstacle (method none) does not follow its command: the controller
    reports blocked joints while contacts last; the safe run never reports any."""
    none, smooth = crossing_runs["none"], crossing_runs["smooth"]
    assert smooth.metrics["blocked_ticks"] == 0
    assert none.metrics["blocked_ticks"] > 0
    blocked = np.flatnonzero(none.log["blocked"])
    contact = np.flatnonzero(none.log["contacts"] > 0)
    # Reported 25 ms (the default blocked_time) or more after the first contact, not before.
    assert blocked[0] >= contact[0] + 25


def test_hard_threshold_jumps_more_than_smooth(crossing_runs):
    """The hard-threshold baseline has a larger command step between ticks than smoothing."""
    smooth = crossing_runs["smooth"].metrics["max_joint_velocity_step_radps"]
    hard = crossing_runs["hard-threshold"].metrics["max_joint_velocity_step_radps"]
    assert hard > smooth


def test_paper_literal_scenario_never_comes_near(crossing_runs):
    """pa10-paper read literally (DH base frame): the obstacle stays beyond d2 of every link."""
    sc = dataclasses.replace(load_scenario("pa10-paper"), duration=2.0)
    m = run(sc).metrics
    assert min(m["min_distance_m"].values()) > sc.controller.d2
    assert m["contact_steps"] == 0


@pytest.mark.slow
def test_cli_run_writes_outputs_and_a_decodable_video(tmp_path):
    """`neuroavoid run` on a 1 s scenario: metrics keys, log, six figures, MP4 of 30 frames."""
    scenario = load_scenario("pa10-crossing")
    text = open(scenario.source).read()
    text = text.replace("duration = 10.0", "duration = 1.0")
    text = text.replace('model = "pa10/scene.xml"', f'model = "{scenario.model_path}"')
    toml = tmp_path / "short.toml"
    toml.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(toml), "--out", str(out), "--quiet"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    for key in (
        "scenario", "method", "duration_s", "min_distance_m", "min_clearance_m", "contact_steps",
        "max_position_error_m", "rms_position_error_m", "max_velocity_error_mps",
        "max_joint_velocity_step_radps", "max_gpnn_distance_error_m", "infeasible_ticks",
        "wall_time_s", "real_time_factor", "controller_tick_us",
    ):  # fmt: skip
        assert key in metrics
    tick = metrics["controller_tick_us"]
    assert set(tick) == {"mean", "p50", "p99", "max"}
    assert tick["p50"] <= tick["p99"] <= tick["max"] and tick["mean"] <= tick["max"]
    log = np.load(out / "log.npz")
    assert log["q"].shape == (1000, 7)
    for name in FIGURES:
        assert (out / "figures" / name).stat().st_size > 10_000
    reader = imageio.get_reader(out / "video.mp4")
    frames = [f for f in reader]
    assert len(frames) == frame_count(1.0, 30) == 30
    assert frames[0].shape == (480, 640, 3)
    assert frames[0].std() > 5  # not a blank image
    # A second run into the same folder is refused.
    assert main(["run", str(toml), "--out", str(out), "--quiet", "--no-video"]) == 2
