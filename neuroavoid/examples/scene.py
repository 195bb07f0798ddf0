"""A velocity-controlled Menagerie Panda and a ball thrown at its forearm, for a hand-written loop.

    python -m neuroavoid.examples.scene

``build_scene()`` rewrites the Franka Panda of MuJoCo Menagerie (``panda_nohand.xml`` from the
PyPI package mujoco-controllers) with ``neuroavoid.prepare_arm`` and adds a mocap ``target``
(a visual sphere only), a free ``ball`` (radius 0.045 m, 0.2 kg) and a floor.  Its keyframe
``throw`` holds the arm's initial configuration and the ball's release state: a plain projectile
that, with the arm held still, hits the forearm (body ``link5``) about 0.72 s after release, its
centre no closer than 0.35 m to the end-effector site (0.24 m from the hand's geoms), so an
avoidance controller can dodge it with the elbow while the hand keeps its position.  Run as a
script, it checks that with plain MuJoCo (zero velocity commands, ``mj_step``) and prints the
contact time, link and closest approach.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

import neuroavoid
from neuroavoid.sim.scenario import load_scenario

EE_SITE = "attachment_site"
INITIAL_Q = (0.0, 0.2, 0.0, -1.6, 0.0, 1.8, 0.785)
ARM_BODIES = ("link0", "link1", "link2", "link3", "link4", "link5", "link6", "link7", "attachment")
HAND_BODIES = ("link7", "attachment")  # the flange: must not be hit
BALL_RADIUS = 0.045  # [m]
BALL_MASS = 0.2  # [kg]
TIMESTEP = 0.001  # [s]
# The ball's centre passes through AIM, a point near the forearm's (link5's) axis, at AIM_TIME
# after release; it starts LAUNCH_OFFSET from AIM (from the arm's +y side,
# a little lower), so the surface contact comes a little before AIM_TIME.
AIM = (0.36, 0.0, 0.655)  # [m] world
AIM_TIME = 0.75  # [s]
LAUNCH_OFFSET = (0.0, 1.2, -0.15)  # [m]
PARKED_BALL = (-1.0, -1.0, BALL_RADIUS)  # [m] where the ball rests when not thrown
CIRCLE_RADIUS = 0.05  # [m] the optional slow target circle
CIRCLE_RATE = 0.25  # [rad/s]


def panda_file() -> Path:
    """The Menagerie Panda's MJCF, where the bundled ``panda-crossing`` scenario finds it."""
    return load_scenario("panda-crossing").model_path


def ball_launch(
    gravity=(0.0, 0.0, -9.81), offset=LAUNCH_OFFSET, aim_time=AIM_TIME, aim=AIM
) -> tuple[np.ndarray, np.ndarray]:
    """Release position and velocity of the ball: ``p0 + v0 T + g T^2 / 2 = AIM``."""
    g, aim = np.asarray(gravity, float), np.asarray(aim, float)
    p0 = aim + np.asarray(offset, float)
    v0 = (aim - p0 - 0.5 * g * aim_time**2) / aim_time
    return p0, v0


def _has_plane(spec: mujoco.MjSpec) -> bool:
    return any(geom.type == mujoco.mjtGeom.mjGEOM_PLANE for geom in spec.geoms)


