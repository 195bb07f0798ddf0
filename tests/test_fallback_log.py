"""Every fallback tick of a logged run, solved again outside the package: the command the
controller sent when (8) had no solution is quadprog's solution of the documented fallback on
the logged problem (``--log full``: L, b, J, the task velocity and the box of that tick), within
1e-6 rad/s.  The fallback, by priority: every escape row and the box kept, the task as close
as they allow, then the smallest joint speed (``min |J v - r|^2 + mu |v|^2``, mu = 1e-6);
on an unsafe tick the rows that no velocity of the box meets alone are first moved to the
least violation the box allows them."""

from __future__ import annotations

import numpy as np
import quadprog
from scipy.optimize import linprog

from neuroavoid.campaign.cases import random_case
from neuroavoid.reference.velocity import FALLBACK_MU, RELAX_MARGIN
from neuroavoid.sim.runner import run


def _fallback(L, b, J, rdot, lo, hi, mu=FALLBACK_MU):
    """quadprog: min 1/2 |J v - rdot|^2 + mu/2 |v|^2 s.t. L v <= b, lo <= v <= hi."""
    n = J.shape[1]
    G = J.T @ J + mu * np.eye(n)
    C = np.vstack([-L, np.eye(n), -np.eye(n)]).T
    return quadprog.solve_qp(G, J.T @ rdot, C, np.concatenate([-b, lo, -hi]))[0]


def test_each_logged_fallback_tick_is_the_documented_solution():
    log = run(random_case(2), log="full").log  # an obstacle driven at the PA10's upper arm
    status = log["status"]
    checked = {"infeasible": 0, "unsafe": 0}
    for k in np.flatnonzero(status >= 2):
        rows = int(log["active_rows"][k])
        L, b = log["L"][k, :rows], log["b"][k, :rows]
        J, rdot, lo, hi = log["J"][k], log["rdot_cmd"][k], log["lo"][k], log["hi"][k]
        if status[k] == 3:  # unsafe: the rows no velocity meets alone, at their best
            best = np.where(L > 0, L * lo, L * hi).sum(axis=1)
            moved = best > b
            b = np.where(moved, best + RELAX_MARGIN, b)
            meet = linprog(np.zeros(len(lo)), A_ub=L, b_ub=b + 1e-12,
                           bounds=list(zip(lo, hi, strict=True)))  # fmt: skip
            if meet.status != 0:
                continue  # the rows still do not meet: the uniform relaxation (not this test)
            keep = np.linalg.norm(L, axis=1) > 0  # 0 v <= b' holds everywhere
            L, b = L[keep], b[keep]
        want = _fallback(L, b, J, rdot, lo, hi)
        sent = log["qdot_cmd"][k]
        assert np.abs(sent - want).max() <= 1e-6, (k, status[k], sent, want)
        assert np.all(L @ sent <= b + 1e-9), k  # every row the box allows is kept
        checked["infeasible" if status[k] == 2 else "unsafe"] += 1
    assert checked["infeasible"] > 10 and checked["unsafe"] > 0, checked
