"""The per-tick IDNN on problems held over many ticks: no lock-in, exact answers, certificates.

1200 random feasible instances of (8) are each held for 50 control ticks from a cold start, as
a controller sees a slowly changing problem:

- 400 plain ones (a known feasible velocity in the inner half of the box, normalised escape
  rows 0-5 cm/s from active there, well-conditioned task Jacobians);
- 400 degenerate ones (up to 12 rows all active at a feasible point at 99 % of the box, with
  duplicated and nearly parallel rows): before the exact check, 35 of 500 such instances
  locked into "infeasible" for good;
- 400 with an ill-conditioned task Jacobian (smallest singular value 1e-3 .. 1e-6).

Each must be accepted (``ok`` or ``lagging``) on every tick from tick 25 on and end within
1e-6 rad/s of quadprog's exact solution.  500 infeasible instances must be declared infeasible
(with a command inside the box), with a Farkas certificate that numpy verifies from its
definition (for an escape row nearly in the span of J's rows the solver may decline to
certify), and the fallback must keep every escape row where the rows and the box have a
common point (scipy's HiGHS decides).
"""

from __future__ import annotations

import numpy as np
import pytest
import quadprog
from scipy.optimize import linprog

from neuroavoid.control import kernels

N, M = 7, 3
LIM = np.array([1.0, 1.0, 2.0, 2.0, 6.28, 6.28, 6.28])


def _jacobian(rng, smallest=None):
    while True:
        J = rng.normal(size=(M, N)) * 0.5
        if np.linalg.cond(J) < 30:
            break
    if smallest is not None:
        U, s, Vt = np.linalg.svd(J, full_matrices=False)
        s[-1] = smallest
        J = U @ np.diag(s) @ Vt
    return J


def _rows(rng, p):
    L = rng.normal(size=(p, N))
    return L * rng.uniform(0.2, 0.8, (p, 1)) / np.linalg.norm(L, axis=1, keepdims=True)


def _instance(rng, kind):
    lo, hi = -LIM, LIM
    if kind == "plain":
        J, p = _jacobian(rng), int(rng.integers(1, 7))
        v0 = rng.uniform(0.5 * lo, 0.5 * hi)
        L = _rows(rng, p)
        b = L @ v0 + rng.uniform(0.0, 0.05, p)
    elif kind == "degenerate":
        J, p = _jacobian(rng), int(rng.integers(4, 13))
        v0 = rng.uniform(lo, hi)
        pinned = rng.uniform(size=N) < 0.5  # on the 99 % face of the box
        v0[pinned] = 0.99 * np.where(rng.uniform(size=N) < 0.5, lo, hi)[pinned]
        L = _rows(rng, p)
        L[1] = L[0]  # a duplicated row
        L[2] = L[0] + 1e-6 * rng.normal(size=N)  # a nearly parallel one
        b = L @ v0  # every row active at v0
    else:
        J = _jacobian(rng, smallest=10.0 ** rng.uniform(-6, -3))
        p = int(rng.integers(1, 7))
        v0 = rng.uniform(0.5 * lo, 0.5 * hi)
        L = _rows(rng, p)
        b = L @ v0 + rng.uniform(0.0, 0.05, p)
    return L, b, J, J @ v0, lo, hi


def _exact(L, b, J, rdot, lo, hi):
    """quadprog's solution.  It refuses some degenerate instances (duplicated rows all active
    at the solution) as "inconsistent"; for those, the same problem without exact duplicates,
    and if need be with the rows relaxed by 1e-12 (which moves v* by far less than 1e-6)."""
    for relax in (0.0, 1e-12):
        keep = np.unique(np.c_[L, b], axis=0, return_index=True)[1] if relax else np.arange(len(b))
        C = np.vstack([J, -L[keep], np.eye(N), -np.eye(N)]).T
        rhs = np.concatenate([rdot, -b[keep] - relax, lo, -hi])
        try:
            return quadprog.solve_qp(np.eye(N), np.zeros(N), C, rhs, meq=len(rdot))[0]
        except ValueError:
            continue
    raise AssertionError("quadprog could not solve a feasible instance")


def _held(L, b, J, rdot, lo, hi, ticks=50):
    rho, sigma = np.zeros(len(b)), np.zeros(M)
    out = []
    for _ in range(ticks):
        tick = kernels.qp_tick(L, b, J, rdot, lo, hi, rho, sigma, 1e-3, 1e-4, 1e-4)
        out.append(tick)
    return out


