"""The per-tick IDNN does not lock a feasible problem held over many ticks into "infeasible".

Random feasible instances of (8) (a known feasible velocity inside the box, normalised escape
rows, well-conditioned task Jacobians) are each held for 50 control ticks from a cold start, as
a controller sees a slowly changing problem.

- 1000 instances with some slack (rows 0-5 cm/s from active at the feasible point, which lies
  in the inner half of the box): each is accepted (``ok`` or ``lagging``) from tick 25 on and
  ends within 1e-6 rad/s of quadprog's exact solution.
- Degenerate instances (up to 12 rows all active at a feasible point at 99 % of the box): a
  re-check that reset the equality multipliers to zero after a failed convergence kept 13 of 500
  of them "infeasible" on all 50 ticks; with the state kept they are accepted within 25 ticks.
  (24 other instances of those 500 are still not accepted by tick 25, with or without the reset:
  the re-check's 40 implicit iterations do not converge on them; this is still open.)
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


def _degenerate(rng):
    n, m = 7, 3
    p = int(rng.integers(1, 13))
    J = rng.normal(size=(m, n)) * 0.2
    lim = np.array([1.0, 1.0, 2.0, 2.0, 6.28, 6.28, 6.28])
    v0 = rng.uniform(-0.99 * lim, 0.99 * lim)
    L = rng.normal(size=(p, n))
    L *= rng.uniform(0.2, 1.0, (p, 1)) / np.linalg.norm(L, axis=1, keepdims=True)
    rng.uniform(0.0, 0.0, p), rng.uniform(size=p)  # (draws of the stream the cases come from)
    return L, L @ v0, J, J @ v0, -lim, lim


def _held(L, b, J, rdot, lo, hi, ticks=50):
    rho, sigma = np.zeros(len(b)), np.zeros(3)
    out = []
    for _ in range(ticks):
        status, v, _ = kernels.qp_tick(L, b, J, rdot, lo, hi, rho, sigma, 1e-3, 1e-4, 1e-4)
        out.append(status)
    return out, v


# Instances (of _degenerate's stream, seed 1, well-conditioned J) that a reset of sigma on a
# failed re-check kept "infeasible" on every tick.
LOCKED_BY_A_RESET = (11, 12, 34, 157, 198, 221, 240, 253, 262, 276, 493, 496, 497)


def test_degenerate_problems_are_not_locked_in():
    rng = np.random.default_rng(1)
    cases = []
    while len(cases) < 500:
        L, b, J, rdot, lo, hi = _degenerate(rng)
        if np.linalg.cond(J) < 30:
            cases.append((L, b, J, rdot, lo, hi))
    for case in LOCKED_BY_A_RESET:
        statuses, _ = _held(*cases[case])
        assert all(s in ("ok", "lagging") for s in statuses[25:]), (case, statuses)


def test_no_lock_in_on_held_feasible_problems():
    rng = np.random.default_rng(2026)
    late, far = [], []
    for case in range(1000):
        L, b, J, rdot, lo, hi = _instance(rng)
        rho, sigma = np.zeros(len(b)), np.zeros(3)
        statuses = []
        for _ in range(50):
            status, v, _ = kernels.qp_tick(L, b, J, rdot, lo, hi, rho, sigma, 1e-3, 1e-4, 1e-4)
            statuses.append(status)
        accepted = [s in ("ok", "lagging") for s in statuses]
        if not all(accepted[25:]):
            late.append(case)
        if np.abs(v - _exact(L, b, J, rdot, lo, hi)).max() >= 1e-6:
            far.append(case)
    assert late == [], f"{len(late)} instances not accepted from tick 25 on: {late[:10]}"
    assert far == [], f"{len(far)} instances end >= 1e-6 rad/s from the exact QP: {far[:10]}"
