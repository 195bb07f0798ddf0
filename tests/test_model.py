"""The PA10-7C MJCF model against an independent standard-DH forward kinematics."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from neuroavoid.arm.pa10 import JOINT_LIMITS, MODEL_DIR, THETA0, VELOCITY_LIMITS, dh_frames

SCENES = sorted(MODEL_DIR.glob("*/scene*.xml"))
# Joint centres: DH frame index of each site.
SITE_FRAMES = {"shoulder": 1, "elbow": 3, "wrist": 5, "ee": 7}


def test_fk_matches_dh_at_random_configurations(pa10_model, pa10):
    """Shoulder, elbow, wrist and end-effector sites equal the DH frame origins within 1e-9 m."""
    rng = np.random.default_rng(0)
    data = mujoco.MjData(pa10_model)
    for _ in range(200):
        q = rng.uniform(-JOINT_LIMITS, JOINT_LIMITS)
        data.qpos[:] = q
        pa10.update(data)
        frames = dh_frames(q)
        for site, frame in SITE_FRAMES.items():
            np.testing.assert_allclose(data.site(site).xpos, frames[frame][:3, 3], atol=1e-9)
        # The end-effector orientation matches frame 7 too.
        np.testing.assert_allclose(data.site("ee").xmat.reshape(3, 3), frames[7][:3, :3], atol=1e-9)


def test_home_pose_elbow_position(pa10_data):
    """At theta(0) the elbow is (-0.318, 0, 0.318) m from the shoulder; the hand is vertical."""
    np.testing.assert_allclose(pa10_data.qpos, THETA0)
    rel = pa10_data.site("elbow").xpos - pa10_data.site("shoulder").xpos
    np.testing.assert_allclose(rel, [-0.45 / np.sqrt(2), 0.0, 0.45 / np.sqrt(2)], atol=1e-12)
    np.testing.assert_allclose(rel, [-0.318, 0.0, 0.318], atol=5e-4)
    hand = pa10_data.site("ee").xpos - pa10_data.site("wrist").xpos
    np.testing.assert_allclose(hand, [0.0, 0.0, 0.07], atol=1e-12)


def test_model_limits_match_data(pa10_model):
    """Joint ranges and actuator ctrlranges are the PA10-7C data of DESIGN section 5."""
    np.testing.assert_allclose(pa10_model.jnt_range[:, 1], JOINT_LIMITS, atol=1e-12)
    np.testing.assert_allclose(pa10_model.jnt_range[:, 0], -JOINT_LIMITS, atol=1e-12)
    np.testing.assert_allclose(pa10_model.actuator_ctrlrange[:, 1], VELOCITY_LIMITS, atol=1e-12)
    assert all(
        pa10_model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT for i in range(pa10_model.nu)
    )


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_scene_steps_without_warnings(scene):
    """Every bundled scene steps 2 s under a varying command with no MuJoCo warning."""
    model = mujoco.MjModel.from_xml_path(str(scene))
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    lo, hi = model.actuator_ctrlrange.T
    while data.time < 2.0:
        data.ctrl[:] = 0.2 * hi * np.sin(2 * np.pi * data.time)
        data.ctrl[:] = np.clip(data.ctrl, lo, hi)
        mujoco.mj_step(model, data)
    counts = np.asarray(data.warning.number)
    assert counts.sum() == 0, counts
    assert np.all(np.isfinite(data.qpos))


def test_velocity_actuators_track_command(pa10_model, pa10_data):
    """A constant joint-velocity command is tracked within 2 % once settled (0.2 s)."""
    command = 0.3 * VELOCITY_LIMITS * np.array([1, -1, 1, -1, 1, -1, 1])
    pa10_data.ctrl[:] = command
    worst = 0.0
    while pa10_data.time < 1.0:
        mujoco.mj_step(pa10_model, pa10_data)
        if pa10_data.time > 0.2:
            rel = np.abs(pa10_data.qvel - command) / np.abs(command)
            worst = max(worst, float(rel.max()))
    assert worst < 0.02, worst
