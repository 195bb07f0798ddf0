"""Critical points by the general projection neural network (GPNN), problem (1), network (10).

For a link segment ``a b`` and a convex obstacle ``A x <= e`` (unit rows), problem (1) is the
closest pair of points.  The link point is written by its position along the segment,
``C = a + s u`` with ``u = (b - a) / |b - a|`` and ``s in [0, |b - a|]``, and the obstacle point
``O = a + z`` in coordinates shifted to ``a``:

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
whole steps fill a tracking interval), ``L = 3 + max(||A||_2, 1)`` a bound on ``||M + N||_2``.
The state carried from tick to tick is the obstacle point in the world and ``s``.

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

**Exact spheres and capsules.**  :class:`ExactGPNN` solves the same problem (1) on an exact
sphere or capsule, a projection network onto ``Capsule x [0, |b - a|]`` with closed-form
projections (no facets); its certified bound is the closed-form distance (:func:`exact_distance`).

This module is the numpy reference of the GPNN (and a converged mode for verification); the
controller runs the compiled steps of ``neuroavoid/control/_core.c``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.errors import GeometryError, ParameterError
from neuroavoid.reference.backend import kernels

__all__ = [
    "CriticalPointProblem",
    "CriticalPoints",
    "GPNN",
    "ExactGPNN",
    "segment_frame",
    "build_problem",
    "capsule_project",
    "exact_distance",
]

_MIN_SEGMENT = 1e-9  # [m]
_F = NDArray[np.float64]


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


class CriticalPoints(NamedTuple):
    """GPNN output per pair.

    Attributes:
        obstacle_point: O, shape (P, 3), in [m].
        critical_point: C, on the link segment, shape (P, 3), in [m].
        distance: the distance the controller uses, ``min(|OC|, bound)``, shape (P,), in [m].
        residual: KKT residual of (1), inf-norm, shape (P,), in [m].
        bound: certified lower bound on the true segment-obstacle distance, (P,), in [m].
    """

    obstacle_point: NDArray[np.float64]
    critical_point: NDArray[np.float64]
    distance: NDArray[np.float64]
    residual: NDArray[np.float64]
    bound: NDArray[np.float64]


def segment_frame(p1: ArrayLike, p2: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Unit directions (P, 3) and lengths (P,) of segments ``p1 p2`` ((P, 3) or (3,)).

    Raises:
        GeometryError: a segment of zero length or with NaN ends.
    """
    p1 = np.atleast_2d(np.asarray(p1, dtype=float))
    p2 = np.atleast_2d(np.asarray(p2, dtype=float))
    delta = p2 - p1
    length = np.linalg.norm(delta, axis=1)
    if not (np.all(np.isfinite(length)) and np.all(np.isfinite(p1))):
        raise GeometryError("link segment ends contain NaN or infinite coordinates")
    if np.any(length < _MIN_SEGMENT):
        bad = np.flatnonzero(length < _MIN_SEGMENT).tolist()
        raise GeometryError(
            f"link segments {bad} have zero length; a link needs two distinct end points"
        )
    return delta / length[:, None], length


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


class _SegmentNetwork:
    """What the polytope and exact-shape networks share: the state's obstacle point ``x``,
    the link point ``a + s u``, and their output."""

    x: NDArray[np.float64]
    s: NDArray[np.float64]
    _a: NDArray[np.float64]
    _u: NDArray[np.float64]

    def residual(self) -> NDArray[np.float64]:
        raise NotImplementedError

    def bound(self) -> NDArray[np.float64]:
        raise NotImplementedError

    def output(self) -> CriticalPoints:
        """The network's current O, C, distance ``min(|OC|, bound)`` (certified), residual
        and bound."""
        x = self.x.copy()
        xt = self._a + self.s[:, None] * self._u
        bound = self.bound()
        dist = np.minimum(np.linalg.norm(xt - x, axis=1), bound)
        return CriticalPoints(x, xt, dist, self.residual(), bound)