@pytest.mark.slow
def test_no_lock_in_on_held_feasible_problems():
    rng = np.random.default_rng(2026)
    late, far, lagging = [], [], 0
    for case in range(1200):
        kind = ("plain", "degenerate", "ill-conditioned")[case % 3]
        L, b, J, rdot, lo, hi = _instance(rng, kind)
        ticks = _held(L, b, J, rdot, lo, hi)
        if not all(t.status in ("ok", "lagging") for t in ticks[25:]):
            late.append((case, kind, [t.status for t in ticks[-3:]]))
        lagging += sum(t.status == "lagging" for t in ticks)
        if np.abs(ticks[-1].v - _exact(L, b, J, rdot, lo, hi)).max() >= 1e-6:
            far.append((case, kind))
        # Every ok tick is within the tolerance of the exact command; lagging ones send it.
        for t in ticks:
            assert t.status == "lagging" or t.error <= 1e-4
    assert late == [], f"{len(late)} instances not accepted from tick 25 on: {late[:5]}"
    assert far == [], f"{len(far)} instances end >= 1e-6 rad/s from the exact QP: {far[:10]}"
    assert lagging > 0  # the check was exercised, not only ok ticks


def _infeasible(rng, kind):
    J = _jacobian(rng)
    lo, hi = -LIM, LIM
    if kind == "beyond the box":
        L = _rows(rng, int(rng.integers(0, 5)))
        b = np.abs(rng.normal(size=len(L))) * 0.05
        rdot = J @ rng.uniform(lo, hi) * 40
    elif kind == "rows against the task":
        v0 = rng.uniform(0.3 * lo, 0.3 * hi)
        rdot = J @ v0
        w = np.linalg.lstsq(J, rdot, rcond=None)[0]  # rows that cut off the whole task plane
        L = np.vstack([_rows(rng, 2), -(w / np.linalg.norm(w))[None] * 0.5])
        b = np.concatenate([L[:2] @ v0 + 0.05, [-0.5 * np.linalg.norm(w) - 0.1]])
    elif kind == "row in the task's span":  # the hand's row: nearly a combination of J's rows
        v0 = rng.uniform(0.3 * lo, 0.3 * hi)
        rdot = J @ v0
        w = rng.normal(size=M)
        row = w @ J + 1e-11 * rng.normal(size=N)
        scale = 0.5 / np.linalg.norm(row)
        L = np.vstack([_rows(rng, 1), row * scale])
        b = np.array([L[0] @ v0 + 0.05, (w @ rdot) * scale - 1e-6])  # asks w.rdot < itself
    elif kind == "vanishing row":  # a link point the joints can hardly move, asked to escape
        v0 = rng.uniform(0.3 * lo, 0.3 * hi)
        rdot = J @ v0
        L = np.vstack([_rows(rng, 1), _rows(rng, 1) * 10.0 ** rng.uniform(-200, -100)])
        b = np.array([L[0] @ v0 + 0.05, -0.01])
    else:  # two escape rows that contradict each other (unsafe: no safe velocity either)
        row = _rows(rng, 1)[0]
        L = np.vstack([row, -row, _rows(rng, 1)])
        b = np.array([-0.2, -0.2, 0.05])
        rdot = J @ rng.uniform(0.3 * lo, 0.3 * hi)
    return L, b, J, rdot, lo, hi


