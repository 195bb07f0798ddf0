"""``neuroavoid view``: MuJoCo's interactive viewer on a scenario run live, or on a saved run.

Live: the compiled loop runs the scenario in short chunks (about 60 a second) and waits for
the wall clock between them, so the viewer shows it at real time (``speed`` scales that).
Replay: the log of a run folder (``log.npz``, and ``metrics.json`` for the scenario and the
method) is played back at real time.  Both draw the desired end-effector path as a line.
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from neuroavoid.errors import NeuroavoidError

__all__ = ["check_display", "view_live", "view_log", "scenario_of_log"]

PATH_RGBA = np.array([0.1, 0.8, 0.2, 1.0], dtype=np.float32)
VIEW_HZ = 60.0  # viewer updates per second of wall time


def check_display() -> None:
    """Refuse, in one line, where no window can be opened (no X or Wayland display)."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise NeuroavoidError(
            "no display: neuroavoid view opens a window (DISPLAY and WAYLAND_DISPLAY are "
            "unset); run it in a desktop session, under `xvfb-run`, or use `neuroavoid run` "
            "for a video"
        )


def _launch(model: mujoco.MjModel, data: mujoco.MjData) -> Any:
    check_display()
    try:
        import mujoco.viewer
    except (ImportError, RuntimeError) as exc:
        raise NeuroavoidError(f"MuJoCo's viewer is not available here: {exc}") from None
    # A software renderer (Mesa on a CPU) pays per pixel: the scene's 4096 shadow map makes
    # every frame slow there (a drawing setting: the physics never reads it).
    model.vis.quality.shadowsize = min(int(model.vis.quality.shadowsize), 2048)
    before = set(threading.enumerate())
    try:
        handle = mujoco.viewer.launch_passive(model, data)
        handle._neuroavoid_threads = [t for t in threading.enumerate() if t not in before]
    except Exception as exc:  # GLFW cannot open a window on this display
        raise NeuroavoidError(
            f"cannot open the viewer's window ({type(exc).__name__}: {exc}); is the display "
            f"{os.environ.get('DISPLAY') or os.environ.get('WAYLAND_DISPLAY')!r} reachable?"
        ) from None
    with handle.lock():  # the whole arm and its task in view (the free camera, as the video's)
        cam = handle.cam
        cam.lookat[:] = model.stat.center
        cam.distance = 2.6 * model.stat.extent
        cam.azimuth, cam.elevation = 150.0, -20.0
    return handle


def _close(handle: Any) -> None:
    """Close the window and wait for the viewer's thread (a daemon thread still drawing when
    the interpreter exits can crash it)."""
    handle.close()
    for thread in getattr(handle, "_neuroavoid_threads", []):
        thread.join(timeout=10.0)


def _draw_path(handle: Any, points: NDArray[np.float64]) -> None:
    """The desired path as line segments in the viewer's user scene."""
    eye, zero = np.eye(3).ravel(), np.zeros(3)
    with handle.lock():
        scn = handle.user_scn
        scn.ngeom = 0
        for a, b in zip(points[:-1], points[1:], strict=True):
            if scn.ngeom >= scn.maxgeom:
                break
            g = scn.geoms[scn.ngeom]
            mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_LINE, zero, zero, eye, PATH_RGBA)
            mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, 3.0, a, b)
            g.emission = 1.0
            scn.ngeom += 1