class GPNN(_SegmentNetwork):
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
        self.x = np.zeros((self.P, 3))  # obstacle point, world
        self.s = np.zeros(self.P)  # link point's position along the segment [m]
        self.nu = np.zeros((self.P, self.q))
        self._A = np.zeros((self.P, self.q, 3))
        self._e = np.ones((self.P, self.q))  # shifted offsets e - A a
        self._a = np.zeros((self.P, 3))
        self._u = np.zeros((self.P, 3))
        self._len = np.ones(self.P)
        self._h_over_eps = np.zeros(self.P)
        self._vertices: NDArray[np.float64] | None = None
        self.network_time = 0.0
        self.started = False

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
        u, length = segment_frame(seg[:, 0], seg[:, 1])
        self._vertices = None if vertices is None else np.asarray(vertices, dtype=float)
        self._A[:] = A
        self._a[:] = seg[:, 0]
        self._u[:], self._len[:] = u, length
        self._e[:] = e - np.einsum("pqj,pj->pq", A, seg[:, 0])
        if a_norms is None:
            norm_a = np.linalg.norm(A, ord=2, axis=(1, 2))
        else:
            norm_a = np.asarray(a_norms, dtype=float).reshape(self.P)
        bound = 3.0 + np.maximum(norm_a, 1.0)
        self._h_over_eps = 1.5 * self.step_scale / bound**2
        if not self.started:
            # Cold start: both points mid-segment, multipliers zero.
            self.s[:] = 0.5 * length
            self.x[:] = seg[:, 0] + 0.5 * length[:, None] * u
            self.nu[:] = 0.0
            self.started = True

    def reset(self) -> None:
        """Forget the carried state (next :meth:`set_problem` cold-starts)."""
        self.started = False
        self.network_time = 0.0

    def _state(self, idx: slice | NDArray[np.intp]) -> NDArray[np.float64]:
        """``w = (z, s)`` of the pairs ``idx`` in their shifted frames."""
        return np.concatenate([self.x[idx] - self._a[idx], self.s[idx, None]], axis=1)

    def _store(self, idx: slice | NDArray[np.intp], w: NDArray[np.float64], nu) -> None:
        self.x[idx] = w[:, :3] + self._a[idx]
        self.s[idx] = w[:, 3]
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

    def _require_problem(self) -> None:
        if not self.started:
            raise ParameterError("call GPNN.set_problem(...) before advancing the network")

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
            w, nu = self._state(idx), self.nu[idx].copy()
            c = np.full(len(idx), duration / n_steps / self.eps)
            A, e, u, length = self._problem(idx)
            _euler(w, nu, A, e, u, length, c, int(n_steps))
            self._store(idx, w, nu)
        self.network_time += duration
        return self.output()

    def converge(self, tol: float = 1e-10, max_steps: int = 1_000_000, chunk: int = 500):
        """Converged mode: integrate until every pair's KKT residual is below ``tol`` [m].

        Only the pairs still above ``tol`` are stepped (each with its own stable step), so a few
        slow pairs do not hold up the batch.

        Returns:
            (CriticalPoints, steps): ``steps`` is the largest number of Euler steps any pair took.
            Pairs that did not reach ``tol`` within ``max_steps`` keep their residual (and their
            certified bound) in the output.
        """
        self._require_problem()
        steps = 0
        while steps < max_steps:
            todo = np.flatnonzero(self.residual() > tol)
            if todo.size == 0:
                break
            w, nu = self._state(todo), self.nu[todo].copy()
            A, e, u, length = self._problem(todo)
            _euler(w, nu, A, e, u, length, self._h_over_eps[todo], chunk)
            self._store(todo, w, nu)
            steps += chunk
        return self.output(), steps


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


def _euler(w, nu, A, e, u, length, h_over_eps, n_steps):
    """``n_steps`` explicit Euler steps of (10), in place on ``w`` and ``nu`` (C or numpy)."""
    lib = kernels()
    if lib is None:
        _euler_numpy(w, nu, A, e, u, length, h_over_eps, n_steps)
        return
    c = np.ascontiguousarray(h_over_eps, dtype=float)
    lib.gpnn_euler(w, nu, A, e, u, length, c, int(n_steps))