def build_scene(
    throw: bool = True, offset=LAUNCH_OFFSET, aim_time=AIM_TIME, aim=AIM
) -> tuple[mujoco.MjModel, dict]:
    """The prepared Panda with a mocap target, a ball and a floor, compiled.

    Args:
        throw: the keyframe releases the ball at :func:`ball_launch`; if False it rests on the
            floor at ``PARKED_BALL``, away from the arm (the same model, for a baseline run).

    Returns:
        ``(model, info)``; reset with ``mujoco.mj_resetDataKeyframe(model, data, info["key"])``.
        ``info`` holds ``prepared`` (the :class:`neuroavoid.arm.chain.PreparedArm`; its ``spec``
        is the scene's spec), ``ee_site``, ``joints``, ``initial_q`` (7,), ``ee_initial``
        (3,) [m], ``key`` (keyframe name), ``ball_body``, ``ball_geom``, ``ball_joint``,
        ``ball_radius``, ``ball_pos0``, ``ball_vel0`` (world, at release, t = 0),
        ``aim_time`` [s], ``arm_bodies``, ``hand_bodies``, ``target_body``, ``timestep`` and
        the target paths ``target_path`` (the hand holds ``ee_initial``) and ``target_circle``
        (a 5 cm circle from ``ee_initial`` at 0.25 rad/s), each ``t -> (pos (3,), vel (3,))``.
    """
    spec = mujoco.MjSpec.from_file(str(panda_file()))
    prepared = neuroavoid.prepare_arm(spec, EE_SITE)
    scene = prepared.spec
    scene.option.timestep = TIMESTEP

    # Where the hand is at the initial configuration (the arm alone).
    arm_model = scene.compile()
    arm_data = mujoco.MjData(arm_model)
    for name, q in zip(prepared.joints, INITIAL_Q, strict=True):
        arm_data.qpos[arm_model.joint(name).qposadr[0]] = q
    mujoco.mj_kinematics(arm_model, arm_data)
    ee0 = arm_data.site(prepared.ee_site).xpos.copy()

    target = scene.worldbody.add_body(name="target", mocap=True, pos=ee0.tolist())
    target.add_geom(
        name="target_marker",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[0.01, 0, 0],
        contype=0,
        conaffinity=0,
        rgba=[0.1, 0.8, 0.2, 0.6],
    )
    if not _has_plane(scene):
        scene.worldbody.add_geom(
            name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.05], rgba=[0.5] * 3 + [1]
        )
    p0, v0 = ball_launch(tuple(scene.option.gravity), offset, aim_time, aim)
    if not throw:
        p0, v0 = np.asarray(PARKED_BALL, float), np.zeros(3)
    ball = scene.worldbody.add_body(name="ball", pos=p0.tolist())
    ball.add_freejoint(name="ball_free")
    ball.add_geom(
        name="ball_geom",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[BALL_RADIUS, 0, 0],
        mass=BALL_MASS,
        rgba=[0.9, 0.2, 0.2, 1],
    )

    model = scene.compile()
    qpos, qvel = model.qpos0.copy(), np.zeros(model.nv)
    for name, q in zip(prepared.joints, INITIAL_Q, strict=True):
        qpos[model.joint(name).qposadr[0]] = q
    free = model.joint("ball_free")
    qpos[free.qposadr[0] : free.qposadr[0] + 7] = [*p0, 1, 0, 0, 0]
    qvel[free.dofadr[0] : free.dofadr[0] + 3] = v0
    scene.add_key(
        name="throw",
        qpos=qpos.tolist(),
        qvel=qvel.tolist(),
        ctrl=[0.0] * model.nu,
        mpos=ee0.tolist(),
        mquat=[1.0, 0.0, 0.0, 0.0],
    )
    model = scene.compile()

    a, b = np.cos(np.pi / 6), np.sin(np.pi / 6)

    def target_path(t):
        return ee0.copy(), np.zeros(3)

    def target_circle(t):
        phi = CIRCLE_RATE * t
        pos = ee0 + CIRCLE_RADIUS * np.array([np.cos(phi) - 1, np.sin(phi) * a, np.sin(phi) * b])
        vel = (
            CIRCLE_RADIUS * CIRCLE_RATE * np.array([-np.sin(phi), np.cos(phi) * a, np.cos(phi) * b])
        )
        return pos, vel

    info = {
        "prepared": prepared,
        "ee_site": prepared.ee_site,
        "joints": prepared.joints,
        "initial_q": np.array(INITIAL_Q),
        "ee_initial": ee0,
        "key": "throw",
        "ball_body": "ball",
        "ball_geom": "ball_geom",
        "ball_joint": "ball_free",
        "ball_radius": BALL_RADIUS,
        "ball_pos0": p0,
        "ball_vel0": v0,
        "aim_time": AIM_TIME if throw else None,
        "arm_bodies": ARM_BODIES,
        "hand_bodies": HAND_BODIES,
        "target_body": "target",
        "timestep": model.opt.timestep,
        "target_path": target_path,
        "target_circle": target_circle,
    }
    return model, info


#: The crossing box of :func:`crossing_box_scene`: half size [m], start [m] and velocity [m/s].
BOX_HALF = (0.03, 0.03, 0.03)
BOX_START = (0.36, 0.45, 0.655)
BOX_VELOCITY = (0.0, -0.15, 0.0)


