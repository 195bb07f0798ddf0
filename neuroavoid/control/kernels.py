"""The compiled core's kernels, one per concept, for the tests: each calls the same C function
that ``na_tick`` calls (the ``na_k_*`` exports of ``_kernels.c``), so a test can compare it with
its numpy reference in ``neuroavoid.reference``.  Nothing at run time uses this module.
"""

from __future__ import annotations

import ctypes
import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from neuroavoid.control.core import CONSTANTS, LIB, address
from neuroavoid.control.limits import check_max_steps
from neuroavoid.control.modes import Status
from neuroavoid.control.qp import QP_STATUSES, ExactQP
from neuroavoid.errors import ParameterError

_D = ctypes.c_double
_L = ctypes.c_longlong
_P = ctypes.c_void_p


def _f64(a) -> NDArray[np.float64]:
    return np.ascontiguousarray(a, dtype=np.float64)


def _proto(name: str, restype, *argtypes):
    fn = getattr(LIB, name)
    fn.restype, fn.argtypes = restype, list(argtypes)
    return fn


_gpnn_steps = _proto("na_k_gpnn_steps", None, *[_P] * 7, _L, _L, _L, _L, _P, _P)
_exact_steps = _proto("na_k_exact_steps", None, *[_P] * 9, _L, _L, _P, _P)
_segment_frame = _proto("na_k_segment_frame", _L, _P, _P, _P, _P)
_smoothing = _proto("na_k_smoothing", None, _P, _L, _D, _D, _P)
_escape_row = _proto(
    "na_k_escape_row", _L, _P, _P, _D, _P, _L, _L, _L, _L, _D, _D, _D, _D, _D, _P, _P, _P, _P
)
_segment_closest = _proto("na_k_segment_closest", None, _P, _P, _P, _P, _P)
_velocity_box = _proto("na_k_velocity_box", None, _L, _P, _P, _P, _P, _L, _D, _D, _P, _P)
_min_norm = _proto("na_k_min_norm", None, _P, _P, _L, _L, _P)
_rotation_vector = _proto("na_k_rotation_vector", None, _P, _P)
_idnn_steps = _proto("na_k_idnn_steps", None, *[_P] * 8, _D, _L, _L, _L, _L, _P)
_kkt = _proto("na_k_kkt_residual", _D, *[_P] * 6, _L, _L, _L, _P, _P)
_qp_solve = _proto("na_k_qp_solve", _L, _L, _L, _L, *[_P] * 14)
_box_gap = _proto("na_k_box_gap", _D, _L, _L, *[_P] * 6)
_rows_norm = _proto("na_k_rows_norm", _D, _P, _L)
_hull_step = _proto("na_k_hull_step", _D, _D)
_hull_steps = _proto("na_k_hull_steps", _D, *[_P] * 6, _L, _P, _P, _D, _D, _P, _P, _L, _D, _L)


def _ptr(a: NDArray[Any] | None) -> int | None:
    return None if a is None else address(a)


def gpnn_steps(w, nu, A, e, u, length, c, n_facets, n_steps):
    """Euler steps of P pairs in place (shifted frame: w (P, 4) = (z, s), nu (P, q), A (P, q, 3),
    e (P, q), u (P, 3), length (P,), c (P,)); returns (residual, lower bound) per pair."""
    P, q = nu.shape
    res, bound = np.zeros(P), np.zeros(P)
    args = [_f64(x) for x in (A, e, u, length, c)]
    _gpnn_steps(address(w), address(nu), *map(address, args), P, q, n_facets, n_steps,
                address(res), address(bound))  # fmt: skip
    return res, bound


def exact_steps(w, a, p, v, h, r, u, length, c, n_steps):
    """Euler steps in place of P pairs against exact capsules (``h = 0``: spheres), shifted
    frame: ``w`` (P, 4) = (z, s), ``a`` (P, 3) segment starts, ``p`` (P, 3) capsule centres
    minus ``a``, axes ``v`` (P, 3), half lengths ``h``, radii ``r``, ``u`` (P, 3), ``length``,
    ``c`` (P,); returns (residual, exact distance) per pair."""
    P = len(w)
    res, bound = np.zeros(P), np.zeros(P)
    args = [_f64(x) for x in (a, p, v, h, r, u, length, c)]
    _exact_steps(address(w), *map(address, args), P, n_steps, address(res), address(bound))
    return res, bound


