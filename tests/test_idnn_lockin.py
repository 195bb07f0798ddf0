"""The per-tick IDNN on feasible problems held over many ticks.

1000 random feasible instances of (8) (a known feasible velocity in the inner half of the box,
normalised escape rows 0-5 cm/s from active there, well-conditioned task Jacobians) are each
held for 50 control ticks from a cold start, as a controller sees a slowly changing problem:
each is accepted (``ok`` or ``lagging``) from tick 25 on and ends within 1e-6 rad/s of
quadprog's exact solution.

Not covered here, and still open: degenerate instances (up to 12 rows all active at a feasible
point at 99 % of the box) where the slow path's re-check does not converge: 35 of 500 such
instances still report "infeasible" after tick 25 (24 of them also when sigma is kept after a
failed re-check instead of restarting from zero; keeping it frees 13 but lets the dual wind up
during real infeasible stretches: measured in docs/reproduction.md).
"""

from __future__ import annotations

import numpy as np
import quadprog

from neuroavoid.core import kernels


def _instance(rng):
    n, m = 7, 3
    p = int(rng.integers(1, 7))
    while True:
        J = rng.normal(size=(m, n)) * 0.5
        if np.linalg.cond(J) < 30:
            break
    lim = np.array([1.0, 1.0, 2.0, 2.0, 6.28, 6.28, 6.28])
    lo, hi = -lim, lim
    v0 = rng.uniform(0.5 * lo, 0.5 * hi)
    L = rng.normal(size=(p, n))
    L *= rng.uniform(0.2, 0.8, (p, 1)) / np.linalg.norm(L, axis=1, keepdims=True)
    b = L @ v0 + rng.uniform(0.0, 0.05, p)
    return L, b, J, J @ v0, lo, hi


def _exact(L, b, J, rdot, lo, hi):
    n = J.shape[1]
    C = np.vstack([J, -L, np.eye(n), -np.eye(n)]).T
    return quadprog.solve_qp(np.eye(n), np.zeros(n), C, np.concatenate([rdot, -b, lo, -hi]),
                             meq=len(rdot))[0]  # fmt: skip


def _held(L, b, J, rdot, lo, hi, ticks=50):
    rho, sigma = np.zeros(len(b)), np.zeros(3)
    out = []
    for _ in range(ticks):
        status, v, _ = kernels.qp_tick(L, b, J, rdot, lo, hi, rho, sigma, 1e-3, 1e-4, 1e-4)
        out.append(status)
    return out, v


def test_no_lock_in_on_held_feasible_problems():
    rng = np.random.default_rng(2026)
    late, far = [], []
    for case in range(1000):
        L, b, J, rdot, lo, hi = _instance(rng)
        statuses, v = _held(L, b, J, rdot, lo, hi)
        accepted = [s in ("ok", "lagging") for s in statuses]
        if not all(accepted[25:]):
            late.append(case)
        if np.abs(v - _exact(L, b, J, rdot, lo, hi)).max() >= 1e-6:
            far.append(case)
    assert late == [], f"{len(late)} instances not accepted from tick 25 on: {late[:10]}"
    assert far == [], f"{len(far)} instances end >= 1e-6 rad/s from the exact QP: {far[:10]}"
