"""Critical points on exact spheres and capsules: problem (1) as a projection network with
closed-form projections (no facets, no approximation error).

A capsule is the set of points within ``r`` of its axis segment ``p + t v`` (``v`` unit,
``t in [-h, h]``); a sphere is a capsule with ``h = 0``.  With ``O = a + z`` and ``C = a + s u``
(:mod:`neuroavoid.reference.critical_points`), problem (1) is ``min f(w) = 1/2 |z - s u|^2``
over ``w = (z, s) in W = Capsule(p - a, v, h, r) x [0, |b - a|]``, a product of sets with
closed-form projections.  The network is

    eps dw/dt = -w + P_W(w - alpha grad f(w)),   alpha = 1/2 = 1 / lambda_max(Q),

(``grad f = Q w``, the polytope network's ``Q``), its equilibria the minimisers.  **Step:**
explicit Euler ``w += c (T(w) - w)``, ``c = h / eps <= step_scale <= 1``: ``T`` is 2/3-averaged
(a 1/2-averaged gradient step, since ``alpha <= 1 / L``, followed by a firmly nonexpansive
projection), so the relaxed iteration is Fejer-monotone and converges for every ``c`` in
(0, 3/2).  **Bound:** the closed-form segment-capsule distance, the truth whatever the
network's state.

This is the numpy reference of the compiled ``exact_pair`` (``neuroavoid/control/_core.c``);
it runs on numpy alone.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.errors import GeometryError, ParameterError
from neuroavoid.reference.critical_points import CriticalPoints, SegmentNetwork, check_network

__all__ = ["ExactGPNN", "capsule_project", "exact_distance"]

_F = NDArray[np.float64]


class ExactGPNN(SegmentNetwork):
    """A batch of projection networks for problem (1) on exact spheres and capsules, one per
    (link, obstacle) pair, with state carried between calls (module docstring).

    Args:
        n_pairs: number of pairs P.
        eps: the network's time scale epsilon, in [s].
        step_scale: Euler step as a fraction of ``eps`` (0 < s <= 1).
    """

    def __init__(self, n_pairs: int, eps: float = 1e-4, step_scale: float = 1.0) -> None:
        check_network(eps, step_scale)
        if n_pairs < 1:
            raise ParameterError(f"need n_pairs >= 1, got {n_pairs}")
        super().__init__(n_pairs, eps, step_scale)
        self._p = np.zeros((self.P, 3))  # capsule centre, world
        self._v = np.tile([0.0, 0.0, 1.0], (self.P, 1))
        self._h = np.zeros(self.P)
        self._r = np.zeros(self.P)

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
        self._set_segments(seg)  # cold start: both points mid-segment
        self._p[:], self._v[:] = centres, axes
        self._h[:] = np.broadcast_to(np.asarray(half_lengths, dtype=float), (self.P,))
        self._r[:] = np.broadcast_to(np.asarray(radii, dtype=float), (self.P,))
        self.started = True

    def _args(self, idx) -> tuple[_F, _F, _F, _F, _F, _F]:
        """``p - a, v, h, r, u, length`` of the pairs ``idx``."""
        return (self._p[idx] - self._a[idx], self._v[idx], self._h[idx], self._r[idx],
                self._u[idx], self._len[idx])  # fmt: skip

    def _stable_c(self, idx) -> NDArray[np.float64]:
        return np.full(len(idx), self.step_scale)

    def _run(self, idx, c, n_steps: int) -> None:
        w = self._state(idx)
        _exact_euler(w, *self._args(idx), c, n_steps)
        self._store(idx, w)

    def residual(self) -> NDArray[np.float64]:
        """Inf-norm of ``T(w) - w`` per pair, (P,) [m]."""
        return np.abs(_exact_parts(self._state(slice(None)), *self._args(slice(None)))).max(axis=1)

    def bound(self) -> NDArray[np.float64]:
        """The exact segment-obstacle distance per pair (closed form), (P,) [m]."""
        return exact_distance(self._a, self._u, self._len, self._p, self._v, self._h, self._r)

    def advance(self, duration: float, active: ArrayLike | None = None) -> CriticalPoints:
        """Tracking mode: ``duration`` seconds of network time for the pairs where ``active``."""
        self._require_problem()
        n_steps = int(np.ceil(duration / (self.step_scale * self.eps) - 1e-9))
        idx = np.arange(self.P) if active is None else np.flatnonzero(active)
        if n_steps > 0 and idx.size:
            self._run(idx, np.full(idx.size, duration / n_steps / self.eps), n_steps)
        self.network_time += duration
        return self.output()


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


def _exact_euler(w, p, v, h, r, u, length, c, n_steps):
    """``n_steps`` Euler steps of the exact-shape network in place on ``w`` (numpy)."""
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
