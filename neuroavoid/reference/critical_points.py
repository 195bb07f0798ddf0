"""What the two critical-point networks share: problem (1) on the segment parameter, the output
and the state carried between ticks.

For a link segment ``a b`` and a convex obstacle, problem (1) is the closest pair of points.
The link point is written by its position along the segment, ``C = a + s u`` with
``u = (b - a) / |b - a|`` and ``s in [0, |b - a|]``, and the obstacle point ``O = a + z`` in
coordinates shifted to ``a``; the network's state is ``w = (z, s)`` (and, for polytopes, the
multipliers).  The polytope network is :mod:`neuroavoid.reference.gpnn`, the exact sphere and
capsule network :mod:`neuroavoid.reference.exact`; both carry the obstacle point in the world
and ``s`` from tick to tick and report :class:`CriticalPoints`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.errors import GeometryError, ParameterError

__all__ = ["CriticalPoints", "segment_frame"]

_MIN_SEGMENT = 1e-9  # [m]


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


def check_network(eps: float, step_scale: float) -> None:
    """The time scale and step fraction every network takes (raises ParameterError)."""
    if not eps > 0:
        raise ParameterError(f"GPNN eps must be > 0 (paper: 1e-4), got {eps}")
    if not 0 < step_scale <= 1:
        raise ParameterError(f"step_scale must be in (0, 1], got {step_scale}")


class SegmentNetwork:
    """A batch of P pair networks: the state's obstacle point ``x`` (world) and ``s``, the link
    segments ``a + s u``, and the output.  Subclasses add their obstacles, :meth:`residual` and
    :meth:`bound` (call :func:`check_network` before this constructor)."""

    def __init__(self, n_pairs: int, eps: float, step_scale: float) -> None:
        self.eps, self.step_scale, self.P = float(eps), float(step_scale), int(n_pairs)
        self.x = np.zeros((self.P, 3))  # obstacle point, world
        self.s = np.zeros(self.P)  # link point's position along the segment [m]
        self._a = np.zeros((self.P, 3))
        self._u = np.zeros((self.P, 3))
        self._len = np.ones(self.P)
        self.network_time = 0.0
        self.started = False

    def _set_segments(self, seg: NDArray[np.float64]) -> None:
        """Store the segments (P, 2, 3); on a cold start put both points mid-segment."""
        u, length = segment_frame(seg[:, 0], seg[:, 1])
        self._a[:], self._u[:], self._len[:] = seg[:, 0], u, length
        if not self.started:
            self.s[:] = 0.5 * length
            self.x[:] = seg[:, 0] + 0.5 * length[:, None] * u

    def reset(self) -> None:
        """Forget the carried state (next ``set_problem`` cold-starts)."""
        self.started = False
        self.network_time = 0.0

    def _require_problem(self) -> None:
        if not self.started:
            raise ParameterError(
                f"call {type(self).__name__}.set_problem(...) before advancing the network"
            )

    def _state(self, idx: slice | NDArray[np.intp]) -> NDArray[np.float64]:
        """``w = (z, s)`` of the pairs ``idx`` in their shifted frames."""
        return np.concatenate([self.x[idx] - self._a[idx], self.s[idx, None]], axis=1)

    def _store(self, idx: slice | NDArray[np.intp], w: NDArray[np.float64]) -> None:
        self.x[idx] = w[:, :3] + self._a[idx]
        self.s[idx] = w[:, 3]

    def residual(self) -> NDArray[np.float64]:
        raise NotImplementedError

    def bound(self) -> NDArray[np.float64]:
        raise NotImplementedError

    def _run(self, idx: NDArray[np.intp], c: NDArray[np.float64], n_steps: int) -> None:
        """``n_steps`` Euler steps of ``h / eps = c`` (per pair) for the pairs ``idx``."""
        raise NotImplementedError

    def _stable_c(self, idx: NDArray[np.intp]) -> NDArray[np.float64]:
        """Each pair's stable step ``h / eps`` (the converged mode's step)."""
        raise NotImplementedError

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
            self._run(todo, self._stable_c(todo), chunk)
            steps += chunk
        return self.output(), steps

    def output(self) -> CriticalPoints:
        """The network's current O, C, distance ``min(|OC|, bound)`` (certified), residual
        and bound."""
        x = self.x.copy()
        xt = self._a + self.s[:, None] * self._u
        bound = self.bound()
        dist = np.minimum(np.linalg.norm(xt - x, axis=1), bound)
        return CriticalPoints(x, xt, dist, self.residual(), bound)
