"""Critical points by the general projection neural network (GPNN), problem (1), network (10).

For a link segment and a convex obstacle ``A x <= e``, problem (1) is

    minimize 1/2 w^T Q w   s.t.  K w in Pi,  w in W,      w = (x, x~) in R^6

with ``x`` on the obstacle, ``x~`` on the link, ``Q = [[I, -I], [-I, I]]``, ``K = blockdiag(A, G)``,
``Pi = {(-inf, d) <= nu <= (e, d)}`` and ``W`` the box ``R^3 x [eta_lo, eta_hi]``.

**Segment representation.**  The paper's ``G`` (built from ``x1 - x2``) loses rank when
``x1 == x2``, which happens at the PA10's start pose (the hand is vertical).  Here ``G`` holds two
orthonormal vectors perpendicular to the segment (two independent planes through it) and
``d = G p1``; with the box ``[min(p1, p2), max(p1, p2)]`` this is exactly the segment, for every
direction.  The first normal is carried from tick to tick (re-orthogonalised against the new
direction), so ``G`` and the network's dual state change continuously while the link moves.

**Network.**  With ``u = (w, nu)``, ``M = [[Q, -K^T], [0, I]]``, ``N = [[I, 0], [K, 0]]``:

    eps du/dt = (M + N)^T { P_{W x Pi}((N - M) u) - N u }.

The bracket is the KKT residual of (1): it vanishes exactly when ``w = P_W(w - Q w + K^T nu)`` and
``K w = P_Pi(K w - nu)``.  **Integrator:** explicit Euler with the fixed step
``h = 1.5 * step_scale * eps / L^2`` per pair (shortened so that whole steps fill a tracking
interval), ``L = 3 + max(||A||_2, 1)`` a bound on ``||M + N||_2``.  The
flow is piecewise linear with spectral radius at most ``L^2``, so the step stays inside Euler's
stability region for every pair (measured: the largest eigenvalue is about ``L^2 / 2``; steps 4x
larger than this default still converge, 8x diverge).

**Convergence.**  Well-shaped obstacles converge to machine precision within a few hundred ``eps``
of network time.  Where the active facet normals at the closest vertex or edge are nearly linearly
dependent (sliver tetrahedra), the multipliers ``nu`` are large and the flow is slow; measured
from outside (2000 random pairs against exact distances), 7.8 % of hard pairs (flat slivers,
needles, wedges, links within 1e-5 rad of a coordinate axis) had not settled after 1e6 Euler
steps, so no bound on the settling time is claimed here.  ``scripts/gpnn_convergence.py``
measures the settling time against a link's tilt from an axis and a tetrahedron's quality
(exactly vertical: 38 ``eps``; tilted 1e-8 to 1e-4 rad: not settled in 2e5 steps).  All pairs
are advanced together (arrays of shape (P, ...)), padded to a common number of facets with inert
rows.

This module is the numpy reference of the GPNN (and a converged mode for verification); the
controller runs the compiled steps of ``neuroavoid/_core.c``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid._backend import kernels
from neuroavoid.errors import GeometryError, ParameterError

__all__ = ["CriticalPointProblem", "CriticalPoints", "GPNN", "segment_planes", "build_problem"]

_Q = np.block([[np.eye(3), -np.eye(3)], [-np.eye(3), np.eye(3)]])
_MIN_SEGMENT = 1e-9  # [m]


class CriticalPointProblem(NamedTuple):
    """Problem (1) of one pair: ``min 1/2 w^T Q w, K w in [pi_lo, pi_hi], w in [w_lo, w_hi]``."""

    Q: NDArray[np.float64]  # (6, 6)
    K: NDArray[np.float64]  # (q + 2, 6)
    pi_lo: NDArray[np.float64]  # (q + 2,)
    pi_hi: NDArray[np.float64]  # (q + 2,)
    w_lo: NDArray[np.float64]  # (6,)
    w_hi: NDArray[np.float64]  # (6,)


class CriticalPoints(NamedTuple):
    """GPNN output per pair.

    Attributes:
        obstacle_point: O, shape (P, 3), in [m].
        critical_point: C, on the link segment, shape (P, 3), in [m].
        distance: |OC|, shape (P,), in [m].
        residual: KKT residual of (1), inf-norm, shape (P,), in [m].
    """

    obstacle_point: NDArray[np.float64]
    critical_point: NDArray[np.float64]
    distance: NDArray[np.float64]
    residual: NDArray[np.float64]


def segment_planes(
    p1: ArrayLike, p2: ArrayLike, normal: ArrayLike | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Two orthonormal planes through segments: ``G`` (P, 2, 3) and ``d`` (P, 2).

    Args:
        p1, p2: segment ends, shape (P, 3) or (3,).
        normal: previous first normals, shape (P, 3); re-orthogonalised against the new direction
            so that ``G`` moves continuously.  ``None`` picks the axis least aligned with the link.

    Raises:
        GeometryError: a segment of zero length or with NaN ends.
    """
    p1 = np.atleast_2d(np.asarray(p1, dtype=float))
    p2 = np.atleast_2d(np.asarray(p2, dtype=float))
    delta = p2 - p1
    length = np.linalg.norm(delta, axis=1)
    if not np.all(np.isfinite(length)):
        raise GeometryError("link segment ends contain NaN or infinite coordinates")
    if np.any(length < _MIN_SEGMENT):
        bad = np.flatnonzero(length < _MIN_SEGMENT).tolist()
        raise GeometryError(
            f"link segments {bad} have zero length; a link needs two distinct end points"
        )
    u = delta / length[:, None]
    if normal is None:
        axis = np.argmin(np.abs(u), axis=1)
        n1 = np.zeros_like(u)
        n1[np.arange(len(u)), axis] = 1.0
    else:
        n1 = np.array(normal, dtype=float, copy=True).reshape(u.shape)
    n1 -= np.sum(n1 * u, axis=1, keepdims=True) * u
    norm = np.linalg.norm(n1, axis=1)
    # A carried normal that became parallel to the link is replaced (rare; the state re-converges).
    bad = norm < 1e-6
    if np.any(bad):
        axis = np.argmin(np.abs(u[bad]), axis=1)
        fresh = np.zeros((int(bad.sum()), 3))
        fresh[np.arange(len(fresh)), axis] = 1.0
        fresh -= np.sum(fresh * u[bad], axis=1, keepdims=True) * u[bad]
        n1[bad] = fresh
        norm[bad] = np.linalg.norm(fresh, axis=1)
    n1 /= norm[:, None]
    n2 = np.cross(u, n1)
    G = np.stack([n1, n2], axis=1)
    d = np.einsum("pkj,pj->pk", G, p1)
    return G, d


