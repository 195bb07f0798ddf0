"""The run log, declared once: :data:`LOG_FIELDS`, one row per per-tick array.

Every loop fills the same arrays (the compiled one through the ``log_*`` pointers of
``neuroavoid/control/_run.c``'s run structure, the tests' reference loop from Python); a run's
:attr:`RunResult.log <neuroavoid.sim.runner.RunResult>` is the dict of these arrays, cut to the
ticks done, in this order (``log.npz`` keeps it).  :data:`LOG_KEYS`, :data:`LOG_FULL_KEYS` and
:func:`new_log` are derived from the table, and at import the C structure's ``log_*`` fields
are checked against it, name and element type each.

A field's ``shape`` is its shape per tick (after the leading tick axis), in the run's sizes:

- ``n`` joints, ``p`` links, ``n_obst`` obstacles, ``m_task`` task rows (3, or 6 with
  orientation);
- ``P = p n_obst`` (link, obstacle) pairs, pair ``i n_obst + o`` of link ``i`` and obstacle
  ``o``; ``self_pairs`` the self pairs whose distance is logged, ``self_rows`` those that can
  give a row; ``R = P + self_rows`` the most escape rows a tick can have;
- a size may be a sum, ``"m_task + R + 2*n"``.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from neuroavoid.control import core

__all__ = ["Field", "LOG_FIELDS", "LOG_KEYS", "LOG_FULL_KEYS", "log_sizes", "new_log"]


class Field(NamedTuple):
    """One per-tick array of the run log."""

    name: str
    dtype: type[np.generic]
    shape: tuple[str | int, ...]  # per tick, in the sizes of log_sizes (a str may be a sum)
    fill: float  # the value before a loop writes it (and where it writes nothing)
    unit: str
    doc: str
    full: bool = False  # only in log="full"


_F, _I, _U = np.float64, np.int64, np.uint8
_NAN, _INF = float("nan"), float("inf")

#: The run log, in its order: every run's arrays, then those of ``log="full"``.
LOG_FIELDS: tuple[Field, ...] = (
    Field("t", _F, (), 0, "s", "time of the tick (tick * control_period)"),
    Field("q", _F, ("n",), 0, "rad (m: slide)", "joint positions the tick read"),
    Field("qdot_cmd", _F, ("n",), 0, "rad/s", "the commanded joint velocities"),
    Field("qdot", _F, ("n",), 0, "rad/s", "measured joint velocities at the tick"),
    Field("r_des", _F, (3,), 0, "m", "desired end-effector position"),
    Field("r", _F, (3,), 0, "m", "end-effector position"),
    Field("rdot_des", _F, (3,), 0, "m/s", "desired end-effector velocity"),
    Field("rdot", _F, (3,), 0, "m/s", "end-effector velocity, J qdot"),
    Field("orientation_error", _F, (), 0, "rad", "angle from the desired orientation"),
    Field("obstacle_pos", _F, ("n_obst", 3), 0, "m", "obstacle positions (scripted paths)"),
    Field("gpnn_distance", _F, ("p", "n_obst"), _NAN, "m",
          "|OC| of the pair's network (NaN: paused by the broad phase)"),
    Field("gpnn_residual", _F, ("p", "n_obst"), _NAN, "m",
          "the pair network's residual after the tick's steps (NaN: paused)"),
    Field("gpnn_bound", _F, ("p", "n_obst"), _NAN, "m",
          "certified lower bound on the pair's distance"),
    Field("segment_distance", _F, ("p", "n_obst"), 0, "m",
          "ground truth: obstacle to link segment (mj_geomDistance to the probe + radius); "
          "exact within the truth's near range, where the pair's network ran and for the "
          "link's nearest obstacle, elsewhere a lower bound (loop.truth_near)"),
    Field("clearance", _F, ("p", "n_obst"), 0, "m",
          "ground truth: obstacle to the link's collision geoms (negative: penetration); "
          "exact where segment_distance is, elsewhere a lower bound"),
    Field("contacts", _I, (), 0, "count",
          "the most penetrating (arm geom, obstacle) pairs at a physics step of the tick"),
    Field("contact_geom", _I, (), -1, "geom id", "an arm geom of those contacts (-1: none)"),
    Field("contact_steps", _I, (), 0, "count", "physics steps of the tick with a contact"),
    Field("swept_steps", _I, (), 0, "count",
          "physics steps where a fast obstacle may have passed through a geom unseen"),
    Field("objective", _F, (), 0, "(rad/s)^2", "1/2 |qdot_cmd|^2"),
    Field("idnn_residual", _F, (), 0, "mixed", "the IDNN's KKT residual of (8)"),
    Field("idnn_error", _F, (), _NAN, "rad/s",
          "|v_network - v*|_inf against the exact QP (NaN: (8) has no solution)"),
    Field("infeasibility_margin", _F, (), _NAN, "mixed",
          "the Farkas certificate's margin (NaN unless certified infeasible)"),
    Field("status", _I, (), 0, "code",
          "the tick's status (neuroavoid.control.modes.StatusCode: 0 ok, 1 lagging, "
          "2 infeasible, 3 unsafe)"),
    Field("blocked", _U, (), 0, "flag", "a joint has not followed the command"),
    Field("active_rows", _I, (), 0, "count", "escape rows of the tick"),
    Field("tick_s", _F, (), 0, "s", "wall time of the tick"),
    Field("physics_s", _F, (), 0, "s", "wall time of the tick's physics steps"),
    Field("truth_s", _F, (), 0, "s", "wall time of the ground truth and contact scans"),
    Field("self_distance", _F, ("self_pairs",), _INF, "m",
          "ground truth: smallest signed distance of the self pair's collision geoms, capped "
          "at loop.SELF_TRUTH_CAP"),
    # log="full": what an outsider needs to rebuild and re-solve problem (8).
    Field("J", _F, ("m_task", "n"), 0, "m/rad (rad/rad)", "end-effector Jacobian", True),
    Field("rdot_cmd", _F, ("m_task",), 0, "m/s (rad/s)",
          "the commanded task velocity rdot_d + K (r_d - r)", True),
    Field("L", _F, ("R", "n"), 0, "row units", "escape rows (0 beyond the tick's rows)", True),
    Field("b", _F, ("R",), _NAN, "row units", "their bounds (NaN beyond)", True),
    Field("row_pair", _I, ("R",), -1, "index",
          "each row's pair: < P a (link, obstacle) pair, P + k self pair k (-1 beyond)", True),
    Field("lo", _F, ("n",), 0, "rad/s", "velocity box, lower", True),
    Field("hi", _F, ("n",), 0, "rad/s", "velocity box, upper", True),
    Field("O", _F, ("P", 3), 0, "m", "the pairs' obstacle points", True),
    Field("C", _F, ("P", 3), 0, "m", "the pairs' link points", True),
    Field("point_vel", _F, ("P", 3), 0, "m/s", "the obstacle points' velocities", True),
    Field("farkas", _F, ("m_task + R + 2*n",), _NAN, "mixed",
          "on infeasible ticks, the Farkas vector over [J, L, v <= hi, -v <= -lo] (NaN "
          "otherwise)", True),
    Field("self_points", _F, ("self_rows", 6), 0, "m",
          "per self pair with rows, its closest points (a, b): on the two segments, or a hull "
          "pair's network points on the two pieces", True),
    Field("self_surface", _F, ("self_rows",), 0, "m",
          "per self pair with rows, the surface distance its row used: the segment distance "
          "less both radii, or a hull pair's certified bound", True),
)  # fmt: skip

#: Per-tick arrays of every run's log.
LOG_KEYS = tuple(f.name for f in LOG_FIELDS if not f.full)
#: Per-tick arrays that ``log="full"`` adds.
LOG_FULL_KEYS = tuple(f.name for f in LOG_FIELDS if f.full)


def log_sizes(
    n: int, p: int, n_obst: int, m_task: int, self_pairs: int = 0, self_rows: int = 0
) -> dict[str, int]:
    """The sizes :data:`LOG_FIELDS`' shapes are written in."""
    P = p * n_obst
    return {"n": n, "p": p, "n_obst": n_obst, "m_task": m_task, "P": P, "R": P + self_rows,
            "self_pairs": self_pairs, "self_rows": self_rows}  # fmt: skip