def _euler_numpy(w, nu, A, e, u, length, h_over_eps, n_steps):
    """The numpy reference of :func:`_euler`."""
    c = h_over_eps[:, None]
    for _ in range(n_steps):
        r_w, r_nu = _residual_parts(w, nu, A, e, u, length)
        # (M + N)^T = [[Q + I, K^T], [-K, I]], Q = [[I, -u], [-u^T, 1]]
        ur = np.einsum("pj,pj->p", u, r_w[:, :3])
        du_z = 2.0 * r_w[:, :3] - u * r_w[:, 3:] + np.einsum("pqj,pq->pj", A, r_nu)
        du_s = 2.0 * r_w[:, 3] - ur
        du_nu = r_nu - np.einsum("pqj,pj->pq", A, r_w[:, :3])
        w[:, :3] += c * du_z
        w[:, 3] += c[:, 0] * du_s
        nu += c * du_nu


# -- exact spheres and capsules ----------------------------------------------------------------


class ExactGPNN(_SegmentNetwork):
    """A batch of projection networks for problem (1) on exact spheres and capsules, one per
    (link, obstacle) pair, with state carried between calls (the numpy reference of the
    compiled ``exact_pair``).

    A capsule is the set of points within ``r`` of its axis segment ``p + t v`` (``v`` unit,
    ``t in [-h, h]``); a sphere is a capsule with ``h = 0``.  With ``O = a + z`` and
    ``C = a + s u`` as for polytopes, problem (1) is ``min f(w) = 1/2 |z - s u|^2`` over
    ``w = (z, s) in W = Capsule(p - a, v, h, r) x [0, |b - a|]``, a product of sets with
    closed-form projections (no facets, no approximation error).  The network is

        eps dw/dt = -w + P_W(w - alpha grad f(w)),   alpha = 1/2 = 1 / lambda_max(Q),

    (``grad f = Q w``, the polytope network's ``Q``), its equilibria the minimisers.  **Step:**
    explicit Euler ``w += c (T(w) - w)``, ``c = h / eps <= step_scale <= 1``: ``T`` is
    2/3-averaged (a 1/2-averaged gradient step, since ``alpha <= 1 / L``, followed by a firmly
    nonexpansive projection), so the relaxed iteration is Fejer-monotone and converges for every
    ``c`` in (0, 3/2).  **Bound:** the closed-form segment-capsule distance, the truth whatever
    the network's state.

    Args:
        n_pairs: number of pairs P.
        eps: the network's time scale epsilon, in [s].
        step_scale: Euler step as a fraction of ``eps`` (0 < s <= 1).
    """

    def __init__(self, n_pairs: int, eps: float = 1e-4, step_scale: float = 1.0) -> None:
        if not eps > 0:
            raise ParameterError(f"GPNN eps must be > 0 (paper: 1e-4), got {eps}")
        if not 0 < step_scale <= 1:
            raise ParameterError(f"step_scale must be in (0, 1], got {step_scale}")
        if n_pairs < 1:
            raise ParameterError(f"need n_pairs >= 1, got {n_pairs}")
        self.eps, self.step_scale, self.P = float(eps), float(step_scale), int(n_pairs)
        self.x = np.zeros((self.P, 3))  # obstacle point, world
        self.s = np.zeros(self.P)
        self._a = np.zeros((self.P, 3))
        self._u = np.zeros((self.P, 3))
        self._len = np.ones(self.P)
        self._p = np.zeros((self.P, 3))  # capsule centre, world
        self._v = np.tile([0.0, 0.0, 1.0], (self.P, 1))
        self._h = np.zeros(self.P)
        self._r = np.zeros(self.P)
        self.network_time = 0.0
        self.started = False

    def set_problem(self, centres, axes, half_lengths, radii, segments) -> None:
        """This tick's problems: capsule centres (P, 3), unit axes (P, 3), half lengths (P,)
        (0: a sphere), radii (P,) [m] and link segments (P, 2, 3)."""
        seg = np.asarray(segments, dtype=float)
        centres = np.asarray(centres, dtype=float)
        axes = np.asarray(axes, dtype=float)
        if seg.shape != (self.P, 2, 3) or centres.shape != (self.P, 3) or axes.shape != (
            self.P, 3
        ):  # fmt: skip
            raise ParameterError(
                f"{centres.shape=}, {axes.shape=}, {seg.shape=} but the network has "
                f"P={self.P}: expected (P, 3), (P, 3), (P, 2, 3)"
            )
        if not (np.all(np.isfinite(centres)) and np.all(np.isfinite(axes))):
            raise GeometryError("obstacle centres or axes contain NaN or infinite entries")
        u, length = segment_frame(seg[:, 0], seg[:, 1])
        self._a[:], self._u[:], self._len[:] = seg[:, 0], u, length
        self._p[:], self._v[:] = centres, axes
        self._h[:] = np.broadcast_to(np.asarray(half_lengths, dtype=float), (self.P,))
        self._r[:] = np.broadcast_to(np.asarray(radii, dtype=float), (self.P,))
        if not self.started:
            self.s[:] = 0.5 * length
            self.x[:] = seg[:, 0] + 0.5 * length[:, None] * u
            self.started = True

    def reset(self) -> None:
        """Forget the carried state (next :meth:`set_problem` cold-starts)."""
        self.started = False
        self.network_time = 0.0

    def _args(self, idx) -> tuple[_F, _F, _F, _F, _F, _F]:
        """``p - a, v, h, r, u, length`` of the pairs ``idx``."""
        return (self._p[idx] - self._a[idx], self._v[idx], self._h[idx], self._r[idx],
                self._u[idx], self._len[idx])  # fmt: skip

    def _state(self, idx) -> NDArray[np.float64]:
        return np.concatenate([self.x[idx] - self._a[idx], self.s[idx, None]], axis=1)

    def _run(self, idx, c, n_steps: int) -> None:
        w = self._state(idx)
        _exact_euler(w, self._a[idx], *self._args(idx), c, n_steps)
        self.x[idx] = w[:, :3] + self._a[idx]
        self.s[idx] = w[:, 3]

    def residual(self) -> NDArray[np.float64]:
        """Inf-norm of ``T(w) - w`` per pair, (P,) [m]."""
        return np.abs(_exact_parts(self._state(slice(None)), *self._args(slice(None)))).max(axis=1)

    def bound(self) -> NDArray[np.float64]:
        """The exact segment-obstacle distance per pair (closed form), (P,) [m]."""
        return exact_distance(self._a, self._u, self._len, self._p, self._v, self._h, self._r)

    def advance(self, duration: float, active: ArrayLike | None = None) -> CriticalPoints:
        """Tracking mode: ``duration`` seconds of network time for the pairs where ``active``."""
        if not self.started:
            raise ParameterError("call ExactGPNN.set_problem(...) before advancing the network")
        n_steps = int(np.ceil(duration / (self.step_scale * self.eps) - 1e-9))
        idx = np.arange(self.P) if active is None else np.flatnonzero(active)
        if n_steps > 0 and idx.size:
            self._run(idx, np.full(idx.size, duration / n_steps / self.eps), n_steps)
        self.network_time += duration
        return self.output()

    def converge(self, tol: float = 1e-10, max_steps: int = 1_000_000, chunk: int = 500):
        """Converged mode: step (``c = step_scale``) the pairs whose residual is above ``tol``.

        Returns:
            (CriticalPoints, steps), as :meth:`GPNN.converge`.
        """
        if not self.started:
            raise ParameterError("call ExactGPNN.set_problem(...) before advancing the network")
        steps = 0
        while steps < max_steps:
            todo = np.flatnonzero(self.residual() > tol)
            if todo.size == 0:
                break
            self._run(todo, np.full(todo.size, self.step_scale), chunk)
            steps += chunk
        return self.output(), steps


