"""Assertions on a run for a user's own pytest suite.

    from neuroavoid.testing import assert_collision_free, assert_tracks, assert_smooth

    result = neuroavoid.sim.runner.run(load_scenario("my_arm.toml"))
    assert_collision_free(result, clearance=0.0)
    assert_tracks(result, position_tol=1e-3)
    assert_smooth(result, max_step=0.05)

A failing assertion says when, which link, which obstacle and the distance, and writes the run's
figures and log to a folder it names (``artifacts``, or a fresh temporary folder), and a video
when asked (``--neuroavoid-video``, or ``NEUROAVOID_ARTIFACT_VIDEO=1``).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from neuroavoid.sim.runner import RunResult

__all__ = ["assert_collision_free", "assert_tracks", "assert_smooth", "write_artifacts"]


#: Render a video with the artifacts of a failing assertion (pytest: ``--neuroavoid-video``;
#: or set NEUROAVOID_ARTIFACT_VIDEO=1).  Off by default: a video takes a minute, figures a second.
VIDEO_ENV = "NEUROAVOID_ARTIFACT_VIDEO"


def write_artifacts(
    result: RunResult, artifacts: str | Path | None = None, video: bool | None = None
) -> Path:
    """Write figures and the log of ``result`` (and the video when ``video``, default: the
    ``NEUROAVOID_ARTIFACT_VIDEO`` environment variable); returns the folder."""
    from neuroavoid.errors import NeuroavoidError
    from neuroavoid.report.figures import draw_figures
    from neuroavoid.report.save import write_log

    folder = Path(artifacts) if artifacts else Path(tempfile.mkdtemp(prefix="neuroavoid-"))
    folder.mkdir(parents=True, exist_ok=True)
    draw_figures(result, folder / "figures")
    write_log(folder / "log.npz", result.log)
    if video is None:
        video = os.environ.get(VIDEO_ENV, "") not in ("", "0")
    if not video:
        return folder
    try:
        from neuroavoid.report.video import render_video
        from neuroavoid.sim.runner import build_simulation

        sim = result.simulation or build_simulation(result.scenario)
        render_video(sim, result.log, folder / "video.mp4")
    except NeuroavoidError as exc:  # no GL context: figures are still there
        (folder / "video-not-rendered.txt").write_text(str(exc) + "\n")
    return folder


def _fail(result: RunResult, message: str, artifacts) -> None:
    __tracebackhide__ = True  # pytest shows the caller's assertion, not these frames
    folder = write_artifacts(result, artifacts)
    raise AssertionError(f"{message}\n  figures and log of this run: {folder}")


def assert_collision_free(
    result: RunResult,
    clearance: float = 0.0,
    artifacts: str | Path | None = None,
    self_clearance: float = 0.0,
) -> None:
    """No arm-obstacle contact, every link's surface clearance stays >= ``clearance`` [m], and
    no two links of a self pair (``metrics["self_pairs"]``) come closer than
    ``self_clearance`` [m] (their collision geoms, from MuJoCo; 0: no self contact)."""
    __tracebackhide__ = True
    clear = result.log["clearance"]  # (T, links, obstacles)
    t = result.log["t"]
    bad = clear < clearance
    swept = int(result.metrics.get("swept_contact_steps", 0))
    if swept and not (bad.any() or result.metrics["contact_steps"]):
        k = int(np.argmax(result.log["swept_steps"] > 0))
        message = (
            f"{result.scenario.name}: an obstacle moved so fast that a contact between two "
            f"physics steps cannot be excluded ({swept} steps, first at t = "
            f"{result.log['t'][k]:.3f} s): it may have passed through the arm unseen"
        )
        _fail(result, message, artifacts)
    self_d = result.log.get("self_distance")
    if self_d is not None and self_d.size and (self_d < self_clearance).any():
        k, q = np.argwhere(self_d < self_clearance)[0]
        worst = np.unravel_index(np.argmin(self_d), self_d.shape)
        pairs = result.metrics.get("self_pairs") or [["?", "?"]] * self_d.shape[1]
        message = (
            f"{result.scenario.name}: links {pairs[q][0]!r} and {pairs[q][1]!r} come within "
            f"{self_d[k, q] * 1e3:.2f} mm of each other at t = {t[k]:.3f} s (required self "
            f"clearance {self_clearance * 1e3:.2f} mm; negative: they overlap); worst "
            f"{self_d[worst] * 1e3:.2f} mm for {pairs[worst[1]][0]!r} and "
            f"{pairs[worst[1]][1]!r} at t = {t[worst[0]]:.3f} s; "
            f"{result.metrics.get('self_contact_steps', 0)} self-contact ticks"
        )
        _fail(result, message, artifacts)
    if bad.any() or result.metrics["contact_steps"]:
        if bad.any():
            k, i, _ = np.argwhere(bad)[0]
            j = int(np.argmin(clear[k, i]))  # the link's nearest (far pairs log a lower bound)
            worst = np.unravel_index(np.argmin(clear), clear.shape)
            message = (
                f"{result.scenario.name}: link {result.link_names[i]!r} comes within "
                f"{clear[k, i, j] * 1e3:.2f} mm of obstacle {result.obstacle_names[j]!r} at "
                f"t = {t[k]:.3f} s (required clearance {clearance * 1e3:.2f} mm); worst "
                f"{clear[worst] * 1e3:.2f} mm for link {result.link_names[worst[1]]!r} at "
                f"t = {t[worst[0]]:.3f} s; {result.metrics['contact_steps']} contact steps"
            )
        else:
            k = int(np.argmax(result.log["contacts"] > 0))
            message = (
                f"{result.scenario.name}: {result.metrics['contact_steps']} physics steps with "
                f"arm-obstacle contact, first at t = {t[k]:.3f} s"
            )
        _fail(result, message, artifacts)


def assert_tracks(
    result: RunResult, position_tol: float = 1e-3, artifacts: str | Path | None = None
) -> None:
    """The end effector stays within ``position_tol`` [m] of the desired path throughout."""
    __tracebackhide__ = True
    err = np.linalg.norm(result.log["r_des"] - result.log["r"], axis=1)
    if err.size and err.max() > position_tol:
        k = int(np.argmax(err > position_tol))
        worst = int(np.argmax(err))
        _fail(
            result,
            f"{result.scenario.name}: end-effector error {err[k] * 1e3:.3f} mm exceeds "
            f"{position_tol * 1e3:.3f} mm first at t = {result.log['t'][k]:.3f} s (worst "
            f"{err[worst] * 1e3:.3f} mm at t = {result.log['t'][worst]:.3f} s)",
            artifacts,
        )


def assert_smooth(result: RunResult, max_step: float, artifacts: str | Path | None = None) -> None:
    """The joint-velocity command changes by at most ``max_step`` [rad/s] between ticks."""
    __tracebackhide__ = True
    cmd = result.log["qdot_cmd"]
    if len(cmd) < 2:
        return
    steps = np.abs(np.diff(cmd, axis=0))
    if steps.max() > max_step:
        k, joint = np.unravel_index(np.argmax(steps), steps.shape)
        _fail(
            result,
            f"{result.scenario.name}: joint {joint + 1} command jumps by {steps[k, joint]:.4f} "
            f"rad/s at t = {result.log['t'][k + 1]:.3f} s (allowed {max_step:.4f} rad/s)",
            artifacts,
        )
