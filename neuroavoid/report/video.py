"""Headless MP4 of a run: the logged states replayed through MuJoCo's renderer (EGL or OSMesa).

Rendering is a replay of the log (qpos and obstacle positions per tick), so it never slows the
simulation or changes its timing figures.  The desired end-effector path is drawn as a line.
``MUJOCO_GL`` must be set before mujoco is imported (the CLI sets ``egl`` if unset).

On a CPU (Mesa's llvmpipe) a frame's cost is mostly fill rate: the renderer is set up for
that (an offscreen buffer the size of the frame, no multisampling, a 1024 shadow map; shadows,
the floor's reflection and the skybox are kept), and frames are split across worker
processes, each with its own renderer, while the parent writes them, in order, to one H.264
encoder.  :func:`render_videos` renders several videos through one pool (``compare``).
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from neuroavoid.errors import NeuroavoidError

__all__ = [
    "VideoJob",
    "frame_count",
    "parse_size",
    "render_video",
    "render_videos",
    "video_job",
    "FrameRenderer",
]

#: Frames per task handed to a worker (about a third of a second of video at 30 fps).
CHUNK = 10
#: Below this many frames a video is rendered in the calling process (a worker costs about a
#: second to start).
MIN_POOL_FRAMES = 90
PATH_RGBA = np.array([0.1, 0.8, 0.2, 1.0], dtype=np.float32)
PATH_WIDTH = 4.0  # pixels (line geoms)
PATH_POINTS = 120


def frame_count(duration: float, fps: int) -> int:
    """Frames at t = k / fps for k = 0 .. floor(duration * fps - 1e-9)."""
    return int(np.floor(duration * fps - 1e-9)) + 1


def parse_size(text: str) -> tuple[int, int]:
    """``"640x480"`` -> (640, 480); sizes from 16 to 3840 x 2160, even (H.264 4:2:0)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise NeuroavoidError(f"--video-size {text!r}: expected WxH, e.g. 640x480") from None
    if not (16 <= w <= 3840 and 16 <= h <= 2160) or w % 2 or h % 2:
        raise NeuroavoidError(
            f"--video-size {text!r}: width and height must be even, 16..3840 x 16..2160"
        )
    return w, h


@dataclass
class VideoJob:
    """One video to render: a model, the logged states, where to write it."""

    model: mujoco.MjModel
    qpos_adr: NDArray[np.int_]
    mocap_ids: NDArray[np.int_]
    q: NDArray[np.float64]  # (ticks, n) logged joint positions
    obstacle_pos: NDArray[np.float64]  # (ticks, n_obstacles, 3)
    path_points: NDArray[np.float64]  # desired end-effector path, drawn as a line
    dt: float  # control period of the log [s]
    path: Path
    fps: int = 30
    width: int = 640
    height: int = 480
    camera: str | None = "front"
    still: Path | None = None

    @property
    def n_frames(self) -> int:
        return frame_count(len(self.q) * self.dt, self.fps) if len(self.q) else 0