@pytest.mark.slow
def test_infeasible_ticks_carry_a_verified_farkas_certificate():
    rng = np.random.default_rng(7)
    kinds = ("beyond the box", "rows against the task", "row in the task's span",
             "vanishing row", "contradicting rows")  # fmt: skip
    for case in range(500):
        kind = kinds[case % 5]
        L, b, J, rdot, lo, hi = _infeasible(rng, kind)
        p = len(b)
        # Independent: HiGHS finds no point of J v = rdot, L v <= b, lo <= v <= hi.
        lp = linprog(np.zeros(N), A_ub=L if p else None, b_ub=b if p else None, A_eq=J,
                     b_eq=rdot, bounds=list(zip(lo, hi, strict=True)))  # fmt: skip
        assert lp.status == 2, (case, kind, lp.message)
        tick = kernels.qp_tick(L, b, J, rdot, lo, hi, np.zeros(p), np.zeros(M), 1e-3, 1e-4,
                               1e-4)  # fmt: skip
        assert tick.status in ("infeasible", "unsafe"), (case, kind, tick.status)
        # Whatever the certificate, the command stays in the box (a solver breakdown on a
        # nearly dependent row once sent 1e8 rad/s here).
        assert np.all(np.isfinite(tick.v))
        assert np.all((lo - 1e-12 <= tick.v) & (tick.v <= hi + 1e-12))
        if kind in ("row in the task's span", "vanishing row") and not tick.margin > 0:
            continue  # not certified (the solver's check refused its own answer): fallback
        y = tick.farkas
        yJ, yL, yh, yl = y[:M], y[M : M + p], y[M + p : M + p + N], y[M + p + N :]
        assert tick.margin > 0 and np.isclose(np.abs(y).sum(), 1.0)
        assert np.all(yL >= 0) and np.all(yh >= 0) and np.all(yl >= 0)
        combo = J.T @ yJ + L.T @ yL + yh - yl
        assert np.abs(combo).max() < 1e-9, (case, kind, combo)
        value = rdot @ yJ + b @ yL + hi @ yh - lo @ yl
        assert value < 0 and np.isclose(value, -tick.margin, rtol=1e-9, atol=1e-15)
        # The fallback keeps every escape row and the box whenever they have a common point.
        safe = linprog(np.zeros(N), A_ub=L if p else None, b_ub=b if p else None,
                       bounds=list(zip(lo, hi, strict=True)))  # fmt: skip
        inside = np.all(tick.v >= lo - 1e-12) and np.all(tick.v <= hi + 1e-12)
        assert inside
        if safe.status == 0:
            assert tick.status == "infeasible"
            assert p == 0 or np.max(L @ tick.v - b) <= 1e-9
        else:
            assert tick.status == "unsafe"


def test_a_tick_takes_at_most_the_capped_euler_steps_and_stays_exact():
    """The stable Euler step shrinks with ||[L; J]||_F^2: one row of norm 1000 asks for 10^7
    steps per 1 ms period (3.3 s of C).  The core caps them at MAX_IDNN_STEPS (the numpy
    reference too); the command is still the exact solution (the check sends v*)."""
    from neuroavoid.control.core import CONSTANTS
    from neuroavoid.reference.idnn import MAX_STEPS

    assert MAX_STEPS == CONSTANTS["MAX_IDNN_STEPS"] == 2000
    rng = np.random.default_rng(5)
    n = 7
    J = rng.normal(size=(3, n)) / np.sqrt(n)
    rdot = rng.normal(size=3) * 0.05
    lo, hi = -np.ones(n), np.ones(n)
    row = rng.normal(size=(1, n))
    row /= np.linalg.norm(row)
    for scale, capped in ((1.0, False), (1000.0, True)):
        L, b = scale * row, scale * np.array([-0.01])
        tick = kernels.qp_tick(L, b, J, rdot, lo, hi, np.zeros(1), np.zeros(3), 1e-3, 1e-4, 1e-4)
        norm2 = float(np.sum(L**2) + np.sum(J**2))
        wanted = int(np.ceil(1e-3 / (1e-4 / max(1.0, norm2)) - 1e-9))
        assert tick.steps == (MAX_STEPS if capped else wanted) and (wanted > MAX_STEPS) == capped
        assert tick.status in ("ok", "lagging")
        exact = _exact(L, b, J, rdot, lo, hi)
        np.testing.assert_allclose(tick.v, exact, atol=1e-4)


def _exact_projection(L, b, lo, hi, v_ref):
    """quadprog: the velocity closest to v_ref under the rows and the box."""
    C = np.vstack([-L, np.eye(N), -np.eye(N)]).T
    return quadprog.solve_qp(np.eye(N), v_ref, C, np.concatenate([-b, lo, -hi]))[0]


def _least_squares_under_rows(L, b, J, rdot, lo, hi, mu):
    """quadprog: min 1/2 |J v - rdot|^2 + mu/2 |v|^2 s.t. L v <= b, lo <= v <= hi."""
    G = J.T @ J + mu * np.eye(N)
    C = np.vstack([-L, np.eye(N), -np.eye(N)]).T
    return quadprog.solve_qp(G, J.T @ rdot, C, np.concatenate([-b, lo, -hi]))[0]