def hull_steps(z, x, nu, mu, A, e, B, f, c, n_steps, capsule=None):
    """A hull pair's Euler steps in place on ``z``, ``x`` (3,), ``nu`` (nf,), ``mu`` (nb,):
    obstacle facets ``A`` (nf, 3), ``e`` (or ``capsule`` = (centre, unit axis, half length,
    radius), ``A`` and ``e`` then empty), the piece's facets ``B`` (nb, 3), ``f``; unit rows,
    at most ``PRUNE_ABOVE`` per side.  Returns the KKT residual after the steps."""
    A, e, B, f = (_f64(a) for a in (A, e, B, f))
    rows = CONSTANTS["PRUNE_ABOVE"]
    nf, nb = len(e), len(f)
    if A.shape != (nf, 3) or B.shape != (nb, 3) or nu.shape != (nf,) or mu.shape != (nb,):
        raise ParameterError(f"hull_steps: A {A.shape}, e {e.shape}, nu {nu.shape}, B "
                             f"{B.shape}, f {f.shape}, mu {mu.shape} do not agree")  # fmt: skip
    if nf > rows or nb > rows or (capsule is None) == (nf == 0):
        raise ParameterError(f"hull_steps: {nf} obstacle and {nb} piece facets (at most "
                             f"{rows} each; an exact capsule instead of none)")  # fmt: skip
    p, v, h, r = capsule if capsule is not None else (np.zeros(3), np.zeros(3), 0.0, 0.0)
    p, v = _f64(p), _f64(v)
    for a in (z, x, nu, mu):
        if a.dtype != np.float64 or not a.flags.c_contiguous:
            raise ParameterError("hull_steps: z, x, nu, mu must be contiguous float64 arrays")
    return float(_hull_steps(address(z), address(x), address(nu), address(mu), address(A),
                             address(e), nf, address(p), address(v), float(h), float(r),
                             address(B), address(f), nb, float(c), int(n_steps)))  # fmt: skip


def rows_norm(A) -> float:
    """``||A||_2`` of unit rows ``A`` (k, 3), rounded up: the norm a hull network's Euler step
    is taken from (at most ``PRUNE_ABOVE`` rows, as a side it steps on)."""
    A = _f64(A)
    if A.ndim != 2 or A.shape[1] != 3 or len(A) > CONSTANTS["PRUNE_ABOVE"]:
        raise ParameterError(f"rows_norm: A must be (k, 3) with k <= "
                             f"{CONSTANTS['PRUNE_ABOVE']}, got {A.shape}")  # fmt: skip
    return float(_rows_norm(address(A), len(A)))


def hull_step(k_norm: float) -> float:
    """A hull network's Euler step ``h / eps`` for ``||K||_2 <= k_norm`` (``K`` =
    blockdiag(A, B), the two sides' facet rows)."""
    return float(_hull_step(float(k_norm)))


def box_gap(model, data, g1: int, g2: int) -> float:
    """run()'s ground truth's lower bound on the distance between geoms ``g1`` and ``g2`` from
    their bounding boxes (``model.geom_aabb`` at ``data.geom_xpos``, ``geom_xmat``), less its
    slack; ``-inf`` for a geom type without one."""
    for g in (g1, g2):
        if isinstance(g, bool) or not isinstance(g, int | np.integer) or not 0 <= g < model.ngeom:
            raise ParameterError(
                f"box_gap: a geom index must be an integer in [0, {model.ngeom}), got {g!r}"
            )
    x, R, a = (_f64(v) for v in (data.geom_xpos, data.geom_xmat, model.geom_aabb))
    return float(_box_gap(int(model.geom_type[g1]), int(model.geom_type[g2]),
                          _ptr(x[g1]), _ptr(R[g1]), _ptr(a[g1]),
                          _ptr(x[g2]), _ptr(R[g2]), _ptr(a[g2])))  # fmt: skip


def segment_frame(p1, p2):
    """(code, u, length): a segment's unit direction and length."""
    u, length = np.zeros(3), np.zeros(1)
    code = _segment_frame(address(_f64(p1)), address(_f64(p2)), address(u), address(length))
    return int(code), u, float(length[0])


def segment_closest(p1, q1, p2, q2):
    """The compiled closest points of the segments [p1, q1] and [p2, q2]: (a, b), each (3,)."""
    ab = np.zeros(6)
    _segment_closest(*(address(_f64(x)) for x in (p1, q1, p2, q2)), address(ab))
    return ab[:3].copy(), ab[3:].copy()


def smoothing(d, d1, d2):
    d = _f64(d).ravel()
    out = np.zeros_like(d)
    _smoothing(address(d), len(d), d1, d2, address(out))
    return out