def video_job(
    sim,
    log,
    path: Path,
    fps: int = 30,
    width: int = 640,
    height: int = 480,
    camera: str | None = "front",
    still: Path | None = None,
) -> VideoJob:
    """The video of a run (``sim`` from :func:`neuroavoid.sim.runner.build_simulation`, its log)."""
    if fps < 1 or fps > 240:
        raise NeuroavoidError(f"--video-fps {fps}: expected 1..240 frames per second")
    t = log["t"]
    n_obs = len(sim.mocap_ids)
    obstacle_pos = log["obstacle_pos"] if n_obs else np.zeros((len(t), 0, 3))
    return VideoJob(
        model=sim.model,
        qpos_adr=np.asarray(sim.arm.qpos_adr),
        mocap_ids=np.asarray(sim.mocap_ids, dtype=int),
        q=np.asarray(log["q"]),
        obstacle_pos=np.asarray(obstacle_pos),
        path_points=np.asarray(log["r_des"][:: max(1, len(t) // PATH_POINTS)]),
        dt=sim.scenario.controller.control_period,
        path=Path(path),
        fps=fps,
        width=width,
        height=height,
        camera=camera,
        still=Path(still) if still is not None else None,
    )


class FrameRenderer:
    """Renders the frames of one job (own copy of the model, own OpenGL context)."""

    def __init__(self, job: VideoJob) -> None:
        self.job = job
        model = mujoco.MjModel.__copy__(job.model)
        # Fill rate is what a CPU renderer pays for: the offscreen buffer is the frame's size
        # (the scene asks 1280x960), no multisampling, a 1024 shadow map (4096 by default).
        model.vis.global_.offwidth = job.width
        model.vis.global_.offheight = job.height
        model.vis.quality.offsamples = 0
        model.vis.quality.shadowsize = min(int(model.vis.quality.shadowsize), 1024)
        self.model = model
        self.data = mujoco.MjData(model)
        cam = job.camera
        self.cam = (
            cam if cam and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, cam) >= 0 else -1
        )
        try:
            self.renderer = mujoco.Renderer(model, height=job.height, width=job.width)
        except mujoco.FatalError as exc:
            raise NeuroavoidError(
                f"cannot create an OpenGL context for the video ({exc}); set MUJOCO_GL=egl (or "
                "osmesa) before mujoco is first imported, or pass --no-video"
            ) from exc
        self._eye = np.eye(3).ravel()
        self._zero = np.zeros(3)

    def frame(self, f: int) -> NDArray[np.uint8]:
        job, model, data = self.job, self.model, self.data
        k = min(int(round(f / job.fps / job.dt)), len(job.q) - 1)
        data.qpos[job.qpos_adr] = job.q[k]
        for j, m in enumerate(job.mocap_ids):
            if m >= 0:
                data.mocap_pos[m] = job.obstacle_pos[k, j]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)  # camera and light poses (a fresh MjData has none)
        self.renderer.update_scene(data, camera=self.cam)
        scene = self.renderer.scene
        pts = job.path_points
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            if scene.ngeom >= scene.maxgeom:
                break
            g = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(
                g, mujoco.mjtGeom.mjGEOM_LINE, self._zero, self._zero, self._eye, PATH_RGBA
            )
            mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, PATH_WIDTH, a, b)
            g.emission = 1.0  # its own colour from every side (a line has no useful normal)
            scene.ngeom += 1
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()


# Worker side: the jobs arrive once (initializer), tasks are (job, first frame, end frame).
_JOBS: list[VideoJob] = []
_RENDERERS: dict[int, FrameRenderer] = {}


