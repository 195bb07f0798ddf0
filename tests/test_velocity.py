"""The joint-velocity solver at the control rate: tracking, lag, infeasibility fallback."""

from __future__ import annotations

import numpy as np
import pytest

from neuroavoid.arm.pa10 import VELOCITY_LIMITS
from neuroavoid.reference.velocity import JointVelocitySolver


def test_feasible_ticks_track_the_qp_solution(pa10_data, pa10):
    """Repeated ticks on a fixed feasible problem settle on J v = rdot with status ok."""
    pa10.update(pa10_data)
    J = pa10.ee_jacobian(pa10_data)
    rdot = np.array([0.05, -0.02, 0.01])
    solver = JointVelocitySolver()
    results = [
        solver.step(J, rdot, np.zeros((0, 7)), [], -VELOCITY_LIMITS, VELOCITY_LIMITS, 1e-3)
        for _ in range(200)
    ]
    assert results[-1].status == "ok"
    np.testing.assert_allclose(J @ results[-1].v, rdot, atol=1e-6)


def test_infeasible_tick_is_flagged_and_fallback_is_safe(pa10_data, pa10):
    """An escape row forbidding the commanded motion: status infeasible, rows and box kept."""
    pa10.update(pa10_data)
    J = pa10.ee_jacobian(pa10_data)
    a = np.array([1.0, 0.0, 0.0])
    L, b = (a @ J)[None], np.array([0.0])
    solver = JointVelocitySolver()
    for _ in range(5):
        res = solver.step(J, 0.1 * a, L, b, -VELOCITY_LIMITS, VELOCITY_LIMITS, 1e-3, pairs=[7])
        assert res.status == "infeasible"
        assert L @ res.v <= b + 1e-9
        assert np.all(np.abs(res.v) <= VELOCITY_LIMITS)
        assert np.all(np.isfinite(res.v))
        assert np.all(np.abs(solver.net.sigma) < 1e3)  # no wind-up while infeasible


def test_joint_limits_fold_into_the_velocity_box(pa10_model):
    """h = min(qdot_max, k (a q_max - q)), l = max(qdot_min, k (a q_min - q)); beyond a * q_max
    the box makes the joint move back inside."""
    from reference_tick import AvoidanceController

    from neuroavoid.arm.pa10 import JOINT_LIMITS, pa10_arm
    from neuroavoid.control import kernels
    from neuroavoid.control.config import ControllerConfig

    ctrl = AvoidanceController(pa10_arm(pa10_model), [], ControllerConfig(joint_limit_gain=2.0))
    q = np.zeros(7)
    q[1] = 0.99 * JOINT_LIMITS[1] - 0.1  # 0.1 rad inside the margin
    q[3] = 0.995 * JOINT_LIMITS[3]  # beyond a * q_max
    lo, hi = ctrl.velocity_box(q)
    compiled = kernels.velocity_box(
        q, ctrl.velocity_limits, ctrl.q_range, ctrl.q_limited, True, 2.0, 0.99
    )
    np.testing.assert_array_equal(compiled[0], lo)
    np.testing.assert_array_equal(compiled[1], hi)
    assert hi[1] == pytest.approx(2.0 * 0.1) and lo[1] == -VELOCITY_LIMITS[1]
    assert hi[3] == pytest.approx(2.0 * (0.99 - 0.995) * JOINT_LIMITS[3]) and hi[3] < 0
    assert lo[3] == -VELOCITY_LIMITS[3]
    np.testing.assert_allclose(hi, np.minimum(VELOCITY_LIMITS, 2.0 * (0.99 * JOINT_LIMITS - q)))
    np.testing.assert_allclose(lo, np.maximum(-VELOCITY_LIMITS, 2.0 * (-0.99 * JOINT_LIMITS - q)))
    off = AvoidanceController(pa10_arm(pa10_model), [], ControllerConfig(joint_limits=False))
    np.testing.assert_allclose(off.velocity_box(q)[1], VELOCITY_LIMITS)
