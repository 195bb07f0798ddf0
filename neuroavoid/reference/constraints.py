"""Escape constraints (6)-(7): one row of ``L`` and one bound ``b_i`` per (link, obstacle) pair.

Row ``i`` bounds the approach speed of critical point ``C_i`` towards obstacle point ``O_i``:

    (O_i - C_i)^T J_ci qdot <= b_i,    b_i = s(|OC_i|) max(0, -OC_i^T J_ci qdot_ref)

The paper's ``b_hat`` refers to ``qdot`` itself; ``reading`` chooses what ``qdot_ref`` is:

- ``"self"`` (a): ``qdot_ref`` is the decision variable.  ``x <= s max(0, x)`` then means ``x <= 0``
  for every ``s < 1``: no approach at all inside d2, i.e. a hard switch at d2.  Built as ``b = 0``.
- ``"measured"`` (b): the arm's joint velocity at this tick.  The allowed approach shrinks by ``s``
  per tick (control-rate dependent) and a link that stopped approaching cannot approach again.
- ``"nominal"`` (c, default): the unconstrained minimum-norm motion ``J_e^+ rdot_e``: not
  circular, independent of the control rate, smooth in d.

Options: ``normalise`` divides row and bound by ``|OC|`` (the same QP, a better-conditioned network:
the dual time constant of a row is ``eps / |L_i|^2``); ``obstacle_velocity`` (per pair, [m/s])
bounds the *relative* approach speed, ``-n^T J_c qdot <= b_hat - n^T v_O`` with ``n = OC / |OC|``.
Rows with ``|OC| >= d2`` (``s = 1``) are inactive (the bound is the reference approach speed);
``active_only`` drops them.  Pairs in contact (``|OC| = 0``) have no direction and are reported.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.control.smoothing import check_thresholds, smoothing
from neuroavoid.errors import ParameterError

__all__ = ["EscapeRows", "escape_rows", "hard_threshold_rows", "READINGS"]

Reading = Literal["self", "measured", "nominal"]
READINGS: tuple[str, ...] = ("self", "measured", "nominal")
_CONTACT = 1e-9  # [m]


class EscapeRows(NamedTuple):
    """``L qdot <= b`` and which pairs made it.

    Attributes:
        L: (k, n); b: (k,); pairs: indices of the pairs kept, (k,); contact: pairs at |OC| = 0.
    """

    L: NDArray[np.float64]
    b: NDArray[np.float64]
    pairs: NDArray[np.intp]
    contact: NDArray[np.intp]


def _geometry(O, C, Jc):
    O = np.asarray(O, dtype=float).reshape(-1, 3)
    C = np.asarray(C, dtype=float).reshape(-1, 3)
    Jc = np.asarray(Jc, dtype=float)
    if Jc.ndim != 3 or Jc.shape[:2] != (len(O), 3) or C.shape != O.shape:
        raise ParameterError(
            f"{O.shape=}, {C.shape=}, {Jc.shape=}: expected (p, 3), (p, 3), (p, 3, n)"
        )
    oc = C - O
    dist = np.linalg.norm(oc, axis=1)
    # Row (O - C)^T J_c: the approach speed of C towards O.
    rows = np.einsum("pj,pjn->pn", -oc, Jc)
    return oc, dist, rows


def escape_rows(
    O: ArrayLike,
    C: ArrayLike,
    Jc: ArrayLike,
    d1: float = 0.05,
    d2: float = 0.10,
    reading: Reading = "nominal",
    qdot_ref: ArrayLike | None = None,
    normalise: bool = True,
    obstacle_velocity: ArrayLike | None = None,
    active_only: bool = True,
    offset: ArrayLike | None = None,
    distance: ArrayLike | None = None,
) -> EscapeRows:
    """Build ``L, b`` of (7) with the smoothed bound of (5)-(6).

    Args:
        O, C: obstacle and critical points, (p, 3) [m].  Jc: Jacobians of the C_i, (p, 3, n).
        d1, d2: inner and outer safety thresholds [m].
        reading: how ``b_hat`` is read (module docstring).
        qdot_ref: (n,) joint velocity for the ``measured`` (the arm's) or ``nominal``
            (``J_e^+ rdot_e``) reading [rad/s].
        normalise: divide row and bound by |OC|.
        obstacle_velocity: (p, 3) velocity of each pair's obstacle [m/s], or None (paper).
        active_only: keep only rows with |OC| < d2.
        offset: (p,) subtracted from |OC| before the thresholds [m]: the link radius makes
            d1, d2 surface distances instead of the paper's segment distances.
        distance: (p,) the pair distances the thresholds apply to [m] (default |OC|): the
            GPNN's certified distance, never above |OC|.  Rows keep the direction of O - C.
    """
    check_thresholds(d1, d2)
    if reading not in READINGS:
        raise ParameterError(f"unknown reading {reading!r}; choose one of {READINGS}")
    oc, dist, rows = _geometry(O, C, Jc)
    n = rows.shape[1]
    contact = np.flatnonzero(dist < _CONTACT)
    keep = dist >= _CONTACT
    used = dist if distance is None else np.asarray(distance, dtype=float).reshape(dist.shape)
    gap = used if offset is None else np.maximum(used - np.asarray(offset, float), 0.0)
    if active_only:
        keep &= gap < d2
    s = smoothing(np.where(keep, gap, d2), d1, d2)
    v_rel = np.zeros_like(oc) if obstacle_velocity is None else np.asarray(obstacle_velocity, float)
    # Obstacle approach term: n^T v_O per unit |OC| -> OC^T v_O on the unnormalised row.
    obst_term = np.einsum("pj,pj->p", oc, v_rel.reshape(oc.shape))
    if reading == "self":
        b = np.where(s < 1.0, 0.0, np.inf)
    else:
        if qdot_ref is None:
            raise ParameterError(f"reading {reading!r} needs qdot_ref (n,) in [rad/s]")
        ref = np.asarray(qdot_ref, dtype=float)
        if ref.shape != (n,):
            raise ParameterError(f"{ref.shape=} but the Jacobians have n={n} columns")
        approach = rows @ ref + obst_term
        b = s * np.maximum(0.0, approach)
    b = b - obst_term
    scale = (
        np.where(keep, 1.0 / np.maximum(dist, _CONTACT), 1.0) if normalise else np.ones_like(dist)
    )
    idx = np.flatnonzero(keep & np.isfinite(b))
    return EscapeRows(rows[idx] * scale[idx, None], b[idx] * scale[idx], idx, contact)


def hard_threshold_rows(
    O: ArrayLike,
    C: ArrayLike,
    Jc: ArrayLike,
    threshold: float | ArrayLike = 0.10,
    c: float = 0.0,
    normalise: bool = True,
    distance: ArrayLike | None = None,
) -> EscapeRows:
    """Baseline of reference [3]: ``OC^T J_c qdot >= c`` only while ``|OC| < threshold``.

    Written as ``(O - C)^T J_c qdot <= -c``.  ``c`` [m^2/s] (or [m/s] when normalised) >= 0.
    ``distance``: as in :func:`escape_rows`.
    """
    threshold = np.asarray(threshold, dtype=float)
    if np.any(~(threshold > 0)) or not np.all(np.isfinite(threshold)):
        raise ParameterError(f"hard threshold must be a positive distance, got {threshold}")
    if not c >= 0:
        raise ParameterError(f"escape speed c must be >= 0, got {c}")
    oc, dist, rows = _geometry(O, C, Jc)
    contact = np.flatnonzero(dist < _CONTACT)
    used = dist if distance is None else np.asarray(distance, dtype=float).reshape(dist.shape)
    idx = np.flatnonzero((dist >= _CONTACT) & (used < threshold))
    scale = 1.0 / dist[idx] if normalise else np.ones(len(idx))
    return EscapeRows(rows[idx] * scale[:, None], np.full(len(idx), -c), idx, contact)