def _init_worker(jobs: list[VideoJob], threads: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops us
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    os.environ.setdefault("LP_NUM_THREADS", str(threads))  # Mesa llvmpipe's raster threads
    _JOBS[:] = jobs


def _render_chunk(task: tuple[int, int, int]) -> tuple[int, int, NDArray[np.uint8]]:
    job, start, stop = task
    if job not in _RENDERERS:
        _RENDERERS[job] = FrameRenderer(_JOBS[job])
    r = _RENDERERS[job]
    return job, start, np.stack([r.frame(f) for f in range(start, stop)])


class Progress:
    """Frames, rate and ETA on stderr (one line, redrawn at most 5 times a second)."""

    def __init__(self, total: int, enabled: bool, label: str = "video") -> None:
        self.total, self.done, self.enabled, self.label = total, 0, enabled, label
        self.start = self.last = time.perf_counter()

    def add(self, n: int) -> None:
        self.done += n
        now = time.perf_counter()
        if not self.enabled or (now - self.last < 0.2 and self.done < self.total):
            return
        self.last = now
        elapsed = now - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        eta_text = f"{eta:5.1f} s" if math.isfinite(eta) else "  ?"
        width = 30
        bar = "#" * int(width * self.done / max(self.total, 1))
        sys.stderr.write(
            f"\r{self.label} [{bar:<{width}}] {self.done}/{self.total} frames  "
            f"{rate:5.1f} fps  ETA {eta_text}  "
        )
        if self.done >= self.total:
            sys.stderr.write(f"\n{self.label}: {self.total} frames in {elapsed:.1f} s\n")
        sys.stderr.flush()


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def _open_writer(job: VideoJob) -> Any:
    import imageio.v2 as imageio

    tmp = _part(job)
    tmp.parent.mkdir(parents=True, exist_ok=True)
    return imageio.get_writer(
        tmp,
        fps=job.fps,
        codec="libx264",
        quality=7,
        macro_block_size=1,
        ffmpeg_params=["-preset", "veryfast"],
        ffmpeg_log_level="error",
    )


def _part(job: VideoJob) -> Path:
    return job.path.with_name(job.path.stem + ".part.mp4")


def render_videos(
    jobs: Sequence[VideoJob],
    workers: int | None = None,
    progress: bool = False,
    on_done: Callable[[VideoJob], None] | None = None,
) -> list[int]:
    """Render ``jobs`` (each to its ``path``, through ``path.stem + '.part.mp4'``); returns
    the frame counts.  ``workers``: processes (default: the usable cores; 1 renders here).

    A video is complete when it has its name; an error or Ctrl-C while rendering removes the
    unfinished ones (finished ones stay) and is raised again.
    """
    import imageio.v2 as imageio

    jobs = list(jobs)
    counts = [j.n_frames for j in jobs]
    total = sum(counts)
    if workers is None:
        workers = default_workers()
    tasks = [(i, s, min(s + CHUNK, n)) for i, n in enumerate(counts) for s in range(0, n, CHUNK)]
    workers = max(1, min(workers, len(tasks)))
    if total < MIN_POOL_FRAMES:
        workers = 1
    bar = Progress(total, progress and total > 0)
    writers: dict[int, Any] = {}
    written = [0] * len(jobs)
    pool = None
    local: dict[int, FrameRenderer] = {}
    try:
        if workers > 1:
            ctx = multiprocessing.get_context("spawn")  # no OpenGL state inherited
            threads = max(1, default_workers() // workers)
            pool = ctx.Pool(workers, initializer=_init_worker, initargs=(jobs, threads))
            results = pool.imap(_render_chunk, tasks)
        else:

            def _here():
                for i, s, e in tasks:
                    if i not in local:
                        local[i] = FrameRenderer(jobs[i])
                    yield i, s, np.stack([local[i].frame(f) for f in range(s, e)])

            results = _here()
        for i, start, frames in results:
            job = jobs[i]
            if i not in writers:
                writers[i] = _open_writer(job)
            for f, frame in enumerate(frames, start):
                writers[i].append_data(frame)
                if job.still is not None and f == counts[i] // 2:
                    job.still.parent.mkdir(parents=True, exist_ok=True)
                    imageio.imwrite(job.still, frame)
            written[i] += len(frames)
            bar.add(len(frames))
            if written[i] == counts[i]:
                writers.pop(i).close()
                _part(job).replace(job.path)
                if i in local:
                    local.pop(i).close()
                if on_done is not None:
                    on_done(job)
    except BaseException:  # an error or Ctrl-C while rendering: no partial file is left
        if pool is not None:
            pool.terminate()
        for i, w in writers.items():
            w.close()
            _part(jobs[i]).unlink(missing_ok=True)
        if progress and total:
            sys.stderr.write("\n")
        raise
    finally:
        for r in local.values():
            r.close()
        if pool is not None:
            pool.close()
            pool.join()
    return counts


def render_video(
    sim,
    log,
    path: Path,
    fps: int = 30,
    width: int = 640,
    height: int = 480,
    camera: str | None = "front",
    still: Path | None = None,
    workers: int | None = None,
    progress: bool = False,
) -> int:
    """Write ``path`` (MP4, H.264); returns the number of frames.  ``still``: also save a PNG of
    the middle frame."""
    if len(log["t"]) == 0:
        return 0
    job = video_job(sim, log, path, fps, width, height, camera, still)
    return render_videos([job], workers=workers, progress=progress)[0]
