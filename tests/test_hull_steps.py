"""The compiled hull network's Euler steps (``_hull.c``, which carries the brackets' sums
``A^T nu`` and ``B^T mu`` from step to step and runs each side's facets in vector lanes)
against the matrix form of (10) built as written (``neuroavoid.reference.hull``)."""

from __future__ import annotations

import numpy as np
import pytest

from neuroavoid.control import kernels
from neuroavoid.control.core import CONSTANTS
from neuroavoid.errors import ParameterError
from neuroavoid.reference.hull import hull_euler, network_matrix


def _unit_rows(rng, n):
    a = rng.normal(size=(n, 3))
    return a / np.linalg.norm(a, axis=1, keepdims=True)


def _polytope(rng, n, centre, radius):
    """n unit rows around ``centre`` (from 6 on, the first six the axes', so bounded), each
    facet ``radius`` to ``1.5 radius`` from it."""
    A = _unit_rows(rng, n)
    if n >= 6:
        A[:6] = np.vstack([np.eye(3), -np.eye(3)])
    return A, A @ centre + radius * rng.uniform(1.0, 1.5, n)


def _k_norm(A, B):
    """||K||_2 of K = blockdiag(A, B) (no A block for an exact shape)."""
    return max(np.linalg.norm(A, 2) if len(A) else 0.0, np.linalg.norm(B, 2))


def _problem(seed, nf, nb, exact=False, far=(0.06, 0.15)):
    rng = np.random.default_rng(seed)
    B, f = _polytope(rng, nb, np.zeros(3), 0.04)
    centre = rng.normal(size=3)
    centre *= rng.uniform(*far) / np.linalg.norm(centre)
    if exact:
        A, e = np.zeros((0, 3)), np.zeros(0)
        axis = _unit_rows(rng, 1)[0]
        capsule = (centre, axis, float(rng.choice([0.0, 0.03])), 0.025)
    else:
        A, e = _polytope(rng, nf, centre, 0.03)
        capsule = None
    z = centre + rng.normal(scale=0.01, size=3)
    x = rng.normal(scale=0.01, size=3)
    nu = -np.abs(rng.normal(scale=0.02, size=len(e))) * (rng.random(len(e)) < 0.3)
    mu = -np.abs(rng.normal(scale=0.02, size=nb)) * (rng.random(nb) < 0.3)
    c = kernels.hull_step(_k_norm(A, B))  # the controller's stable step
    return z, x, nu, mu, A, e, B, f, c, capsule


CASES = [(s, nf, nb, ex) for s, (nf, nb, ex) in enumerate(
    [(6, 14, False), (6, 13, False), (1, 1, False), (5, 7, False), (42, 14, False),
     (CONSTANTS["PRUNE_ABOVE"], 14, False), (0, 14, True), (0, 3, True), (6, 1, False),
     (17, 9, False)] * 3)]  # fmt: skip


@pytest.mark.parametrize("seed,nf,nb,exact", CASES)
@pytest.mark.parametrize("n_steps", [1, 20, 500])
def test_compiled_hull_steps_are_the_matrix_form_of_the_network(seed, nf, nb, exact, n_steps):
    z, x, nu, mu, A, e, B, f, c, capsule = _problem(seed, nf, nb, exact)
    want = hull_euler(z, x, nu, mu, A, e, B, f, c, n_steps, capsule)
    got = [a.copy() for a in (z, x, nu, mu)]
    residual = kernels.hull_steps(*got, A, e, B, f, c, n_steps, capsule=capsule)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_allclose(g, w, rtol=0, atol=1e-13)
    assert np.isfinite(residual) and residual >= 0.0


def test_the_steps_settle_on_the_closest_points():
    """Long enough, the points are the pair's closest points: x in the piece, z in the
    obstacle, and x - z along the normal of the supporting planes (the KKT residual ~ 0)."""
    for seed in range(6):
        z, x, nu, mu, A, e, B, f, c, _ = _problem(100 + seed, 6, 14, far=(0.2, 0.3))
        residual = kernels.hull_steps(z, x, nu, mu, A, e, B, f, c, 20000)
        assert residual < 1e-9
        assert np.all(A @ z - e < 1e-8) and np.all(B @ x - f < 1e-8)
        # at the solution x - z = -A^T nu = B^T mu (both multipliers <= 0): along the
        # obstacle's outward normals and against the piece's
        assert np.linalg.norm(x - z) > 0.01
        np.testing.assert_allclose(x - z, -A.T @ nu, atol=1e-8)
        np.testing.assert_allclose(x - z, B.T @ mu, atol=1e-8)


