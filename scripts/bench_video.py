"""Render time of the 10 s pa10-crossing clip (640x480, 30 fps): before and after, same run.

``before`` is the renderer as it was (one process; the scene's 1280x960 offscreen buffer with 4
samples, a 4096 shadow map, the desired path as 120 spheres, x264 preset medium), ``after`` is
:func:`neuroavoid.report.video.render_video` (worker processes; see its module docstring), also with
one worker.  The runs alternate (``--repeat``) and the machine's load is printed with each.

    python scripts/bench_video.py [--repeat 1] [--out out/bench_video] [--skip-before]
"""

from __future__ import annotations

import argparse
import os
import resource
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import imageio.v2 as imageio
import mujoco
import numpy as np

from neuroavoid.report.video import frame_count, render_video
from neuroavoid.sim.runner import build_simulation, run
from neuroavoid.sim.scenario import load_scenario


def before(sim, log, path: Path, still: Path, fps: int = 30, width: int = 640, height: int = 480):
    """The previous renderer, kept here as the baseline."""
    model, data = sim.model, sim.data
    t = log["t"]
    dt = sim.scenario.controller.control_period
    n_frames = frame_count(len(t) * dt, fps)
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "front")
    renderer = mujoco.Renderer(model, height=height, width=width)
    points = log["r_des"][:: max(1, len(t) // 120)]
    writer = imageio.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=1)
    for f in range(n_frames):
        k = min(int(round(f / fps / dt)), len(t) - 1)
        data.qpos[sim.arm.qpos_adr] = log["q"][k]
        for j, m in enumerate(sim.mocap_ids):
            if m >= 0:
                data.mocap_pos[m] = log["obstacle_pos"][k, j]
        mujoco.mj_kinematics(model, data)
        renderer.update_scene(data, camera=cam)
        scene = renderer.scene
        for p in points:
            mujoco.mjv_initGeom(
                scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE, np.array([0.01, 0, 0]),
                p, np.eye(3).ravel(), np.array([0.1, 0.8, 0.2, 1.0], dtype=np.float32),
            )  # fmt: skip
            scene.ngeom += 1
        frame = renderer.render()
        writer.append_data(frame)
        if f == n_frames // 2:
            imageio.imwrite(still, frame)
    writer.close()
    renderer.close()
    return n_frames


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def cpu_seconds() -> float:
    """CPU time of this process (all its threads: Mesa's too) and of its finished children
    (worker processes, the encoder): what a render costs whatever else the machine runs."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--out", default="out/bench_video")
    parser.add_argument("--skip-before", action="store_true")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result = run(load_scenario("pa10-crossing"))
    sim = result.simulation or build_simulation(result.scenario)
    log = result.log
    print(f"pa10-crossing: {len(log['t'])} ticks, {frame_count(10.0, 30)} frames at 640x480, "
          f"{os.cpu_count()} cores")  # fmt: skip
    variants = [
        ("before", lambda: before(sim, log, out / "before.mp4", out / "before.png")),
        ("after", lambda: render_video(sim, log, out / "after.mp4", still=out / "after.png")),
        ("after, 1 worker",
         lambda: render_video(sim, log, out / "after1.mp4", workers=1)),
    ]  # fmt: skip
    if args.skip_before:
        variants = variants[1:]
    times: dict[str, list[float]] = {name: [] for name, _ in variants}
    for _ in range(args.repeat):
        for name, fn in variants:
            la = load()
            t0, c0 = time.perf_counter(), cpu_seconds()
            n = fn()
            dt, cpu = time.perf_counter() - t0, cpu_seconds() - c0
            times[name].append(dt)
            print(f"{name:<16} {n} frames in {dt:6.1f} s ({n / dt:5.1f} fps), CPU {cpu:6.1f} s;"
                  f"  load average before {la}, after {load()}", flush=True)  # fmt: skip
    for name, ts in times.items():
        print(f"{name:<16} best {min(ts):6.1f} s  of {len(ts)}")
    print(f"stills: {out / 'before.png'}, {out / 'after.png'}")


if __name__ == "__main__":
    main()