def escape_row(O, C, Jc, method, reading, normalise, d1, d2, hard_th, hard_speed, radius,
               ref=None, vo=None, dist=None):  # fmt: skip
    """(row or None, b) for one pair (``dist``: the certified distance, default |OC|)."""
    Jc = _f64(Jc)
    n = Jc.shape[1]
    row, b = np.zeros(n), np.zeros(1)
    ref_a = _f64(ref) if ref is not None else np.zeros(n)
    vo_a = _f64(vo) if vo is not None else None
    if dist is None:
        dist = float(np.linalg.norm(_f64(C) - _f64(O)))
    kept = _escape_row(
        address(_f64(O)), address(_f64(C)), dist, address(Jc), n, method, reading, int(normalise),
        d1, d2, hard_th, hard_speed, radius, address(ref_a), _ptr(vo_a), address(row),
        address(b),
    )  # fmt: skip
    return (row, float(b[0])) if kept else (None, float("nan"))


def velocity_box(q, vel_limits, q_range, q_limited, joint_limits, k, a):
    q = _f64(q)
    n = len(q)
    lo, hi = np.zeros(n), np.zeros(n)
    lim = np.ascontiguousarray(q_limited, dtype=np.uint8)
    _velocity_box(n, address(q), address(_f64(vel_limits)), address(_f64(q_range)),
                  address(lim), int(joint_limits), k, a, address(lo), address(hi))  # fmt: skip
    return lo, hi


def min_norm(J, y):
    _sizes(J)
    J = _f64(J)
    out = np.zeros(J.shape[1])
    _min_norm(address(J), address(_f64(y)), J.shape[0], J.shape[1], address(out))
    return out


def rotation_vector(R):
    out = np.zeros(3)
    _rotation_vector(address(_f64(R).reshape(9)), address(out))
    return out


def _sizes(J) -> None:
    m, n = np.shape(J)
    if n > CONSTANTS["MAX_JOINTS"] or m > CONSTANTS["MAX_TASK"]:
        raise ParameterError(
            f"J is {m} x {n}; the core takes at most {CONSTANTS['MAX_TASK']} task rows and "
            f"{CONSTANTS['MAX_JOINTS']} joints"
        )


def idnn_steps(rho, sigma, L, b, J, rdot, lo, hi, c, n_steps):
    """Euler steps in place; returns the output v."""
    _sizes(J)
    J, L = _f64(J), _f64(L).reshape(-1, np.shape(J)[1])
    v = np.zeros(J.shape[1])
    _idnn_steps(address(rho), address(sigma), address(L), address(_f64(b)), address(J),
                address(_f64(rdot)), address(_f64(lo)), address(_f64(hi)), c, L.shape[0],
                J.shape[0], J.shape[1], n_steps, address(v))  # fmt: skip
    return v


def kkt_residual(L, b, J, rdot, lo, hi, rho, v):
    _sizes(J)
    J, L = _f64(J), _f64(L).reshape(-1, np.shape(J)[1])
    return float(
        _kkt(
            address(L),
            address(_f64(b)),
            address(J),
            address(_f64(rdot)),
            address(_f64(lo)),
            address(_f64(hi)),
            L.shape[0],
            J.shape[0],
            J.shape[1],
            address(_f64(rho)),
            address(_f64(v)),
        )  # fmt: skip
    )


def qp_solve(J, r, L, b, lo, hi, v_ref=None) -> ExactQP:
    """The core's exact QP: ``min 1/2 |v - v_ref|^2, J v = r, L v <= b, lo <= v <= hi``."""
    lo = _f64(lo)
    n = len(lo)
    J = _f64(np.zeros((0, n)) if J is None else J).reshape(-1, n)
    L = _f64(L).reshape(-1, n)
    m, p = J.shape[0], L.shape[0]
    if n > CONSTANTS["MAX_JOINTS"] or m > CONSTANTS["MAX_TASK"]:
        raise ValueError(f"J is {m} x {n}: beyond the core's sizes")
    r = _f64(np.zeros(0) if r is None else r)
    v, ye, yi, yb = np.zeros(n), np.zeros(max(m, 1)), np.zeros(max(p, 1)), np.zeros(n)
    fk, margin, its = np.zeros(m + p + 2 * n), np.zeros(1), np.zeros(1, dtype=np.int64)
    ref = None if v_ref is None else _f64(v_ref)
    st = _qp_solve(n, m, p, address(J), address(r), address(L), address(_f64(b)), address(lo),
                   address(_f64(hi)), _ptr(ref), address(v), address(ye), address(yi),
                   address(yb), address(fk), address(margin), address(its))  # fmt: skip
    if st < 0:
        raise MemoryError("the core's exact QP could not allocate its work array")
    return ExactQP(QP_STATUSES[int(st)], v, ye[:m], yi[:p], yb, fk, float(margin[0]),
                   int(its[0]))  # fmt: skip


_qp_tick = _proto("na_k_qp_tick", _L, *[_P] * 6, _L, _L, _L, _P, _P, _D, _D, _D, _L, _P, _P, _P)