def build_problem(A: ArrayLike, e: ArrayLike, p1: ArrayLike, p2: ArrayLike) -> CriticalPointProblem:
    """Problem (1) for obstacle ``A x <= e`` and segment ``p1 p2`` (for tests and inspection)."""
    A = np.asarray(A, dtype=float)
    e = np.asarray(e, dtype=float)
    G, d = segment_planes(p1, p2)
    q = A.shape[0]
    K = np.zeros((q + 2, 6))
    K[:q, :3] = A
    K[q:, 3:] = G[0]
    pi_lo = np.concatenate([np.full(q, -np.inf), d[0]])
    pi_hi = np.concatenate([e, d[0]])
    p1, p2 = np.asarray(p1, dtype=float), np.asarray(p2, dtype=float)
    w_lo = np.concatenate([np.full(3, -np.inf), np.minimum(p1, p2)])
    w_hi = np.concatenate([np.full(3, np.inf), np.maximum(p1, p2)])
    return CriticalPointProblem(_Q.copy(), K, pi_lo, pi_hi, w_lo, w_hi)


class GPNN:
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
        if not eps > 0:
            raise ParameterError(f"GPNN eps must be > 0 (paper: 1e-4), got {eps}")
        if not 0 < step_scale <= 1:
            raise ParameterError(f"step_scale must be in (0, 1], got {step_scale}")
        if n_pairs < 1 or n_facets < 4:
            raise ParameterError(f"need n_pairs >= 1 and n_facets >= 4, got {n_pairs}, {n_facets}")
        self.eps = float(eps)
        self.step_scale = float(step_scale)
        self.P, self.q = int(n_pairs), int(n_facets)
        k = self.q + 2
        self.w = np.zeros((self.P, 6))
        self.nu = np.zeros((self.P, k))
        self._K = np.zeros((self.P, k, 6))
        self._pi_lo = np.full((self.P, k), -np.inf)
        self._pi_hi = np.zeros((self.P, k))
        self._w_lo = np.full((self.P, 6), -np.inf)
        self._w_hi = np.full((self.P, 6), np.inf)
        self._normal: NDArray[np.float64] | None = None
        self._h_over_eps = np.zeros(self.P)
        self.network_time = 0.0
        self.started = False

    def set_problem(
        self,
        A: ArrayLike,
        e: ArrayLike,
        segments: ArrayLike,
        a_norms: ArrayLike | None = None,
    ) -> None:
        """Set this tick's problems.

        Args:
            A: obstacle normals per pair, shape (P, q, 3) (padded, see ``pad_polytopes``).
            e: offsets per pair, shape (P, q).
            segments: link segment per pair, shape (P, 2, 3).
            a_norms: ``||A||_2`` per pair, (P,), if known (it does not change when an obstacle
                moves rigidly, so a controller computes it once).
        """
        A = np.asarray(A, dtype=float)
        e = np.asarray(e, dtype=float)
        seg = np.asarray(segments, dtype=float)
        if (
            A.shape != (self.P, self.q, 3)
            or e.shape != (self.P, self.q)
            or seg.shape
            != (
                self.P,
                2,
                3,
            )
        ):
            raise ParameterError(
                f"{A.shape=}, {e.shape=}, {seg.shape=} but the GPNN has P={self.P}, q={self.q}: "
                "expected (P, q, 3), (P, q), (P, 2, 3)"
            )
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(e))):
            raise GeometryError("obstacle half-spaces contain NaN or infinite entries")
        G, d = segment_planes(seg[:, 0], seg[:, 1], self._normal)
        self._normal = G[:, 0].copy()
        q = self.q
        self._K[:, :q, :3] = A
        self._K[:, q:, 3:] = G
        self._pi_hi[:, :q] = e
        self._pi_lo[:, q:] = d
        self._pi_hi[:, q:] = d
        self._w_lo[:, 3:] = np.minimum(seg[:, 0], seg[:, 1])
        self._w_hi[:, 3:] = np.maximum(seg[:, 0], seg[:, 1])
        if a_norms is None:
            norm_a = np.linalg.norm(A, ord=2, axis=(1, 2))
        else:
            norm_a = np.asarray(a_norms, dtype=float).reshape(self.P)
        bound = 3.0 + np.maximum(norm_a, 1.0)
        self._h_over_eps = 1.5 * self.step_scale / bound**2
        if not self.started:
            # Cold start: obstacle point at the mean of the facet feet, link point mid-segment.
            self.w[:, 3:] = seg.mean(axis=1)
            self.w[:, :3] = self.w[:, 3:]
            self.nu[:] = 0.0
            self.started = True

    @property
    def normal(self) -> NDArray[np.float64] | None:
        """The carried first plane normal per pair, (P, 3) (None before the first problem)."""
        return self._normal

    def reset(self) -> None:
        """Forget the carried state (next :meth:`set_problem` cold-starts)."""
        self.started = False
        self._normal = None
        self.network_time = 0.0

    def _arrays(
        self, idx: slice | NDArray[np.intp]
    ) -> tuple[
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.float64],
    ]:
        """``K, w_lo, w_hi, pi_lo, pi_hi`` of the pairs ``idx``."""
        return (
            self._K[idx],
            self._w_lo[idx],
            self._w_hi[idx],
            self._pi_lo[idx],
            self._pi_hi[idx],
        )

    def residual(self) -> NDArray[np.float64]:
        """KKT residual of (1) per pair: inf-norm of ``P_{W x Pi}((N - M) u) - N u``, shape (P,)."""
        r_w, r_nu = _residual_parts(self.w, self.nu, *self._arrays(slice(None)))
        return np.maximum(np.abs(r_w).max(axis=1), np.abs(r_nu).max(axis=1))

    def _require_problem(self) -> None:
        if not self.started:
            raise ParameterError("call GPNN.set_problem(...) before advancing the network")

    def advance(self, duration: float) -> CriticalPoints:
        """Tracking mode: integrate the network over ``duration`` seconds of network time."""
        self._require_problem()
        if not duration >= 0:
            raise ParameterError(f"duration must be >= 0, got {duration}")
        # Each pair its own stable step (pairs are independent; a many-faceted obstacle's
        # small step does not slow the others down).
        counts = np.ceil(duration / (self._h_over_eps * self.eps) - 1e-9).astype(int)
        for n_steps in np.unique(counts):
            if n_steps == 0:
                continue
            idx = np.flatnonzero(counts == n_steps)
            whole = len(idx) == self.P
            sel = slice(None) if whole else idx
            w, nu = (self.w, self.nu) if whole else (self.w[idx], self.nu[idx])
            c = np.full(len(idx), duration / n_steps / self.eps)
            _euler(w, nu, *self._arrays(sel), c, int(n_steps))
            if not whole:
                self.w[idx], self.nu[idx] = w, nu
        self.network_time += duration
        return self.output()

    def converge(self, tol: float = 1e-10, max_steps: int = 1_000_000, chunk: int = 500):
        """Converged mode: integrate until every pair's KKT residual is below ``tol`` [m].

        Only the pairs still above ``tol`` are stepped (each with its own stable step), so a few
        slow pairs do not hold up the batch.

        Returns:
            (CriticalPoints, steps): ``steps`` is the largest number of Euler steps any pair took.
            Pairs that did not reach ``tol`` within ``max_steps`` keep their residual in the output.
        """
        self._require_problem()
        steps = 0
        while steps < max_steps:
            todo = np.flatnonzero(self.residual() > tol)
            if todo.size == 0:
                break
            w, nu = self.w[todo], self.nu[todo]
            _euler(w, nu, *self._arrays(todo), self._h_over_eps[todo], chunk)
            self.w[todo], self.nu[todo] = w, nu
            steps += chunk
        return self.output(), steps

    def output(self) -> CriticalPoints:
        """The network's current O, C, |OC| and residual."""
        x, xt = self.w[:, :3].copy(), self.w[:, 3:].copy()
        return CriticalPoints(x, xt, np.linalg.norm(xt - x, axis=1), self.residual())


