"""neuroavoid in your own loop: the Menagerie Panda holds its hand on a mocap target while a
ball, a free body under gravity, is thrown at its forearm.

    python -m neuroavoid.examples.own_loop [--video out/own_loop.mp4] [--method smooth|none]

Nothing about the ball's motion is scripted: it is released once (the keyframe's velocity) and
MuJoCo's physics moves it; the controller reads its pose from ``MjData`` every tick and its
velocity from the pose's change.  The loop is a plain ``mj_step`` loop::

    ctrl = neuroavoid.Controller(model, "attachment_site", obstacles=["ball_geom"], config=cfg)
    while data.time < duration:
        out = ctrl.step(data, target_pos, target_vel)
        ctrl.apply(data, out)
        mujoco.mj_step(model, data)

Without ``--method`` both runs are made (avoidance, then none) and their metrics printed.
The scene (``neuroavoid.examples.scene``) rewrites the Panda with velocity servos through
``neuroavoid.prepare_arm`` (the Menagerie model itself has position actuators).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # headless video; read when mujoco is imported

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import neuroavoid  # noqa: E402
from neuroavoid.examples.scene import build_scene  # noqa: E402

DURATION = 1.2  # [s]
THROW_TIME = 0.3  # [s] from release to the aim point (the top of its arc)
AIM = (0.42, 0.0, 0.62)  # [m] a point on the forearm's axis
OFFSET = (0.0, 0.2, -0.5 * 9.81 * THROW_TIME**2)  # release point from AIM [m]


def run(method: str, video: str | None = None) -> dict:
    model, info = build_scene(True, OFFSET, THROW_TIME, AIM)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(info["key"]).id)
    cfg = neuroavoid.ControllerConfig(method=method, distance="surface", d1=0.02, d2=0.06)
    # max_error: the sphere's circumscribed polytope may be up to 2 cm larger than the ball.
    ctrl = neuroavoid.Controller(
        model, info["ee_site"], obstacles=["ball_geom"], config=cfg, max_error=0.02
    )
    ball = model.geom("ball_geom").id
    arm_bodies = {model.body(name).id for name in info["arm_bodies"]}
    arm_geoms = [
        g
        for g in range(model.ngeom)
        if int(model.geom_bodyid[g]) in arm_bodies
        and (model.geom_contype[g] or model.geom_conaffinity[g])
    ]
    renderer = mujoco.Renderer(model, 480, 640) if video else None
    frames: list = []
    contact_steps, worst, clearance = 0, 0.0, np.inf
    statuses: dict[str, int] = {}
    times = []
    target_mocap = int(model.body_mocapid[model.body(info["target_body"]).id])
    while data.time < DURATION - 1e-9:
        pos, vel = info["target_path"](data.time)
        data.mocap_pos[target_mocap] = pos
        tic = time.perf_counter()
        out = ctrl.step(data, pos, vel)
        times.append(time.perf_counter() - tic)
        ctrl.apply(data, out)
        statuses[out.status] = statuses.get(out.status, 0) + 1
        # Ground truth at the state the controller saw: MuJoCo's distances.
        clearance = min(
            clearance,
            min(mujoco.mj_geomDistance(model, data, ball, g, 1.0, None) for g in arm_geoms),
        )
        worst = max(worst, float(np.linalg.norm(data.site(info["ee_site"]).xpos - pos)))
        mujoco.mj_step(model, data)
        pairs = data.contact.geom[: data.ncon]
        hit = np.any(((pairs[:, 0] == ball) & np.isin(pairs[:, 1], arm_geoms))
                     | ((pairs[:, 1] == ball) & np.isin(pairs[:, 0], arm_geoms)))  # fmt: skip
        contact_steps += bool(hit)
        if renderer is not None and len(frames) < data.time * 30:
            renderer.update_scene(data)
            frames.append(renderer.render())
    if renderer is not None and video:
        import imageio

        Path(video).parent.mkdir(parents=True, exist_ok=True)
        imageio.mimwrite(video, frames, fps=30)
    us = np.asarray(times) * 1e6
    return {
        "method": method,
        "arm_ball_contact_steps": contact_steps,
        "min_arm_ball_distance_m": float(clearance),
        "max_hand_error_m": worst,
        "statuses": statuses,
        "step_p50_us": float(np.percentile(us, 50)),
        "step_p99_us": float(np.percentile(us, 99)),
    }


def escape_speeds() -> dict[str, float]:
    """How fast each forearm body can move (any direction in y or z) while the hand holds its
    position: a linear program over the null space of J_e within the servos' speed limits, at
    the start pose."""
    from scipy.optimize import linprog

    model, info = build_scene(True, OFFSET, THROW_TIME, AIM)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(info["key"]).id)
    mujoco.mj_forward(model, data)
    prepared = info["prepared"]
    dofs = [model.joint(j).dofadr[0] for j in prepared.joints]
    jac = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jac, None, model.site(info["ee_site"]).id)
    J_e = jac[:, dofs]
    bounds = [(-v, v) for v in prepared.velocity_limits]
    out = {}
    for body in ("link4", "link5", "link6"):
        b = model.body(body).id
        mujoco.mj_jac(model, data, jac, None, data.xpos[b], b)
        best = 0.0
        for u in np.vstack([np.eye(3)[1:], -np.eye(3)[1:]]):
            res = linprog(-(u @ jac[:, dofs]), A_eq=J_e, b_eq=np.zeros(3), bounds=bounds)
            best = max(best, -res.fun)
        out[body] = float(best)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--method", choices=("smooth", "none"))
    parser.add_argument("--video", help="MP4 of the (first) run")
    args = parser.parse_args()
    speeds = ", ".join(f"{b} {v:.2f} m/s" for b, v in escape_speeds().items())
    print(f"fastest escape (y or z) with the hand held still: {speeds}")
    methods = [args.method] if args.method else ["smooth", "none"]
    for i, method in enumerate(methods):
        result = run(method, args.video if i == 0 else None)
        print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                       for k, v in result.items()))  # fmt: skip


if __name__ == "__main__":
    main()