def test_infeasible_ticks_follow_the_task_as_closely_as_the_rows_allow():
    """When (8) has no solution, the command keeps the rows and the box and is the least-squares
    task velocity under them (plus 1e-6 |v|^2): quadprog's answer of that problem, with a KKT
    residual reported; the numpy reference gives the same.  Instances: a task that needs nearly
    the whole box, three rows that keep v near 0 along their normals; the first 30 of them that
    are infeasible (a feasible draw is not a case of this test)."""
    from neuroavoid.reference.velocity import FALLBACK_MU, task_fallback

    rng = np.random.default_rng(100)
    checked = 0
    for _ in range(200):
        J = rng.normal(size=(M, N)) / np.sqrt(N)
        lo, hi = -0.3 * LIM, 0.3 * LIM
        rdot = J @ rng.uniform(0.8 * hi, hi)
        L = _rows(rng, 3)
        b = L @ rng.uniform(0.2 * lo, 0.2 * hi)
        tick = kernels.qp_tick(L, b, J, rdot, lo, hi, np.zeros(3), np.zeros(M), 1e-3, 1e-4, 1e-4)
        if tick.status != "infeasible":
            continue
        want = _least_squares_under_rows(L, b, J, rdot, lo, hi, FALLBACK_MU)
        np.testing.assert_allclose(tick.v, want, atol=1e-7)
        assert tick.fallback_kkt <= 1e-9
        np.testing.assert_allclose(task_fallback(J, rdot, L, b, lo, hi), tick.v, atol=1e-10)
        assert np.all(L @ tick.v <= b + 1e-9)
        # No farther from the task than the earlier fallback (closest to the clipped J^+ rdot).
        old = _exact_projection(L, b, lo, hi, np.clip(np.linalg.pinv(J) @ rdot, lo, hi))
        assert np.linalg.norm(J @ tick.v - rdot) <= np.linalg.norm(J @ old - rdot) + 1e-9
        checked += 1
        if checked == 30:
            break
    assert checked == 30, checked


def test_unsafe_ticks_relax_only_the_rows_no_velocity_meets():
    """A row no velocity of the box meets even alone (a link point no joint moves along its
    normal, L_i = 0, while the obstacle closes in: b_i < 0) makes every tick unsafe.  Only that
    row is relaxed, to the least violation the box allows it; the other rows hold exactly and
    the task follows as closely as they allow: quadprog's least-squares task under the other
    rows (a uniform relaxation of every row by the deficit, the earlier rule, let them go by as
    much).  A lever too small for the box (1e-3) is relaxed to its best the same way: the
    compiled tick and the numpy reference agree."""
    from neuroavoid.reference.velocity import FALLBACK_MU, JointVelocitySolver

    rng = np.random.default_rng(300)
    for case in range(40):
        J = rng.normal(size=(M, N)) / np.sqrt(N)
        lo, hi = -0.3 * LIM, 0.3 * LIM
        rdot = J @ rng.uniform(0.3 * lo, 0.3 * hi)
        L = np.vstack([_rows(rng, 2), np.zeros((1, N))])
        tiny = case % 2 == 1
        if tiny:
            L[2] = _rows(rng, 1)[0] * 1e-3
        deficit = rng.uniform(0.01, 0.1)
        v0 = rng.uniform(0.2 * lo, 0.2 * hi)
        b = np.concatenate([L[:2] @ v0 + rng.uniform(0.0, 0.01, 2), [-deficit]])
        best = float(np.where(L[2] > 0, L[2] * lo, L[2] * hi).sum())
        assert best > b[2]  # the row alone has no velocity in the box
        tick = kernels.qp_tick(L, b, J, rdot, lo, hi, np.zeros(3), np.zeros(M), 1e-3, 1e-4, 1e-4)
        assert tick.status == "unsafe", (case, tick.status)
        ref = JointVelocitySolver(predict=False).step(J, rdot, L, b, lo, hi, 1e-3)
        assert ref.status == "unsafe"
        np.testing.assert_allclose(ref.v, tick.v, atol=1e-10)
        if tiny:
            continue
        want = _least_squares_under_rows(L[:2], b[:2], J, rdot, lo, hi, FALLBACK_MU)
        np.testing.assert_allclose(tick.v, want, atol=1e-7)
        assert np.all(L[:2] @ tick.v <= b[:2] + 1e-9), case  # the rows that can be met are
        assert tick.fallback_kkt <= 1e-9