def _sample(points: NDArray[np.float64], n: int = 400) -> NDArray[np.float64]:
    return points[:: max(1, len(points) // n)]


def _hold(handle: Any, wall_limit: float | None) -> None:
    """Keep the window open (the last state shown) until it is closed or the time is up."""
    try:
        while handle.is_running() and (wall_limit is None or time.perf_counter() < wall_limit):
            time.sleep(0.05)
    except KeyboardInterrupt:
        pass


class _Clock:
    """Sleeps until the wall clock reaches simulated time / speed."""

    def __init__(self, speed: float) -> None:
        self.speed, self.start = speed, time.perf_counter()

    def wait(self, sim_t: float) -> None:
        ahead = sim_t / self.speed - (time.perf_counter() - self.start)
        if ahead > 0:
            time.sleep(ahead)


def view_live(
    scenario, speed: float = 1.0, max_seconds: float | None = None, on_start: Callable | None = None
) -> dict[str, Any]:
    """Run ``scenario`` live in the viewer; returns the run's metrics (closing the window or
    Ctrl-C stops it, keeping the ticks done)."""
    from neuroavoid.sim import loop as _loop
    from neuroavoid.sim import runner

    sim = runner.build_simulation(scenario)
    cfg = scenario.controller
    inputs = _loop.prepare_inputs(sim)
    handle = _launch(sim.model, sim.data)
    if on_start is not None:
        on_start()
    _draw_path(handle, _sample(inputs.table[:, 0:3]))
    arm = sim.arm
    logs = _loop.new_log(inputs.n_ticks, arm.n, len(arm.links), len(sim.obstacles),
                         cfg.m_task, False,
                         *runner._self_sizes(sim))  # fmt: skip
    clock = _Clock(speed)
    wall_limit = time.perf_counter() + max_seconds if max_seconds else None

    def tick(done: int) -> None:
        if not handle.is_running():
            raise KeyboardInterrupt  # the window was closed: stop, keep what was done
        if wall_limit is not None and time.perf_counter() > wall_limit:
            raise KeyboardInterrupt
        handle.sync()
        clock.wait(done * cfg.control_period)

    # A frame every 1 / VIEW_HZ of wall time; mj_step under the viewer's lock (it draws data
    # from its own thread).
    chunk_ticks = max(1, int(round(speed / VIEW_HZ / cfg.control_period)))
    start = time.perf_counter()
    try:
        done, stage_s, physics_error, interrupted = _loop.run_loop(
            sim, logs, inputs, tick, chunk_ticks=chunk_ticks, lock=handle.lock
        )
        handle.sync()
        if not interrupted:
            _hold(handle, wall_limit)
    finally:
        _close(handle)
    wall = time.perf_counter() - start
    result = runner.finish(sim, logs, done, stage_s, wall, physics_error, interrupted)
    return result.metrics


def _run_metrics(folder: Path) -> dict:
    """A saved run's metrics.json ({} where there is none)."""
    path = folder / "metrics.json"
    return json.loads(path.read_text()) if path.is_file() else {}


def scenario_of_log(folder: Path, scenario_arg: str | None, metrics: dict | None = None):
    """The scenario of a saved run: the one given, else the bundled one its metrics name (with
    the method it ran); ``metrics``: the run's metrics.json, where the caller has read it."""
    from neuroavoid.sim.scenario import load_scenario

    metrics = _run_metrics(folder) if metrics is None else metrics
    name = scenario_arg or metrics.get("scenario")
    if not name:
        raise NeuroavoidError(
            f"{str(folder)!r} has no metrics.json naming its scenario; give it: "
            "neuroavoid view SCENARIO --log DIR"
        )
    try:
        scenario = load_scenario(name)
    except NeuroavoidError as exc:
        raise NeuroavoidError(
            f"the run in {str(folder)!r} names scenario {name!r}, which is not found ({exc}); "
            "give its file: neuroavoid view SCENARIO.toml --log DIR"
        ) from None
    logged = metrics.get("scenario")
    if scenario_arg and logged and scenario.name != logged:
        raise NeuroavoidError(
            f"the run in {str(folder)!r} is of scenario {logged!r}, not {scenario.name!r}: "
            f"replaying it on another scene shows wrong motions; give {logged!r} (or its file), "
            "or leave SCENARIO out"
        )
    method = metrics.get("method")
    return scenario.with_method(method) if method else scenario


def view_log(
    folder: Path,
    scenario_arg: str | None = None,
    speed: float = 1.0,
    loop: bool = False,
    max_seconds: float | None = None,
    on_start: Callable | None = None,
) -> int:
    """Replay ``folder/log.npz`` in the viewer at real time; returns the frames shown."""
    from neuroavoid.sim.build import scene_digest
    from neuroavoid.sim.runner import build_simulation

    folder = Path(folder)
    path = folder / "log.npz"
    if not path.is_file():
        raise NeuroavoidError(f"no log.npz in {str(folder)!r} (a folder written by `run`)")
    metrics = _run_metrics(folder)
    scenario = scenario_of_log(folder, scenario_arg, metrics)
    try:  # every array now: a damaged file fails here, not in the middle of the replay
        with np.load(path) as npz:
            log = {key: npz[key] for key in npz.files}
        t, q = log["t"], log["q"]
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise NeuroavoidError(
            f"{str(path)!r} cannot be read ({type(exc).__name__}: {exc}): it is damaged or "
            "not a run's log; run the scenario again"
        ) from None
    sim = build_simulation(scenario)
    model, data, arm = sim.model, sim.data, sim.arm
    logged = metrics.get("scene_digest")
    if logged and logged != scene_digest(model):
        raise NeuroavoidError(
            f"the run in {str(folder)!r} was made on another model than scenario "
            f"{scenario.name!r} builds now (its scene digest {logged} differs): replaying it "
            "would show wrong motions; give the scenario file it was run with"
        )
    if q.shape[1:] != (len(arm.qpos_adr),):
        raise NeuroavoidError(
            f"the log in {str(folder)!r} has {q.shape[1]} joints, scenario "
            f"{scenario.name!r} {len(arm.qpos_adr)}: give the scenario it was run with"
        )
    ids = np.asarray(sim.mocap_ids, dtype=int)
    obstacle_pos = log["obstacle_pos"] if ids.size else None
    handle = _launch(model, data)
    if on_start is not None:
        on_start()
    _draw_path(handle, _sample(log["r_des"]))
    dt = scenario.controller.control_period
    clock = _Clock(speed)
    wall_limit = time.perf_counter() + max_seconds if max_seconds else None
    frames, shown = max(1, len(t)), 0
    step = max(1, int(round(speed / VIEW_HZ / dt)))
    try:
        while handle.is_running():
            for k in range(0, frames, step):
                if not handle.is_running():
                    break
                if wall_limit is not None and time.perf_counter() > wall_limit:
                    return shown
                with handle.lock():
                    data.qpos[arm.qpos_adr] = q[k]
                    for j, m in enumerate(ids):
                        if m >= 0 and obstacle_pos is not None:
                            data.mocap_pos[m] = obstacle_pos[k, j]
                    data.time = float(t[k])
                    mujoco.mj_forward(model, data)
                handle.sync()
                shown += 1
                clock.wait(k * dt)
            if not loop:
                _hold(handle, wall_limit)
                break
            clock = _Clock(speed)
    except KeyboardInterrupt:
        pass
    finally:
        _close(handle)
    return shown
