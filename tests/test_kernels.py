"""Each concept of the compiled tick against its numpy reference, on random inputs.

``neuroavoid.control.kernels`` calls the same C functions that ``na_tick`` calls; the
references
are ``neuroavoid.reference.gpnn``, ``idnn``, ``constraints``, ``smoothing``, ``velocity`` and
``tests/reference_tick.py``.  Agreement to 1e-12 (relative) unless a case says otherwise.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from reference_tick import _min_norm, _rotation_vector

from neuroavoid.control import kernels
from neuroavoid.control.core import CONSTANTS
from neuroavoid.control.smoothing import smoothing
from neuroavoid.reference import constraints, gpnn, idnn, qp
from neuroavoid.reference.velocity import JointVelocitySolver

RTOL, ATOL = 1e-12, 1e-13
READ = {"self": CONSTANTS["READ_SELF"], "measured": CONSTANTS["READ_MEASURED"],
        "nominal": CONSTANTS["READ_NOMINAL"]}  # fmt: skip


def _random_gpnn(rng, P, q):
    A = rng.normal(size=(P, q, 3))
    A /= np.linalg.norm(A, axis=2, keepdims=True)
    u = rng.normal(size=(P, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return A, rng.normal(size=(P, q)), u, rng.uniform(0.05, 0.5, P)


def test_gpnn_steps_residual_and_bound_match_numpy():
    rng = np.random.default_rng(0)
    P, q = 5, 6
    A, e, u, length = _random_gpnn(rng, P, q)
    w, nu = rng.normal(size=(P, 4)), rng.normal(size=(P, q))
    c = np.full(P, 0.01)
    w1, n1, w2, n2 = w.copy(), nu.copy(), w.copy(), nu.copy()
    res, bound = kernels.gpnn_steps(w1, n1, A, e, u, length, c, q, 30)
    gpnn._euler(w2, n2, A, e, u, length, c, 30)
    np.testing.assert_allclose(w1, w2, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(n1, n2, rtol=RTOL, atol=ATOL)
    r_w, r_nu = gpnn._residual_parts(w2, n2, A, e, u, length)
    ref = np.maximum(np.abs(r_w).max(axis=1), np.abs(r_nu).max(axis=1))
    np.testing.assert_allclose(res, ref, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(bound, gpnn._bound(n2, A, e, u, length), rtol=RTOL, atol=ATOL)
    assert np.any(bound > 0)  # the comparison covers non-trivial bounds


def test_gpnn_padding_rows_are_inert():
    """Facet rows beyond an obstacle's own (A = 0, e = 1) change nothing: same steps as without."""
    rng = np.random.default_rng(7)
    A, e, u, length = _random_gpnn(rng, 1, 4)
    A8, e8 = np.zeros((1, 8, 3)), np.ones((1, 8))
    A8[:, :4], e8[:, :4] = A, e
    w0 = rng.normal(size=(1, 4))
    wa, na = w0.copy(), np.zeros((1, 8))
    ra, ba = kernels.gpnn_steps(wa, na, A8, e8, u, length, np.full(1, 0.05), 8, 200)
    wb, nb = w0.copy(), np.zeros((1, 4))
    rb, bb = kernels.gpnn_steps(wb, nb, A, e, u, length, np.full(1, 0.05), 4, 200)
    np.testing.assert_allclose(wa, wb, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose([ra, ba], [rb, bb], rtol=RTOL, atol=ATOL)
    assert np.all(na[:, 4:] == 0.0)


def test_segment_frame_matches_numpy():
    rng = np.random.default_rng(1)
    for trial in range(200):
        p1, p2 = rng.normal(size=3), rng.normal(size=3)
        if trial % 10 == 0:  # exactly and nearly axis-aligned links
            p2 = p1 + np.array([0.0, 0.0, 0.4]) + (trial % 20) * 1e-7
        code, u, length = kernels.segment_frame(p1, p2)
        uref, lref = gpnn.segment_frame(p1, p2)
        assert code == 0
        np.testing.assert_allclose(u, uref[0], rtol=RTOL, atol=ATOL)
        assert length == pytest.approx(lref[0], rel=RTOL)
    assert kernels.segment_frame(p1, p1)[0] == CONSTANTS["ERR_SEGMENT"]
    assert kernels.segment_frame(p1, p1 + np.nan)[0] == CONSTANTS["ERR_NONFINITE"]


def test_smoothing_matches_numpy():
    d = np.random.default_rng(2).uniform(0.0, 0.2, 1000)
    np.testing.assert_allclose(kernels.smoothing(d, 0.05, 0.10), smoothing(d, 0.05, 0.10),
                               rtol=RTOL, atol=ATOL)  # fmt: skip


@pytest.mark.parametrize("reading", ["self", "measured", "nominal"])
@pytest.mark.parametrize("normalise", [True, False])
@pytest.mark.parametrize("moving", [True, False])
def test_escape_rows_match_numpy(reading, normalise, moving):
    rng = np.random.default_rng(3)
    n, kept = 7, 0
    for _ in range(300):
        O = rng.normal(size=3) * 0.1
        C = O + rng.normal(size=3) * rng.uniform(0.01, 0.08)
        Jc = rng.normal(size=(3, n))
        ref = rng.normal(size=n)
        vo = rng.normal(size=3) * 0.2 if moving else None
        radius = rng.uniform(0.0, 0.03)
        # The certified distance the thresholds use: |OC| or a smaller bound.
        dist = np.linalg.norm(C - O) * rng.choice([1.0, rng.uniform(0.3, 1.0)])
        row, b = kernels.escape_row(O, C, Jc, CONSTANTS["METHOD_SMOOTH"], READ[reading],
                                    normalise, 0.03, 0.08, 0.1, 0.0, radius, ref, vo,
                                    dist)  # fmt: skip
        out = constraints.escape_rows(
            O[None], C[None], Jc[None], 0.03, 0.08, reading, ref, normalise,
            None if vo is None else vo[None], True, [radius], [dist],
        )  # fmt: skip
        if len(out.b) == 0:
            assert row is None
            continue
        kept += 1
        np.testing.assert_allclose(row, out.L[0], rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(b, out.b[0], rtol=RTOL, atol=ATOL)
    assert kept > 100


def test_hard_threshold_rows_match_numpy():
    rng = np.random.default_rng(4)
    kept = 0
    for _ in range(300):
        O = rng.normal(size=3) * 0.1
        C = O + rng.normal(size=3) * rng.uniform(0.01, 0.1)
        Jc = rng.normal(size=(3, 7))
        dist = np.linalg.norm(C - O) * rng.choice([1.0, rng.uniform(0.3, 1.0)])
        row, b = kernels.escape_row(O, C, Jc, CONSTANTS["METHOD_HARD"], 0, True, 0.05, 0.1,
                                    0.08, 0.02, 0.0, dist=dist)  # fmt: skip
        out = constraints.hard_threshold_rows(O[None], C[None], Jc[None], 0.08, 0.02, True, [dist])
        assert (row is None) == (len(out.b) == 0)
        if row is not None:
            kept += 1
            np.testing.assert_allclose(row, out.L[0], rtol=RTOL, atol=ATOL)
            assert b == pytest.approx(out.b[0], rel=RTOL)
    assert kept > 50


def test_min_norm_and_rotation_vector_match_numpy():
    rng = np.random.default_rng(5)
    for m in (3, 6):
        J, y = rng.normal(size=(m, 7)), rng.normal(size=m)
        np.testing.assert_allclose(kernels.min_norm(J, y), _min_norm(J, y), rtol=1e-10)
    for _ in range(200):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, quat)
        np.testing.assert_allclose(kernels.rotation_vector(R), _rotation_vector(R.reshape(3, 3)),
                                   rtol=1e-10, atol=1e-12)  # fmt: skip


def _qp(rng, p=3, m=3, n=7):
    return (rng.normal(size=(p, n)), rng.normal(size=p), rng.normal(size=(m, n)),
            rng.normal(size=m), -np.abs(rng.normal(size=n)) - 0.5,
            np.abs(rng.normal(size=n)) + 0.5)  # fmt: skip


def test_idnn_steps_and_kkt_residual_match_numpy():
    rng = np.random.default_rng(6)
    L, b, J, rdot, lo, hi = _qp(rng)
    rho, sigma = np.abs(rng.normal(size=3)), rng.normal(size=3)
    r1, s1 = rho.copy(), sigma.copy()
    v = kernels.idnn_steps(r1, s1, L, b, J, rdot, lo, hi, 0.02, 50)
    r2, s2 = rho[None].copy(), sigma[None].copy()
    idnn._euler(r2, s2, L[None], b[None], J[None], rdot[None], lo[None], hi[None],
                np.full(1, 0.02), 50)  # fmt: skip
    np.testing.assert_allclose(r1, r2[0], rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(s1, s2[0], rtol=RTOL, atol=ATOL)
    net = idnn.IDNN()
    net.set_problem(J, rdot, L, b, lo, hi)
    net.rho, net.sigma = r2, s2
    np.testing.assert_allclose(v, net.output()[0], rtol=RTOL, atol=ATOL)
    ref = float(net.residuals().max()[0])
    assert kernels.kkt_residual(L, b, J, rdot, lo, hi, r1, v) == pytest.approx(ref, rel=RTOL)


def test_exact_qp_matches_numpy():
    """The compiled exact QP (``_qp.h``) and its numpy reference (``reference.qp``): same
    status, active-set changes, answer, multipliers and Farkas certificate, on random feasible
    and infeasible problems (dependent rows, missing bounds, with and without v_ref)."""
    rng = np.random.default_rng(12)
    statuses = set()
    for trial in range(300):
        n = int(rng.integers(2, 9))
        m, p = int(rng.integers(0, min(n, 4))), int(rng.integers(0, 10))
        J, r = rng.normal(size=(m, n)), rng.normal(size=m) * rng.choice([1.0, 10.0, 40.0])
        L, b = rng.normal(size=(p, n)), rng.normal(size=p)
        if trial % 5 == 0 and p > 1:
            L[1], b[1] = 2.0 * L[0], 2.0 * b[0]
        lo, hi = -np.abs(rng.normal(size=n)) - 0.1, np.abs(rng.normal(size=n)) + 0.1
        if trial % 3 == 0:
            lo[0], hi[-1] = -np.inf, np.inf
        v_ref = rng.normal(size=n) if trial % 2 else None
        out = kernels.qp_solve(J, r, L, b, lo, hi, v_ref)
        ref = qp.qp_solve(J, r, L, b, lo, hi, v_ref)
        assert (out.status, out.iterations) == (ref.status, ref.iterations), trial
        statuses.add(out.status)
        for a, c in zip(out[1:6], ref[1:6], strict=True):
            np.testing.assert_allclose(a, c, rtol=1e-9, atol=1e-10, err_msg=str(trial))
        np.testing.assert_allclose(out.margin, ref.margin, rtol=1e-9, atol=1e-12)
    assert statuses == {"solved", "infeasible"}


@pytest.mark.parametrize("seed", range(8))
def test_checked_tick_matches_numpy(seed):
    """Euler steps + the exact check (ok / lagging / infeasible, the fallback, the state it
    leaves) over 4 held ticks: the compiled tick and velocity.JointVelocitySolver agree (the
    kernel steps from the state it is given: the solver without its prediction)."""
    rng = np.random.default_rng(10 + seed)
    L, b, J, rdot, lo, hi = _qp(rng, p=2 + seed % 3)
    if seed % 2:
        rdot = rdot * 40  # far beyond the box: infeasible, the fallback
    solver = JointVelocitySolver(predict=False)
    r1, s1 = np.zeros(len(b)), np.zeros(3)
    statuses = set()
    for _ in range(4):
        ref = solver.step(J, rdot, L, b, lo, hi, 1e-3)
        out = kernels.qp_tick(L, b, J, rdot, lo, hi, r1, s1, 1e-3, 1e-4, 1e-4)
        assert out.status == ref.status
        statuses.add(out.status)
        np.testing.assert_allclose(out.v, ref.v, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(r1, solver.net.rho[0], rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(s1, solver.net.sigma[0], rtol=1e-9, atol=1e-10)
        assert out.residual == pytest.approx(ref.residual, rel=1e-9, abs=1e-12)
        np.testing.assert_allclose([out.error, out.margin], [ref.error, ref.margin], rtol=1e-9,
                                   atol=1e-12)  # fmt: skip
    assert statuses <= ({"infeasible"} if seed % 2 else {"ok", "lagging"})


def test_kernels_refuse_sizes_beyond_the_core():
    rng = np.random.default_rng(8)
    L, b, J = rng.normal(size=(2, 40)), rng.normal(size=2), rng.normal(size=(3, 40))
    with pytest.raises(ValueError, match="at most 6 task rows and 16 joints"):
        kernels.qp_tick(L, b, J, np.zeros(3), -np.ones(40), np.ones(40), np.zeros(2),
                        np.zeros(3), 1e-3, 1e-4, 1e-4)  # fmt: skip
