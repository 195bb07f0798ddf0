"""The joint-velocity solver at the control rate: tracking, lag, infeasibility fallback."""

from __future__ import annotations

import numpy as np

from neuroavoid.pa10 import VELOCITY_LIMITS
from neuroavoid.velocity import JointVelocitySolver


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