def _residual_parts(w, nu, K, w_lo, w_hi, pi_lo, pi_hi):
    """``P_{W x Pi}((N - M) u) - N u``, split into its w and nu parts."""
    x, xt = w[:, :3], w[:, 3:]
    Kw = np.einsum("pkj,pj->pk", K, w)
    qw = np.concatenate([x - xt, xt - x], axis=1)
    a = w - qw + np.einsum("pkj,pk->pj", K, nu)
    r_w = np.clip(a, w_lo, w_hi) - w
    r_nu = np.clip(Kw - nu, pi_lo, pi_hi) - Kw
    return r_w, r_nu


def _euler(w, nu, K, w_lo, w_hi, pi_lo, pi_hi, h_over_eps, n_steps):
    """``n_steps`` explicit Euler steps of (10), in place on ``w`` and ``nu`` (C or numpy)."""
    lib = kernels()
    if lib is None:
        _euler_numpy(w, nu, K, w_lo, w_hi, pi_lo, pi_hi, h_over_eps, n_steps)
        return
    args = [np.ascontiguousarray(a, dtype=float) for a in (K, w_lo, w_hi, pi_lo, pi_hi)]
    c = np.ascontiguousarray(h_over_eps, dtype=float)
    P, k = nu.shape
    lib.gpnn_euler(w, nu, *args, c, P, k, int(n_steps))


def _euler_numpy(w, nu, K, w_lo, w_hi, pi_lo, pi_hi, h_over_eps, n_steps):
    """The numpy reference of :func:`_euler`."""
    c = h_over_eps[:, None]
    for _ in range(n_steps):
        r_w, r_nu = _residual_parts(w, nu, K, w_lo, w_hi, pi_lo, pi_hi)
        # (M + N)^T = [[Q + I, K^T], [-K, I]]
        d = r_w[:, :3] - r_w[:, 3:]
        du_w = np.concatenate([d, -d], axis=1) + r_w + np.einsum("pkj,pk->pj", K, r_nu)
        du_nu = r_nu - np.einsum("pkj,pj->pk", K, r_w)
        w += c * du_w
        nu += c * du_nu
