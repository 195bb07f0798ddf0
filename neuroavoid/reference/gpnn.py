"""Critical points by the general projection neural network (GPNN), problem (1), network (10).

For a link segment ``a b`` and a convex obstacle ``A x <= e`` (unit rows), problem (1) is the
closest pair of points, written on the segment parameter
(:mod:`neuroavoid.reference.critical_points`): ``C = a + s u``, ``O = a + z``,

    minimize 1/2 w^T Q w   s.t.  K w in Pi,  w in W,      w = (z, s) in R^4

with ``Q = [[I, -u], [-u^T, 1]]``, ``K = A`` (acting on ``z``), ``Pi = (-inf, e - A a]`` and
``W = R^3 x [0, |b - a|]``.  ``Q``'s eigenvalues are 0, 1, 1 and 2 for every direction ``u``.

**Why this form** (it replaces an earlier one).  The paper writes the link point ``x~`` in R^3
with ``G x~ = d`` (the link's line) and a box: its ``G`` (built from ``x1 - x2``) loses rank for
a vertical link, and two orthonormal planes plus the axis-aligned box ``[min(a, b), max(a, b)]``
still make a link tilted by 1e-8..1e-4 rad from an axis a problem whose box is only
``L * tilt`` wide: measured, such links did not settle in 2e5 Euler steps (exactly vertical: 38
``eps``).  With the segment parameter the conditioning does not depend on the direction at all.

**Network.**  With ``u = (w, nu)``, ``M = [[Q, -K^T], [0, I]]``, ``N = [[I, 0], [K, 0]]``:

    eps du/dt = (M + N)^T { P_{W x Pi}((N - M) u) - N u },

the paper's form (10) unchanged.  The bracket is the KKT residual of (1): it vanishes exactly
when ``w = P_W(w - Q w + K^T nu)`` and ``K w = P_Pi(K w - nu)``.  **Integrator:** explicit
Euler with the fixed step ``h = 1.5 * step_scale * eps / L^2`` per pair (shortened so that
whole steps fill a tracking interval), ``L = 3 + max(||A||_2, 1)`` a bound on ``||M + N||_2``;
each step is (10) as written, two batched products with the per-pair matrices
``[N - M; N]`` and ``(M + N)^T``.  The state carried from tick to tick is the obstacle point in
the world and ``s``.

**Certified distance.**  The KKT residual is not an error bound (where the active facet normals
are nearly dependent the error can be 1e4 times the residual).  Every answer therefore carries a
lower bound that holds for any state of the network: with ``lambda = max(-nu_A, 0)`` and
``g = A^T lambda``, every point x of the obstacle has ``g . x <= lambda . e`` (so the plane
normal to ``g`` separates), hence

    distance >= (min over the segment of g . y - lambda . e) / |g|,

equal to ``|OC|`` at the network's equilibrium (there ``g = C - O``).  The controller acts on
``min(|OC|, bound)``: never on a distance larger than the true one (up to rounding).

**Convergence.**  ``scripts/gpnn_convergence.py`` measures the network time to settle against a
link's tilt from an axis and a tetrahedron's shape quality (table and plot), and
``tests/test_gpnn.py`` holds a hard set of 1200 pairs (slivers, needles, wedges, near-axis
links, ends on vertices and edges) against exact distances.  All pairs are advanced together
(arrays of shape (P, ...)), padded to a common number of facets with inert rows (``A = 0``,
``e = 1``).

Exact spheres and capsules have their own network, :mod:`neuroavoid.reference.exact`.

This module is the numpy reference of the GPNN (and a converged mode for verification); the
controller runs the compiled steps of ``neuroavoid/control/_core.c``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.errors import GeometryError, ParameterError
from neuroavoid.reference.critical_points import (
    CriticalPoints,
    SegmentNetwork,
    check_network,
    segment_frame,
)

__all__ = ["CriticalPointProblem", "GPNN", "build_problem"]


class CriticalPointProblem(NamedTuple):
    """Problem (1) of one pair in the shifted frame: ``min 1/2 w^T Q w, K w <= pi_hi,
    w in [w_lo, w_hi]`` with ``w = (z, s)``, ``O = a + z``, ``C = a + s u``."""

    Q: NDArray[np.float64]  # (4, 4)
    K: NDArray[np.float64]  # (q, 4): [A, 0]
    pi_hi: NDArray[np.float64]  # (q,): e - A a
    w_lo: NDArray[np.float64]  # (4,)
    w_hi: NDArray[np.float64]  # (4,)
    a: NDArray[np.float64]  # (3,) segment start
    u: NDArray[np.float64]  # (3,) unit direction


def build_problem(A: ArrayLike, e: ArrayLike, p1: ArrayLike, p2: ArrayLike) -> CriticalPointProblem:
    """Problem (1) for obstacle ``A x <= e`` and segment ``p1 p2`` (for tests and inspection)."""
    A = np.asarray(A, dtype=float)
    e = np.asarray(e, dtype=float)
    a = np.asarray(p1, dtype=float)
    u, length = segment_frame(a, p2)
    Q = np.eye(4)
    Q[:3, 3] = Q[3, :3] = -u[0]
    K = np.hstack([A, np.zeros((len(A), 1))])
    w_lo = np.array([-np.inf, -np.inf, -np.inf, 0.0])
    w_hi = np.array([np.inf, np.inf, np.inf, length[0]])
    return CriticalPointProblem(Q, K, e - A @ a, w_lo, w_hi, a.copy(), u[0])


class GPNN(SegmentNetwork):
    """A batch of GPNNs, one per (link, obstacle) pair, with state carried between calls.

    Args:
        n_pairs: number of pairs P.
        n_facets: facets per obstacle after padding, q.
        eps: the network's time scale epsilon, in [s] (paper: 1e-4).
        step_scale: Euler step as a fraction of the stability bound ``eps / L^2`` (0 < s <= 1).

    Call :meth:`set_problem` each tick with the obstacles' ``A, e`` and the link segments, then
    :meth:`advance` (tracking: network time = simulated time) or :meth:`converge` (verification).
    """

    def __init__(
        self, n_pairs: int, n_facets: int, eps: float = 1e-4, step_scale: float = 1.0
    ) -> None:
        check_network(eps, step_scale)
        if n_pairs < 1 or n_facets < 4:
            raise ParameterError(f"need n_pairs >= 1 and n_facets >= 4, got {n_pairs}, {n_facets}")
        super().__init__(n_pairs, eps, step_scale)
        self.q = int(n_facets)
        self.nu = np.zeros((self.P, self.q))
        self._A = np.zeros((self.P, self.q, 3))
        self._e = np.ones((self.P, self.q))  # shifted offsets e - A a
        self._h_over_eps = np.zeros(self.P)
        self._vertices: NDArray[np.float64] | None = None

    def set_problem(
        self,
        A: ArrayLike,
        e: ArrayLike,
        segments: ArrayLike,
        a_norms: ArrayLike | None = None,
        vertices: ArrayLike | None = None,
    ) -> None:
        """Set this tick's problems.

        Args:
            A: obstacle normals per pair, shape (P, q, 3) (padded, see ``pad_polytopes``).
            e: offsets per pair, shape (P, q).
            segments: link segment per pair, shape (P, 2, 3).
            a_norms: ``||A||_2`` per pair, (P,), if known (it does not change when an obstacle
                moves rigidly, so a controller computes it once).
            vertices: each pair's obstacle vertices in the world, (P, k, 3) (padded by
                repeating one), for the primal bound; None: the dual bound alone.
        """
        A = np.asarray(A, dtype=float)
        e = np.asarray(e, dtype=float)
        seg = np.asarray(segments, dtype=float)
        if A.shape != (self.P, self.q, 3) or e.shape != (self.P, self.q) or seg.shape != (
            self.P, 2, 3
        ):  # fmt: skip
            raise ParameterError(
                f"{A.shape=}, {e.shape=}, {seg.shape=} but the GPNN has P={self.P}, q={self.q}: "
                "expected (P, q, 3), (P, q), (P, 2, 3)"
            )
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(e))):
            raise GeometryError("obstacle half-spaces contain NaN or infinite entries")
        self._set_segments(seg)  # cold start: both points mid-segment
        self._vertices = None if vertices is None else np.asarray(vertices, dtype=float)
        self._A[:] = A
        self._e[:] = e - np.einsum("pqj,pj->pq", A, seg[:, 0])
        if a_norms is None:
            norm_a = np.linalg.norm(A, ord=2, axis=(1, 2))
        else:
            norm_a = np.asarray(a_norms, dtype=float).reshape(self.P)
        bound = 3.0 + np.maximum(norm_a, 1.0)
        self._h_over_eps = 1.5 * self.step_scale / bound**2
        if not self.started:  # cold start: multipliers zero
            self.nu[:] = 0.0
            self.started = True

    def _store_all(self, idx: NDArray[np.intp], w: NDArray[np.float64], nu) -> None:
        self._store(idx, w)
        self.nu[idx] = nu

    def _problem(self, idx: slice | NDArray[np.intp]) -> tuple[NDArray[np.float64], ...]:
        """``A, e - A a, u, length`` of the pairs ``idx``."""
        return self._A[idx], self._e[idx], self._u[idx], self._len[idx]

    def residual(self) -> NDArray[np.float64]:
        """KKT residual of (1) per pair: inf-norm of ``P_{W x Pi}((N - M) u) - N u``, shape (P,)."""
        r_w, r_nu = _residual_parts(self._state(slice(None)), self.nu, *self._problem(slice(None)))
        return np.maximum(np.abs(r_w).max(axis=1), np.abs(r_nu).max(axis=1))

    def bound(self) -> NDArray[np.float64]:
        """The certified lower bound on each pair's distance, (P,) [m]: the larger of the
        dual bound (module docstring) and, with vertices, the primal one (the obstacle's
        support along the network's direction ``C - O``)."""
        lower = _bound(self.nu, *self._problem(slice(None)))
        if self._vertices is None:
            return lower
        C = self._a + self.s[:, None] * self._u
        g = C - self.x
        gn = np.linalg.norm(g, axis=1)
        support = np.max(np.einsum("pj,pkj->pk", g, self._vertices), axis=1)
        near = np.einsum("pj,pj->p", g, self._a) + np.minimum(
            0.0, self._len * np.einsum("pj,pj->p", g, self._u)
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            primal = np.where(gn > 0, np.maximum((near - support) / gn, 0.0), 0.0)
        return np.maximum(lower, primal)

    def advance(self, duration: float, active: ArrayLike | None = None) -> CriticalPoints:
        """Tracking mode: integrate the network over ``duration`` seconds of network time
        (only the pairs where ``active``, (P,) bool, is true; the others keep their state)."""
        self._require_problem()
        if not duration >= 0:
            raise ParameterError(f"duration must be >= 0, got {duration}")
        # Each pair its own stable step (pairs are independent; a many-faceted obstacle's
        # small step does not slow the others down).
        counts = np.ceil(duration / (self._h_over_eps * self.eps) - 1e-9).astype(int)
        if active is not None:
            counts[~np.asarray(active, dtype=bool)] = 0
        for n_steps in np.unique(counts):
            if n_steps == 0:
                continue
            idx = np.flatnonzero(counts == n_steps)
            self._run(idx, np.full(len(idx), duration / n_steps / self.eps), int(n_steps))
        self.network_time += duration
        return self.output()

    def _stable_c(self, idx) -> NDArray[np.float64]:
        return self._h_over_eps[idx]

    def _run(self, idx, c, n_steps: int) -> None:
        w, nu = self._state(idx), self.nu[idx].copy()
        A, e, u, length = self._problem(idx)
        _euler(w, nu, A, e, u, length, c, n_steps)
        self._store_all(idx, w, nu)


def _residual_parts(w, nu, A, e, u, length):
    """``P_{W x Pi}((N - M) u) - N u``, split into its w and nu parts (shifted frame)."""
    z, s = w[:, :3], w[:, 3]
    Az = np.einsum("pqj,pj->pq", A, z)
    r_z = s[:, None] * u + np.einsum("pqj,pq->pj", A, nu) - z
    r_s = np.clip(np.einsum("pj,pj->p", u, z), 0.0, length) - s
    r_nu = np.minimum(Az - nu, e) - Az
    return np.concatenate([r_z, r_s[:, None]], axis=1), r_nu


def _bound(nu, A, e, u, length):
    """The dual (separating-plane) lower bound on the distance, per pair."""
    lam = np.maximum(-nu, 0.0)
    g = np.einsum("pqj,pq->pj", A, lam)
    gn = np.linalg.norm(g, axis=1)
    gu = length * np.einsum("pj,pj->p", g, u)
    with np.errstate(divide="ignore", invalid="ignore"):
        lb = (np.minimum(0.0, gu) - np.einsum("pq,pq->p", lam, e)) / gn
    return np.where(gn > 0, np.maximum(lb, 0.0), 0.0)


def _network_matrices(A, e, u, length):
    """Per pair, ``[N - M; N]`` (2k, k) and ``(M + N)^T`` (k, k), ``k = 4 + q``, on the state
    ``u = (z, s, nu)`` (shifted frame), and the bounds (k,) of ``W x Pi`` on ``(N - M) u``."""
    P, q = e.shape
    k = 4 + q
    At = A.transpose(0, 2, 1)
    S = np.zeros((P, 2 * k, k))
    D, N = S[:, :k], S[:, k:]
    # N - M = [[I - Q, K^T], [K, -I]], I - Q = [[0, u], [u^T, 0]];  N = [[I, 0], [K, 0]]
    D[:, :3, 3], D[:, 3, :3], D[:, :3, 4:], D[:, 4:, :3] = u, u, At, A
    D[:, 4:, 4:] = -np.eye(q)
    N[:, :4, :4] = np.eye(4)
    N[:, 4:, :3] = A
    # (M + N)^T = [[Q + I, K^T], [-K, I]], Q + I = [[2 I, -u], [-u^T, 2]]
    B = np.zeros((P, k, k))
    B[:, :4, :4] = 2.0 * np.eye(4)
    B[:, :3, 3], B[:, 3, :3], B[:, :3, 4:], B[:, 4:, :3] = -u, -u, At, -A
    B[:, 4:, 4:] = np.eye(q)
    lo = np.full((P, k, 1), -np.inf)
    hi = np.full((P, k, 1), np.inf)
    lo[:, 3, 0], hi[:, 3, 0], hi[:, 4:, 0] = 0.0, length, e
    return S, B, lo, hi


def _euler(w, nu, A, e, u, length, h_over_eps, n_steps):
    """``n_steps`` explicit Euler steps of (10), in place on ``w`` and ``nu``: per step
    ``u += h/eps (M + N)^T {P_{W x Pi}((N - M) u) - N u}`` with the matrices of
    :func:`_network_matrices` (batched over the pairs)."""
    S, B, lo, hi = _network_matrices(A, e, u, length)
    k = B.shape[1]
    y = np.concatenate([w, nu], axis=1)[:, :, None]
    c = np.asarray(h_over_eps, dtype=float)[:, None, None]
    g, r, du = np.empty((len(y), 2 * k, 1)), np.empty_like(y), np.empty_like(y)
    for _ in range(n_steps):
        np.matmul(S, y, out=g)  # ((N - M) u, N u)
        np.minimum(np.maximum(g[:, :k], lo, out=r), hi, out=r)
        r -= g[:, k:]
        np.matmul(B, r, out=du)
        du *= c
        y += du
    w[:] = y[:, :4, 0]
    nu[:] = y[:, 4:, 0]