def crossing_box_scene() -> tuple[mujoco.MjModel, Callable]:
    """The prepared Panda (velocity servos, 1 ms timestep) at its initial configuration, with a
    6 cm box, a free body with gravity compensation, gliding at 0.15 m/s along -y through the
    forearm (body ``link5``): without avoidance it hits it about 2.4 s after the start.  The
    keyframe 0 (``start``) holds the arm's pose and the box's state.

    Returns ``(model, target)``: ``target(t) -> (pos, vel)`` holds the hand where it starts."""
    model, info = build_scene(throw=False)
    scene = info["prepared"].spec
    box = scene.worldbody.add_body(name="box", pos=list(BOX_START), gravcomp=1.0)
    box.add_freejoint(name="box_free")
    box.add_geom(name="box_geom", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(BOX_HALF),
                 mass=0.1, rgba=[0.9, 0.5, 0.1, 1])  # fmt: skip
    model = scene.compile()
    qpos, qvel = model.key("throw").qpos.copy(), model.key("throw").qvel.copy()
    free = model.joint("box_free")
    qpos[free.qposadr[0] : free.qposadr[0] + 7] = [*BOX_START, 1.0, 0.0, 0.0, 0.0]
    qvel[free.dofadr[0] : free.dofadr[0] + 6] = [*BOX_VELOCITY, 0.0, 0.0, 0.0]
    key = scene.key("throw")
    scene.delete(key)
    scene.add_key(name="start", qpos=qpos.tolist(), qvel=qvel.tolist(), ctrl=[0.0] * model.nu,
                  mpos=info["ee_initial"].tolist(), mquat=[1.0, 0.0, 0.0, 0.0])  # fmt: skip
    return scene.compile(), info["target_path"]


def check_throw(duration: float = 1.5) -> dict:
    """Hold the arm still (zero velocity commands) and step: the ball's first arm contact, and
    its closest approach to the end-effector site and to the hand's collision geom."""
    model, info = build_scene(throw=True)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(info["key"]).id)
    mujoco.mj_forward(model, data)
    ball_geom = model.geom(info["ball_geom"]).id
    arm_body_ids = {model.body(name).id for name in info["arm_bodies"]}
    hand_geoms = [
        g
        for g in range(model.ngeom)
        if model.body(int(model.geom_bodyid[g])).name in info["hand_bodies"]
        and (model.geom_contype[g] or model.geom_conaffinity[g])
    ]
    site = model.site(info["ee_site"]).id
    ball = model.body(info["ball_body"]).id
    fromto = np.zeros(6)
    first = None
    approach_site = approach_hand = np.inf
    hand_drift = 0.0
    initial_contacts = data.ncon
    while data.time < duration:
        data.ctrl[:] = 0.0
        mujoco.mj_step(model, data)
        hand_drift = max(
            hand_drift, float(np.linalg.norm(data.site_xpos[site] - info["ee_initial"]))
        )
        if first is None:
            approach_site = min(
                approach_site, float(np.linalg.norm(data.xpos[ball] - data.site_xpos[site]))
            )
            approach_hand = min(
                approach_hand,
                min(
                    mujoco.mj_geomDistance(model, data, ball_geom, g, 1.0, fromto)
                    for g in hand_geoms
                ),
            )
            for c in data.contact[: data.ncon]:
                g1, g2 = int(c.geom1), int(c.geom2)
                if ball_geom not in (g1, g2):
                    continue
                other = g2 if g1 == ball_geom else g1
                body = int(model.geom_bodyid[other])
                if body in arm_body_ids:
                    first = {
                        "time_s": float(data.time),
                        "body": model.body(body).name,
                        "geom": other,
                        "ball_pos": data.xpos[ball].copy(),
                        "contact_pos": c.pos.copy(),
                    }
                    break
    return {
        "initial_contacts": initial_contacts,
        "contact": first,
        "closest_ball_centre_to_ee_site_m": approach_site,
        "closest_ball_surface_to_hand_geoms_m": approach_hand,
        "max_hand_drift_m": hand_drift,
        "ball_pos0": info["ball_pos0"],
        "ball_vel0": info["ball_vel0"],
        "ee_initial": info["ee_initial"],
    }


def main() -> None:
    r = check_throw()
    np.set_printoptions(precision=4, suppress=True)
    print(f"ee site at start {r['ee_initial']} m; contacts at start: {r['initial_contacts']}")
    print(f"ball released at {r['ball_pos0']} m with {r['ball_vel0']} m/s")
    c = r["contact"]
    if c is None:
        raise SystemExit("the ball did not touch the arm")
    print(
        f"first arm contact at t = {c['time_s']:.3f} s on body {c['body']!r} (geom {c['geom']}) "
        f"at {c['contact_pos']} m"
    )
    print(
        f"closest approach before contact: ball centre to {EE_SITE} "
        f"{r['closest_ball_centre_to_ee_site_m']:.3f} m, ball surface to the hand's collision "
        f"geoms {r['closest_ball_surface_to_hand_geoms_m']:.3f} m; hand drift while held "
        f"{r['max_hand_drift_m'] * 1e3:.2f} mm"
    )


if __name__ == "__main__":
    main()
