"""IDNN against a classical QP solver (quadprog), KKT residuals, infeasibility, smoothing."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import quadprog

from neuroavoid import ParameterError
from neuroavoid.arm.pa10 import JOINT_LIMITS, VELOCITY_LIMITS
from neuroavoid.control.kernels import qp_solve
from neuroavoid.control.smoothing import smoothing, smoothing_derivative
from neuroavoid.reference.constraints import escape_rows, hard_threshold_rows
from neuroavoid.reference.idnn import IDNN


def _reference(J, rdot, L, b, lo, hi):
    """quadprog: min 1/2 |v|^2 s.t. J v = rdot, L v <= b, lo <= v <= hi (raises if infeasible)."""
    n = J.shape[1]
    C = np.hstack([J.T, -L.T, np.eye(n), -np.eye(n)])
    rhs = np.concatenate([rdot, -b, lo, -hi])
    return quadprog.solve_qp(np.eye(n), np.zeros(n), C, rhs, meq=J.shape[0])[0]


def _pa10_instances(pa10_model, pa10, count, seed):
    """Feasible instances of (8) from real PA10 Jacobians at random, non-singular poses.

    Escape rows come from real critical-point Jacobians (random points on the upper arm and
    forearm, random obstacle directions, normalised).  Each instance is feasible by construction
    around a known point v_f; up to two bounds are tight at v_f, so escape rows are active at the
    optimum; in half of the instances three joints get a box just around v_f, which clips.
    """
    rng = np.random.default_rng(seed)
    data = mujoco.MjData(pa10_model)
    out = []
    while len(out) < count:
        q = rng.uniform(-0.9 * JOINT_LIMITS, 0.9 * JOINT_LIMITS)
        data.qpos[:] = q
        pa10.update(data)
        J = pa10.ee_jacobian(data)
        if np.linalg.svd(J, compute_uv=False)[-1] < 0.05:
            continue  # near-singular pose: the networks' slowest mode is 1/sigma_min^2
        rdot = rng.normal(0, 0.1, 3)
        v_min = np.linalg.pinv(J) @ rdot
        null = np.eye(7) - np.linalg.pinv(J) @ J
        v_f = v_min + null @ rng.normal(0, 0.3, 7)
        if np.any(np.abs(v_f) > 0.9 * VELOCITY_LIMITS):
            continue  # v_f must lie inside the velocity limits for the instance to be feasible
        p = int(rng.integers(0, 13))
        seg = pa10.segments(data)
        # Rows on the upper arm and forearm: a point on the 7 cm hand moves almost exactly like
        # the end effector, so its row is nearly a combination of J's rows (near-degenerate (8)).
        links = rng.integers(0, 2, p)
        t = rng.uniform(0, 1, p)
        C = seg[links, 0] + t[:, None] * (seg[links, 1] - seg[links, 0])
        Jc = pa10.point_jacobians(data, links, C)
        n_dir = rng.normal(size=(p, 3))
        n_dir /= np.linalg.norm(n_dir, axis=1, keepdims=True)
        O = C - 0.07 * n_dir
        L = np.einsum("pj,pjn->pn", O - C, Jc) / 0.07
        # One or two rows tight at v_f (the minimum-norm solution then usually violates them, so
        # they are active at the optimum); the others with slack.  Many tight rows at once would be
        # dependent: upper-arm points move with joints 1-2 only, forearm points with 1-4.
        slack = rng.uniform(0.01, 0.5, p)
        slack[: int(rng.integers(0, 3))] = 0.0
        b = L @ v_f + slack
        width = VELOCITY_LIMITS.copy()
        if rng.uniform() < 0.5:
            # Three joints get a box just around v_f: the optimum usually presses against it.
            tight = rng.choice(7, 3, replace=False)
            width[tight] = np.minimum(width[tight], np.abs(v_f[tight]) + rng.uniform(0, 0.1, 3))
        lo, hi = -width, width
        out.append((J, rdot, L.reshape(p, 7), b, lo, hi))
    return out


@pytest.mark.slow
def test_converged_idnn_matches_quadprog(pa10_model, pa10):
    """1200 PA10 instances, 0-12 escape rows: |v - v*| < 1e-6 rad/s and KKT residuals < 1e-8."""
    instances = _pa10_instances(pa10_model, pa10, 1200, seed=3)
    v_err, kkt, n_active_rows, n_clipped = [], [], 0, 0
    # Batch the instances with the same number of rows.
    by_rows: dict[int, list[int]] = {}
    for i, inst in enumerate(instances):
        by_rows.setdefault(inst[2].shape[0], []).append(i)
    for p, idx in by_rows.items():
        batch = [instances[i] for i in idx]
        net = IDNN(eps=1e-4)
        net.set_problem(*(np.stack([inst[k] for inst in batch]) for k in range(6)))
        v, converged = net.converge(tol=1e-12)
        assert converged.all()
        res = net.residuals()
        kkt.append(res.max())
        for k, (J, rdot, L, b, lo, hi) in enumerate(batch):
            ref = _reference(J, rdot, L, b, lo, hi)
            v_err.append(np.abs(v[k] - ref).max())
            n_active_rows += int(np.sum(L @ ref - b > -1e-9) > 0) if p else 0
            n_clipped += int(np.any((ref <= lo + 1e-9) | (ref >= hi - 1e-9)))
    v_err, kkt = np.array(v_err), np.concatenate(kkt)
    assert n_active_rows > 200 and n_clipped > 200  # the hard cases really are in the set
    assert v_err.max() < 1e-6, v_err.max()
    assert kkt.max() < 1e-8, kkt.max()


@pytest.mark.slow
def test_infeasible_instances_are_reported_and_fallback_is_safe(pa10_data, pa10):
    """An escape row that forbids the commanded end-effector motion: quadprog and the IDNN agree
    that (8) is infeasible; the fallback respects the escape rows and the box."""
    pa10.update(pa10_data)
    J = pa10.ee_jacobian(pa10_data)
    rng = np.random.default_rng(5)
    for _ in range(20):
        a = rng.normal(size=3)
        a /= np.linalg.norm(a)
        rdot = 0.1 * a
        L = np.vstack([a @ J, rng.normal(size=(2, 7)) * 0.1])  # a^T J v <= 0 but a^T rdot > 0
        b = np.array([0.0, 0.05, 0.05])
        lo, hi = -VELOCITY_LIMITS, VELOCITY_LIMITS
        with pytest.raises(ValueError, match="inconsistent"):
            _reference(J, rdot, L, b, lo, hi)
        net = IDNN()
        net.set_problem(J, rdot, L, b, lo, hi)
        _, converged = net.converge(tol=1e-10, max_steps=20_000)
        assert not converged[0]
        # The controller's fallback: the exact projection of J^+ rdot onto the rows and box.
        fallback = qp_solve(None, None, L, b, lo, hi, np.linalg.pinv(J) @ rdot)
        assert fallback.status == "solved"
        v = fallback.v
        assert np.all(L @ v <= b + 1e-9) and np.all((v >= lo) & (v <= hi))


def test_smoothing_is_c1_and_saturates():
    """s(d) is 0 below d1, 1 above d2, continuous with a continuous derivative at d1 and d2."""
    d1, d2 = 0.05, 0.10
    assert np.all(smoothing([0.0, 0.01, 0.05], d1, d2) == 0.0)
    assert np.all(smoothing([0.10, 0.2, 5.0], d1, d2) == 1.0)
    for knot in (d1, d2):
        for h in (1e-4, 1e-6):
            left, mid, right = smoothing([knot - h, knot, knot + h], d1, d2)
            assert abs(right - left) < 2 * 0.5 * np.pi / (d2 - d1) * h  # Lipschitz near the knot
            slope_left, slope_right = (mid - left) / h, (right - mid) / h
            assert abs(slope_right - slope_left) < 50 * h / (d2 - d1) ** 2 + 1e-9
        assert smoothing_derivative(knot, d1, d2) == 0.0
    # The derivative formula agrees with finite differences inside.
    d = np.linspace(0.051, 0.099, 20)
    fd = (smoothing(d + 1e-7, d1, d2) - smoothing(d - 1e-7, d1, d2)) / 2e-7
    np.testing.assert_allclose(smoothing_derivative(d, d1, d2), fd, atol=1e-5)


def _pair(rng):
    O = rng.normal(size=(4, 3))
    C = O + rng.normal(size=(4, 3)) * 0.03
    Jc = rng.normal(size=(4, 3, 7))
    return O, C, Jc


def test_readings_of_b_hat():
    """self: b = 0 inside d2; measured/nominal: b = s * max(0, approach of qdot_ref); the bound
    is scaled by 1/|OC| with normalisation; rows beyond d2 are dropped."""
    rng = np.random.default_rng(0)
    O, C, Jc = _pair(rng)
    dist = np.linalg.norm(C - O, axis=1)
    ref = rng.normal(size=7)
    raw_rows = np.einsum("pj,pjn->pn", O - C, Jc)
    inside = np.flatnonzero(dist < 0.10)
    selfr = escape_rows(O, C, Jc, reading="self", normalise=False)
    np.testing.assert_array_equal(selfr.pairs, inside)
    np.testing.assert_array_equal(selfr.b, 0.0)
    for reading in ("measured", "nominal"):
        r = escape_rows(O, C, Jc, reading=reading, qdot_ref=ref, normalise=False)
        expect = smoothing(dist[inside]) * np.maximum(0, raw_rows[inside] @ ref)
        np.testing.assert_allclose(r.b, expect)
        np.testing.assert_allclose(r.L, raw_rows[inside])
        rn = escape_rows(O, C, Jc, reading=reading, qdot_ref=ref, normalise=True)
        np.testing.assert_allclose(rn.L, raw_rows[inside] / dist[inside, None])
        np.testing.assert_allclose(rn.b, expect / dist[inside])


def test_obstacle_velocity_term_bounds_relative_approach():
    """With v_O, the row bounds -n^T (J_c qdot - v_O): a qdot that meets the bound with equality
    makes the relative approach speed equal to s * max(0, reference relative approach)."""
    rng = np.random.default_rng(1)
    O, C, Jc = _pair(rng)
    v_o = rng.normal(size=(4, 3)) * 0.1
    ref = rng.normal(size=7)
    r = escape_rows(O, C, Jc, qdot_ref=ref, obstacle_velocity=v_o, active_only=False)
    n = (C - O) / np.linalg.norm(C - O, axis=1, keepdims=True)
    rel_ref = -np.einsum("pj,pj->p", n, np.einsum("pjn,n->pj", Jc, ref) - v_o)
    s = smoothing(np.linalg.norm(C - O, axis=1))
    # Row: -n^T J_c qdot <= b  <=>  relative approach <= b + n^T v_O
    np.testing.assert_allclose(
        r.b + np.einsum("pj,pj->p", n, v_o), s * np.maximum(0, rel_ref), atol=1e-15
    )


def test_hard_threshold_baseline():
    """Reference [3]: OC^T J_c qdot >= c inside the threshold, nothing outside."""
    rng = np.random.default_rng(2)
    O, C, Jc = _pair(rng)
    dist = np.linalg.norm(C - O, axis=1)
    r = hard_threshold_rows(O, C, Jc, threshold=0.05, c=0.01, normalise=False)
    np.testing.assert_array_equal(r.pairs, np.flatnonzero(dist < 0.05))
    np.testing.assert_allclose(r.b, -0.01)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: smoothing(0.1, d1=0.1, d2=0.1), "must exceed"),
        (lambda: smoothing(0.1, d1=0.2, d2=0.1), "must exceed"),
        (lambda: smoothing(-0.01), "distances"),
        (lambda: smoothing(np.nan), "distances"),
        (lambda: IDNN(eps=0.0), "eps"),
        (lambda: IDNN(eps=-1e-4), "eps"),
        (
            lambda: IDNN().set_problem(np.eye(3, 7), np.zeros(3), [], [], np.ones(7), np.zeros(7)),
            "empty",
        ),  # fmt: skip
        (
            lambda: IDNN().set_problem(
                np.eye(3, 7), [0, 0, np.nan], [], [], -np.ones(7), np.ones(7)
            ),
            "NaN",
        ),  # fmt: skip
        (lambda: escape_rows(*_pair(np.random.default_rng(0)), reading="psychic"), "reading"),
        (lambda: escape_rows(*_pair(np.random.default_rng(0)), reading="nominal"), "qdot_ref"),
    ],
)
def test_invalid_parameters_raise(call, match):
    """d2 <= d1, negative or NaN distances, eps <= 0, l > h, NaN input, unknown options."""
    with pytest.raises(ParameterError, match=match):
        call()
