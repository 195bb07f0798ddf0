"""What one tick of the controller returns (:class:`StepResult`)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

__all__ = ["StepResult"]


class StepResult(NamedTuple):
    """What one tick computed.

    Attributes:
        qdot: the joint velocity command, (n,) [rad/s].
        status: ``ok`` (the network's command, within ``config.idnn_tol`` of the exact
            solution of (8)), ``lagging`` (farther: the exact solution was sent),
            ``infeasible`` ((8) has no solution, certified by a Farkas vector: the safe
            fallback: escape rows and box kept, the task followed as closely as they allow) or
            ``unsafe`` (not even the escape rows could be kept).
        residual: the IDNN's largest KKT residual of problem (8) after its Euler steps.
        distance: the certified distance per (link, obstacle) pair the controller acted on,
            (pairs,) [m]: to a capsule piece's segment ``min(|OC|, distance_bound)``, to a
            hull piece's surface ``distance_bound`` (its network's points may lie outside
            pruned facets).
        obstacle_point, link_point: the critical points O and C per pair, (pairs, 3) [m].
        active_rows: escape rows in this tick's problem.
        blocked: a joint has not followed the command for ``config.blocked_time``.
        distance_bound: the GPNN's certified lower bound on each pair's distance [m].
        error: the network's distance from the exact command, inf-norm [rad/s] (NaN when
            (8) has no solution).
        infeasibility_margin: the Farkas certificate's margin when (8) is infeasible (NaN
            otherwise); :meth:`Controller.farkas` gives the vector.
        fallback_residual: on an infeasible tick, the KKT residual of the fallback's task
            stage (min |J v - rdot|^2 + 1e-6 |v|^2 under the escape rows and the box; NaN on
            other ticks and when even the rows and the box do not meet).
        self_distance: with ``config.self_collision``, the surface distance of each self pair
            (:attr:`Controller.self_pairs`), segment distance minus both radii, or a hull
            pair's certified distance [m] (empty otherwise).
        pair_radius: each pair's link radius, (pairs,) [m] (0 for a hull piece); see
            :attr:`clearance`.
    """

    qdot: NDArray[np.float64]
    status: str
    residual: float
    distance: NDArray[np.float64]
    obstacle_point: NDArray[np.float64]
    link_point: NDArray[np.float64]
    active_rows: int
    blocked: bool
    distance_bound: NDArray[np.float64]
    error: float
    infeasibility_margin: float
    self_distance: NDArray[np.float64] = np.zeros(0)
    fallback_residual: float = float("nan")
    pair_radius: NDArray[np.float64] = np.zeros(0)

    @property
    def clearance(self) -> NDArray[np.float64]:
        """``distance`` less each pair's link radius: the certified distance to the link
        piece's surface, what the thresholds apply to under ``distance = "surface"``, (pairs,)
        [m] (a hull piece has no radius: its ``distance``)."""
        return np.maximum(self.distance - self.pair_radius, 0.0)