def _size(dim: str | int, sizes: dict[str, int]) -> int:
    """A shape entry: a number, a size's name, or a sum of terms ``name``, ``k*name``, ``k``."""
    if isinstance(dim, int):
        return dim
    total = 0
    for term in dim.split("+"):
        factor, _, name = term.strip().rpartition("*")
        value = sizes[name] if name in sizes else int(name)
        total += int(factor) * value if factor else value
    return total


def new_log(
    n_ticks: int,
    n: int,
    p: int,
    n_obst: int,
    m_task: int,
    full: bool,
    self_pairs: int = 0,
    self_rows: int = 0,
) -> dict[str, NDArray[Any]]:
    """The per-tick log arrays every loop fills (``self_pairs``: the pairs whose self distance
    is logged; ``self_rows``: the self pairs that can give a row, in the full log)."""
    sizes = log_sizes(n, p, n_obst, m_task, self_pairs, self_rows)
    log: dict[str, NDArray[Any]] = {}
    for f in LOG_FIELDS:
        if f.full and not full:
            continue
        shape = (n_ticks, *(_size(d, sizes) for d in f.shape))
        log[f.name] = np.zeros(shape, f.dtype) if f.fill == 0 else np.full(shape, f.fill, f.dtype)
    return log


#: The C element type of each dtype the log uses.
_C_TYPES = {np.dtype(np.float64): "double", np.dtype(np.int64): "long long",
            np.dtype(np.uint8): "unsigned char"}  # fmt: skip


def _check_compiled() -> None:
    """The compiled loop's ``log_*`` pointers are the declared fields, with their types."""
    compiled = {
        name[len("log_") :]: ctype
        for name, ctype in core.RUN_POINTER_TYPES.items()
        if name.startswith("log_")
    }
    declared = {f.name: _C_TYPES[np.dtype(f.dtype)] for f in LOG_FIELDS}
    fields = {f[0] for f in core.Run._fields_ if f[0].startswith("log_")}
    if compiled != declared or fields != {f"log_{name}" for name in declared}:
        differ = sorted(set(compiled.items()) ^ set(declared.items()))
        raise ImportError(
            f"neuroavoid.control._core's log fields do not match neuroavoid.sim.log's "
            f"declaration (differing: {differ}); reinstall the package"
        )


_check_compiled()
