"""Headless MP4 of a run: the logged states replayed through MuJoCo's renderer (EGL or OSMesa).

Rendering is a replay of the log (qpos and obstacle positions per tick), so it never slows the
simulation or changes its timing figures.  The desired end-effector path is drawn as small
spheres.  ``MUJOCO_GL`` must be set before mujoco is imported (the CLI sets ``egl`` if unset).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from neuroavoid.errors import NeuroavoidError

__all__ = ["render_video", "frame_count"]


def frame_count(duration: float, fps: int) -> int:
    """Frames at t = k / fps for k = 0 .. floor(duration * fps - 1e-9)."""
    return int(np.floor(duration * fps - 1e-9)) + 1


def render_video(
    sim,
    log,
    path: Path,
    fps: int = 30,
    width: int = 640,
    height: int = 480,
    camera: str | None = "front",
    still: Path | None = None,
) -> int:
    """Write ``path`` (MP4, H.264); returns the number of frames.  ``still``: also save a PNG of
    the middle frame."""
    import imageio.v2 as imageio

    model, data = sim.model, sim.data
    t = log["t"]
    if len(t) == 0:
        return 0
    dt = sim.scenario.controller.control_period
    n_frames = frame_count(len(t) * dt, fps)
    cam = (
        camera
        if camera and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) >= 0
        else -1
    )
    path = Path(path)
    tmp = path.with_name(path.stem + ".part.mp4")
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except mujoco.FatalError as exc:
        raise NeuroavoidError(
            f"cannot create an OpenGL context for the video ({exc}); set MUJOCO_GL=egl (or "
            "osmesa) before mujoco is first imported, or pass --no-video"
        ) from exc
    path_points = log["r_des"][:: max(1, len(t) // 120)]
    writer = imageio.get_writer(tmp, fps=fps, codec="libx264", quality=7, macro_block_size=1)
    try:
        for f in range(n_frames):
            k = min(int(round(f / fps / dt)), len(t) - 1)
            data.qpos[sim.arm.qpos_adr] = log["q"][k]
            for j, m in enumerate(sim.mocap_ids):
                if m >= 0:
                    data.mocap_pos[m] = log["obstacle_pos"][k, j]
            mujoco.mj_kinematics(model, data)
            renderer.update_scene(data, camera=cam)
            scene = renderer.scene
            for p in path_points:
                if scene.ngeom >= scene.maxgeom:
                    break
                mujoco.mjv_initGeom(
                    scene.geoms[scene.ngeom],
                    mujoco.mjtGeom.mjGEOM_SPHERE,
                    np.array([0.01, 0, 0]),
                    p,
                    np.eye(3).ravel(),
                    np.array([0.1, 0.8, 0.2, 1.0], dtype=np.float32),
                )
                scene.ngeom += 1
            frame = renderer.render()
            writer.append_data(frame)
            if still is not None and f == n_frames // 2:
                imageio.imwrite(still, frame)
    except BaseException:  # an error or Ctrl-C while rendering: no partial file is left
        writer.close()
        renderer.close()
        tmp.unlink(missing_ok=True)
        raise
    writer.close()
    renderer.close()
    tmp.replace(path)
    return n_frames
