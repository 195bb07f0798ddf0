"""The hull pieces' network in the matrix form of (10): the reference of the compiled steps.

A link piece that is a convex polytope ``B x <= f`` (the hull of one of the arm's collision
geoms) and an obstacle ``A z <= e`` (or an exact capsule ``S``), both points free: with
``w = (z, x)`` in R^6,

    minimize 1/2 w^T Q w   s.t.  K w in Pi,  w in W,

``Q = [[I, -I], [-I, I]]``, ``K = blockdiag(A, B)`` (no ``A`` block for an exact shape),
``Pi = (-inf, e] x (-inf, f]`` and ``W = R^6`` (``S x R^3`` for an exact shape).  With
``u = (w, nu, mu)``, ``M = [[Q, -K^T], [0, I]]``, ``N = [[I, 0], [K, 0]]``, each Euler step is

    u += c (M + N)^T {P_{W x Pi}((N - M) u) - N u}

with the matrices built as written (no use of their structure), so it checks the compiled
steps (``_hull.c``), which carry ``A^T nu`` and ``B^T mu`` from step to step instead.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from neuroavoid.reference.exact import capsule_project


def hull_euler(
    z: ArrayLike, x: ArrayLike, nu: ArrayLike, mu: ArrayLike, A: ArrayLike, e: ArrayLike,
    B: ArrayLike, f: ArrayLike, c: float, n_steps: int,
    capsule: tuple[ArrayLike, ArrayLike, float, float] | None = None,
) -> tuple[NDArray[np.float64], ...]:  # fmt: skip
    """``n_steps`` Euler steps from ``(z, x, nu, mu)``; ``capsule`` (centre, unit axis, half
    length, radius) replaces the obstacle's facets (``A``, ``e``, ``nu`` then empty).
    Returns the new ``(z, x, nu, mu)``."""
    A = np.asarray(A, dtype=float).reshape(-1, 3)
    B = np.asarray(B, dtype=float).reshape(-1, 3)
    e, f = np.asarray(e, dtype=float), np.asarray(f, dtype=float)
    nf, nb = len(A), len(B)
    m = nf + nb
    k = 6 + m
    Q, K = _q_and_k(A, B)
    N_minus_M = np.block([[np.eye(6) - Q, K.T], [K, -np.eye(m)]])
    N = np.block([[np.eye(6), np.zeros((6, m))], [K, np.zeros((m, m))]])
    MN_T = network_matrix(A, B).T
    hi = np.concatenate([e, f])
    u = np.concatenate([np.ravel(z), np.ravel(x), np.ravel(nu), np.ravel(mu)]).astype(float)
    assert u.shape == (k,)
    for _ in range(n_steps):
        g = N_minus_M @ u
        proj = g.copy()
        if capsule is not None:
            p, v, h, r = capsule
            proj[:3] = capsule_project(g[None, :3], np.asarray(p)[None], np.asarray(v)[None],
                                       np.array([h]), np.array([r]))[0]  # fmt: skip
        proj[6:] = np.minimum(g[6:], hi)
        u = u + c * (MN_T @ (proj - N @ u))
    return u[:3], u[3:6], u[6 : 6 + nf], u[6 + nf :]


def _q_and_k(A: NDArray[np.float64], B: NDArray[np.float64]):
    nf, nb = len(A), len(B)
    eye3 = np.eye(3)
    K = np.zeros((nf + nb, 6))
    K[:nf, :3], K[nf:, 3:] = A, B
    return np.block([[eye3, -eye3], [-eye3, eye3]]), K


def network_matrix(A: ArrayLike, B: ArrayLike) -> NDArray[np.float64]:
    """``M + N = [[Q + I, -K^T], [K, I]]`` of the hull network, as written: the matrix whose
    norm sets its stable Euler step (``c ||M + N||_2^2 < 2``)."""
    A = np.asarray(A, dtype=float).reshape(-1, 3)
    B = np.asarray(B, dtype=float).reshape(-1, 3)
    Q, K = _q_and_k(A, B)
    m = len(K)
    return np.block([[Q + np.eye(6), -K.T], [K, np.eye(m)]])
