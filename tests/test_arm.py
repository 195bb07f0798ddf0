"""The arm adapter: Jacobians against finite differences, names looked up once."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from neuroavoid import ArmAdapter, GeometryError, LinkSpec, UnknownNameError
from neuroavoid.arm.pa10 import JOINT_LIMITS, JOINTS


def _fd(fun, q, h=1e-6):
    cols = []
    for i in range(len(q)):
        dq = np.zeros_like(q)
        dq[i] = h
        cols.append((fun(q + dq) - fun(q - dq)) / (2 * h))
    return np.stack(cols, axis=1)


def test_ee_jacobian_matches_finite_differences(pa10_model, pa10):
    """J_e agrees with central finite differences of the end-effector position (1e-6)."""
    data = mujoco.MjData(pa10_model)
    rng = np.random.default_rng(1)

    def ee(q):
        data.qpos[:] = q
        pa10.update(data)
        return pa10.ee_position(data)

    for _ in range(20):
        q = rng.uniform(-JOINT_LIMITS, JOINT_LIMITS)
        numeric = _fd(ee, q)
        data.qpos[:] = q
        pa10.update(data)
        np.testing.assert_allclose(pa10.ee_jacobian(data), numeric, atol=1e-6)


def test_point_jacobian_matches_finite_differences(pa10_model, pa10):
    """J_c of a point fixed on each link agrees with finite differences of that point (1e-6)."""
    data = mujoco.MjData(pa10_model)
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = rng.uniform(-JOINT_LIMITS, JOINT_LIMITS)
        data.qpos[:] = q
        pa10.update(data)
        for link in range(len(pa10.links)):
            t = rng.uniform()
            a, b = pa10.segments(data)[link]
            point = a + t * (b - a)
            jac = pa10.point_jacobian(data, link, point)

            def on_link(qq, link=link, t=t):
                data.qpos[:] = qq
                pa10.update(data)
                a2, b2 = pa10.segments(data)[link]
                return a2 + t * (b2 - a2)

            np.testing.assert_allclose(jac, _fd(on_link, q), atol=1e-6)
            data.qpos[:] = q
            pa10.update(data)


def test_point_jacobians_batch_equals_single(pa10_data, pa10):
    """The batched point Jacobians equal one-at-a-time calls."""
    pa10.update(pa10_data)
    seg = pa10.segments(pa10_data)
    points = seg.mean(axis=1)
    batch = pa10.point_jacobians(pa10_data, [0, 1, 2], points)
    for k in range(3):
        np.testing.assert_array_equal(batch[k], pa10.point_jacobian(pa10_data, k, points[k]))


def test_segments_and_radii(pa10_data, pa10):
    """The three links run shoulder-elbow-wrist-ee with the capsule radii of the model."""
    seg = pa10.segments(pa10_data)
    assert seg.shape == (3, 2, 3)
    np.testing.assert_allclose(seg[0, 1], seg[1, 0])
    np.testing.assert_allclose(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1), [0.45, 0.48, 0.07])
    np.testing.assert_allclose(pa10.radii, [0.04, 0.035, 0.03])


@pytest.mark.parametrize(
    ("kwargs", "kind", "bad"),
    [
        ({"joints": ["j1", "elbow_joint"]}, "joint", "elbow_joint"),
        ({"ee_site": "tool"}, "site", "tool"),
        ({"links": [LinkSpec("l", "shoulder", "nowhere")]}, "site or body", "nowhere"),
        ({"links": [LinkSpec("l", "shoulder", "elbow", body="link99")]}, "body", "link99"),
    ],
)
def test_unknown_names_are_listed(pa10_model, kwargs, kind, bad):
    """An unknown joint, site or body name raises an error naming it and the valid names."""
    args = {"joints": JOINTS, "ee_site": "ee", "links": [LinkSpec("l", "shoulder", "elbow")]}
    args.update(kwargs)
    with pytest.raises(UnknownNameError) as info:
        ArmAdapter(pa10_model, **args)
    message = str(info.value)
    assert repr(bad) in message and kind in message
    assert "Available" in message and len(info.value.valid) > 0


def test_zero_length_link_is_rejected(pa10_model):
    """A link whose two ends coincide is a GeometryError naming the link."""
    with pytest.raises(GeometryError, match="'dot'"):
        ArmAdapter(pa10_model, JOINTS, "ee", [LinkSpec("dot", "elbow", "link5")])