class QPTick(NamedTuple):
    """One IDNN control period on a held problem (kernels.qp_tick)."""

    status: Status
    v: NDArray[np.float64]
    residual: float  # the network's KKT residual after its Euler steps
    error: float  # |v_network - v*|_inf [rad/s] (NaN: (8) has no solution)
    margin: float  # the Farkas margin when infeasible (NaN otherwise)
    iterations: int  # active-set changes of the exact check
    farkas: NDArray[np.float64]
    steps: int = 0  # the network's Euler steps (the period's, at most MAX_IDNN_STEPS, or more
    # up to max_steps where it was farther than tol)
    fallback_kkt: float = float("nan")  # infeasible: the KKT residual of the fallback's task stage


def qp_tick(L, b, J, rdot, lo, hi, rho, sigma, dt, eps, tol, max_steps=0) -> QPTick:
    """One IDNN control period on problem (8) from the state (rho, sigma), updated in place;
    where its command is then farther than ``tol`` from the exact one, the network goes on in
    rounds of the period's steps up to ``max_steps`` in all (``ControllerConfig
    .idnn_max_steps``; 0: the period alone).

    Raises:
        ParameterError: a NaN or infinite entry (the C tick's step count, ``ceil(dt / (h
            eps))``, would be cast from infinity), an array of the wrong shape, a state that
            is not a float64 array (it is written in place), or ``dt``, ``eps``, ``tol`` not
            finite and > 0.
    """
    _sizes(J)
    J = _finite("J", J, np.shape(J))
    m, n = J.shape
    L = _finite("L", _f64(L).reshape(-1, n), None)
    p = L.shape[0]
    b, rdot = _finite("b", b, (p,)), _finite("rdot", rdot, (m,))
    lo, hi = _finite("lo", lo, (n,)), _finite("hi", hi, (n,))
    _state("rho", rho, p)
    _state("sigma", sigma, m)
    for name, value in (("dt", dt), ("eps", eps), ("tol", tol)):
        real = isinstance(value, int | float | np.integer | np.floating)
        if isinstance(value, bool) or not (real and math.isfinite(value) and value > 0):
            raise ParameterError(f"qp_tick: {name} must be a finite number > 0, got {value!r}")
    max_steps = check_max_steps(max_steps, "qp_tick: max_steps")
    with np.errstate(over="ignore"):
        norm2 = float(np.sum(L * L) + np.sum(J * J))
    if not math.isfinite(norm2):
        raise ParameterError(
            "qp_tick: the rows and the task Jacobian are too large (the sum of their squares, "
            "which sets the Euler step, overflows); scale the problem"
        )
    v, out, fk = np.zeros(n), np.zeros(6), np.zeros(m + p + 2 * n)
    st = _qp_tick(address(L), address(b), address(J), address(rdot), address(lo), address(hi),
                  p, m, n, address(rho), address(sigma), dt, eps, tol, max_steps, address(v),
                  address(out), address(fk))  # fmt: skip
    if st == -2:
        raise ParameterError(f"qp_tick: the kernel takes at most 256 rows, got {p}")
    if st < 0:
        raise MemoryError("the core's IDNN tick could not allocate its work arrays")
    return QPTick(Status.of(int(st)), v, float(out[0]), float(out[1]), float(out[2]),
                  int(out[3]), fk, int(out[4]), float(out[5]))  # fmt: skip


def _finite(name: str, value, shape: tuple[int, ...] | None) -> NDArray[np.float64]:
    """``value`` as a contiguous float64 array of ``shape`` (None: any) with finite entries."""
    arr = _f64(value)
    if shape is not None and arr.shape != shape:
        raise ParameterError(f"qp_tick: {name} must have shape {shape}, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ParameterError(
            f"qp_tick: {name} has NaN or infinite entries: {arr!r}; the IDNN tick needs a "
            "finite problem (the compiled controller refuses one too: ERR_NONFINITE)"
        )
    return arr


def _state(name: str, value, size: int) -> None:
    """The network state ``value``, updated in place: a C-contiguous float64 array of
    ``(size,)`` finite entries."""
    if (
        not isinstance(value, np.ndarray)
        or value.dtype != np.float64
        or value.shape != (size,)
        or not value.flags.c_contiguous
    ):
        shown = f"{value.dtype} {value.shape}" if isinstance(value, np.ndarray) else repr(value)
        raise ParameterError(
            f"qp_tick: {name} must be a contiguous float64 array of shape ({size},) (it is "
            f"updated in place), got {shown}"
        )
    if not np.isfinite(value).all():
        raise ParameterError(f"qp_tick: {name} has NaN or infinite entries: {value!r}")
