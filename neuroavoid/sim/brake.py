"""Do the escape rows act early enough for the acceleration limit?  The rule, and its check on a
full log.

With ``max_joint_accel`` every joint's command moves at most ``a_max T`` from the last one, so a
row ``L qdot <= b`` of tick k+1 can be met from tick k's command only where it is within reach
of that window::

    L qdot_k - a_max T ||L||_1 <= b                                   (reach)

The smooth bound of (5)-(8) lets a pair close at ``s(g) u`` (``u``: its closing speed under the
reference velocity, with the obstacle's own).  Following it while the distance ``g`` falls
through the band asks for a deceleration of the closing speed of ``u^2 s(g) s'(g)``, largest a
third of the way into the band from d2 (``(g - d1)/(d2 - d1) = 2/3``)::

    u^2 max s s' = (3 sqrt(3) pi / 16) u^2 / (d2 - d1)  ~=  1.02 u^2 / (d2 - d1)

and the window gives at most ``a_max ||l||_1``, ``l`` the pair's row normalised by ``|OC|`` (its
closing speed per unit of joint velocity: the pair's lever).  So, as an estimate for one pair
alone (the velocity box's clipping and rows competing for the same joints left out; the reach
test is the exact check), the rows act early enough for a pair where::

    1.02 u^2 / (d2 - d1) <= a_max ||l||_1,   i.e.   u <= band_speed(a_max, ||l||_1, d1, d2)

Where a pair breaks the rule the window may not follow its ramp: a row out of reach makes the
tick ``unsafe`` (the least violation is sent).  With the defaults (50 rad/s^2, a band of
50 mm) a pair closing at 0.1 m/s needs a lever of 4 mm: only points next to the first joint's
axis, which no joint moves away, have less.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["MET", "RAMP_DECELERATION", "band_speed", "ramp_deceleration", "rows_within_reach"]

#: [row units] a row violated by at most this much counts as met, as the controller counts it
#: (neuroavoid/control/_idnn.c: a tick is ``unsafe`` where its command violates a row by more).
MET = 1e-6

#: max over the band of s(x) s'(x) (d2 - d1), at x = 2/3: the deceleration the smooth bound
#: asks of a pair closing at u is at most RAMP_DECELERATION u^2 / (d2 - d1).
RAMP_DECELERATION = 3.0 * math.sqrt(3.0) * math.pi / 16.0


def ramp_deceleration(u: float, d1: float, d2: float) -> float:
    """[m/s^2] the largest deceleration of the closing speed the smooth bound asks of a pair
    closing at ``u`` [m/s] through the band (d1, d2) [m]."""
    return RAMP_DECELERATION * u * u / (d2 - d1)


def band_speed(a_max: float, lever: float, d1: float, d2: float) -> float:
    """[m/s] the fastest closing speed whose ramp the acceleration window can follow, for a pair
    of lever ``lever`` = ||l||_1 [m/rad] under ``a_max`` [rad/s^2]."""
    return math.sqrt(a_max * lever * (d2 - d1) / RAMP_DECELERATION)


def rows_within_reach(log: dict[str, Any], a_dt: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
    """For every escape row of a full log (``run(..., log="full")``) at tick k+1, its reach
    margin ``b - (L qdot_k - sum_j a_dt_j |L_j|)`` (row units; below ``-MET``: out of reach of
    the window around tick k's command ``qdot_cmd``), with ``a_dt = max_joint_accel *
    control_period`` (a number, or one per joint).
    Returns (tick k+1, margin, ||L||_1), one entry per row."""
    L, b, cmd = log["L"], log["b"], log["qdot_cmd"]
    active = np.isfinite(b[1:])
    ticks, rows = np.nonzero(active)
    rows_l = L[1:][ticks, rows]
    size = np.abs(rows_l)
    lever = size.sum(axis=1)
    a = np.broadcast_to(np.asarray(a_dt, dtype=float), (L.shape[-1],))
    # a_dt = inf (no limit): a joint the row does not use adds nothing, a zero row stays
    reach = np.where(size > 0, size * a, 0.0).sum(axis=1)
    nearest = np.einsum("ij,ij->i", rows_l, cmd[:-1][ticks]) - reach
    return ticks + 1, b[1:][ticks, rows] - nearest, lever