def capsule_project(x, p, v, h, r) -> NDArray[np.float64]:
    """Euclidean projection of points x (P, 3) onto capsules (centre p, unit axis v, half
    length h, radius r; h = 0: a sphere)."""
    d = x - p
    t = np.clip(np.einsum("pj,pj->p", d, v), -h, h)
    e = d - t[:, None] * v
    n = np.linalg.norm(e, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(n > r, r / n, 1.0)
    return p + t[:, None] * v + k[:, None] * e


def _exact_parts(w, p, v, h, r, u, length):
    """``T(w) - w`` (shifted frame), (P, 4)."""
    z, s = w[:, :3], w[:, 3]
    pz = capsule_project(0.5 * (z + s[:, None] * u), p, v, h, r)
    ps = np.clip(0.5 * (s + np.einsum("pj,pj->p", u, z)), 0.0, length)
    return np.concatenate([pz - z, (ps - s)[:, None]], axis=1)


def _exact_euler(w, a, p, v, h, r, u, length, c, n_steps):
    """``n_steps`` Euler steps of the exact-shape network in place on ``w`` (C or numpy)."""
    lib = kernels()
    if lib is None:
        _exact_euler_numpy(w, p, v, h, r, u, length, c, n_steps)
        return
    lib.exact_euler(w, a, p, v, h, r, u, length, c, n_steps)


def _exact_euler_numpy(w, p, v, h, r, u, length, c, n_steps):
    """The numpy reference of :func:`_exact_euler`."""
    c = np.asarray(c, dtype=float)[:, None]
    for _ in range(n_steps):
        w += c * _exact_parts(w, p, v, h, r, u, length)


def _point_segment_sq(x, q, d):
    dd = np.einsum("pj,pj->p", d, d)
    xq = x - q
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dd > 0, np.clip(np.einsum("pj,pj->p", xq, d) / dd, 0.0, 1.0), 0.0)
    e = xq - t[:, None] * d
    return np.einsum("pj,pj->p", e, e)