def test_too_many_facets_are_refused_by_name():
    z, x, nu, mu, A, e, B, f, c, _ = _problem(0, 6, 14)
    n = CONSTANTS["PRUNE_ABOVE"] + 1
    with pytest.raises(ParameterError, match="at most"):
        kernels.hull_steps(z, x, np.zeros(n), mu, _unit_rows(np.random.default_rng(0), n),
                           np.ones(n), B, f, c, 1)  # fmt: skip
    with pytest.raises(ParameterError, match="k <= "):
        kernels.rows_norm(_unit_rows(np.random.default_rng(0), n))


def _rotations(rng, n):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], 1)  # fmt: skip


def test_the_step_norm_is_the_rows_spectral_norm_rounded_up():
    """The certified closed form of the largest eigenvalue of A^T A against LAPACK's SVD: never
    below it, at most 1e-7 of it above, on random rows and on the degenerate kinds a hull
    network meets: a box's six faces turned anyhow (A^T A = 2 I), one row, two parallel rows,
    four faces (a double largest eigenvalue), rows in one plane."""
    rng = np.random.default_rng(7)
    cases = [_unit_rows(rng, k) for k in (1, 2, 3, 6, 14, 42, 64) for _ in range(30)]
    for R in _rotations(rng, 30):
        box = np.vstack([np.eye(3), -np.eye(3)]) @ R.T
        cases += [box, box[:3], box[:1], np.vstack([box[0], box[0]]), box[[0, 1, 3, 4]]]
    planar = _unit_rows(rng, 10)
    planar[:, 2] = 0.0
    cases.append(planar / np.linalg.norm(planar, axis=1, keepdims=True))
    for A in cases:
        want = np.linalg.norm(A, 2)
        got = kernels.rows_norm(A)
        assert want <= got <= want * (1 + 1e-7), (A, got, want)


def _step_cases():
    """(A, B) pairs: the step tests' problems, and boxes turned anyhow against one row, a box,
    a piece's 14 kept facets and a mesh obstacle's 64 (A empty: an exact shape)."""
    rng = np.random.default_rng(11)
    cases = [_problem(seed, nf, nb, ex)[4:7:2] for seed, nf, nb, ex in CASES]
    for R in _rotations(rng, 10):
        box = np.vstack([np.eye(3), -np.eye(3)]) @ R.T
        for B in (box[:1], box, _unit_rows(rng, 14), _unit_rows(rng, 64)):
            cases += [(box, B), (B, box), (np.zeros((0, 3)), B)]
    return cases


def test_the_hull_step_is_within_the_networks_stability_bound():
    """c ||M + N||_2^2 <= 1.5 (< 2: each step then brings the state no farther from any
    solution) with M + N built as written and its norm from LAPACK (two boxes meet 1.5 to
    rounding); and above 1, at least 1.5 times the step of the triangle bound (3 + ||K||)^2
    it was first taken from, which stays below 0.97: the closed form is near the norm."""
    for A, B in _step_cases():
        lam = np.linalg.norm(network_matrix(A, B), 2) ** 2
        c = kernels.hull_step(_k_norm(A, B))
        assert 1.0 < c * lam <= 1.5 * (1 + 1e-12), (A, B, c * lam)
        assert c >= 1.5 * 1.5 / (3.0 + _k_norm(A, B)) ** 2


def test_each_step_brings_the_state_no_farther_from_the_solution():
    """Fejer monotone at the controller's step: |u_k - u*| never grows (u* from a long run),
    for polytope and exact-capsule obstacles, points started inside and outside their sets."""
    cases = [(300, 6, 14, False), (301, 6, 14, False), (302, 42, 14, False),
             (303, 0, 14, True), (304, 0, 7, True), (305, 6, 1, False)]  # fmt: skip
    for seed, nf, nb, exact in cases:
        z, x, nu, mu, A, e, B, f, c, capsule = _problem(seed, nf, nb, exact, far=(0.06, 0.1))
        star = np.concatenate(hull_euler(z, x, nu, mu, A, e, B, f, c, 40000, capsule))
        u = (z, x, nu, mu)
        last = np.linalg.norm(np.concatenate(u) - star)
        for _ in range(300):
            u = hull_euler(*u, A, e, B, f, c, 1, capsule)
            now = np.linalg.norm(np.concatenate(u) - star)
            assert now <= last + 1e-15, (seed, now, last)
            last = now