def exact_distance(a, u, length, p, v, h, r) -> NDArray[np.float64]:
    """Distance from the segments ``a + s u`` (s in [0, length]) to capsules (centre p, unit
    axis v, half length h, radius r), (P,) [m]: the stationary pair of the two lines clamped to
    the segments (Ericson's closest points of two segments) and the four end-to-segment
    distances, the smallest, minus r (0 when they meet)."""
    d1 = length[:, None] * u
    p2 = p - h[:, None] * v
    d2 = 2.0 * h[:, None] * v
    rr = a - p2
    A = np.einsum("pj,pj->p", d1, d1)
    E = np.einsum("pj,pj->p", d2, d2)
    F = np.einsum("pj,pj->p", d2, rr)
    Cc = np.einsum("pj,pj->p", d1, rr)
    B = np.einsum("pj,pj->p", d1, d2)
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = A * E - B * B
        s = np.where(denom > 0, np.clip((B * F - Cc * E) / denom, 0.0, 1.0), 0.0)
        t = np.where(E > 0, (B * s + F) / E, 0.0)
        low, high = t < 0, t > 1
        s = np.where(low, np.clip(-Cc / A, 0.0, 1.0), s)
        s = np.where(high, np.clip((B - Cc) / A, 0.0, 1.0), s)
        t = np.clip(t, 0.0, 1.0)
        s = np.where(E > 0, s, np.clip(-Cc / A, 0.0, 1.0))
    g = rr + s[:, None] * d1 - t[:, None] * d2
    best = np.einsum("pj,pj->p", g, g)
    for x, q, d in ((a, p2, d2), (a + d1, p2, d2), (p2, a, d1), (p2 + d2, a, d1)):
        best = np.minimum(best, _point_segment_sq(x, q, d))
    return np.maximum(np.sqrt(best) - r, 0.0)
