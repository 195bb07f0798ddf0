"""Exact dense QP by the dual active-set method of Goldfarb & Idnani (1983), in numpy:

    minimize 1/2 |v - v_ref|^2   subject to   J v = r,   L v <= b,   lo <= v <= hi.

The numpy reference of ``neuroavoid/control/_qp.h`` (``na_qp_solve``), step for step: the same
unit-normal rows ``n_i^T v >= c_i`` indexed ``[J rows (m), L rows (p), upper bounds (n), lower
bounds (n)]``, the same factors ``N = Q1 R`` updated by Givens rotations, the same choice of
the most violated row, the same tolerances, Farkas certificate and final check.  See the
header's comments for the method; here each step names its C counterpart.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from neuroavoid.control.qp import ExactQP

__all__ = ["ExactQP", "qp_solve"]

_TOL_FEAS = 1e-12
_TOL_DEP = 1e-14
_TOL_RAY = 1e-11
_FREE, _ACTIVE, _OFF, _SKIPPED = 0, 1, 2, 3  # per-row flags


class _State:
    """``na_qpx``: the problem, the factors (``Q[c]`` is column c of Q, ``R[j, i]`` is R's
    entry (i, j)) and the active set."""

    def __init__(self, J, r, L, b, lo, hi, v_ref) -> None:
        self.J, self.r, self.L, self.b, self.lo, self.hi, self.v_ref = J, r, L, b, lo, hi, v_ref
        self.m, self.p, self.n = len(J), len(L), len(lo)
        n = self.n
        self.q = 0
        self.Q = np.eye(n)
        self.R = np.zeros((n, n))
        self.d, self.rr, self.u = np.zeros(n), np.zeros(n), np.zeros(n)
        self.act = np.zeros(n, dtype=np.intp)
        rows = np.vstack([J, L])
        norms = np.sqrt(np.einsum("ij,ij->i", rows, rows))
        self.w = 1.0 / np.where(norms > 0.0, norms, 1.0)  # a zero row keeps scale 1
        self.flag = np.zeros(self.m + self.p + 2 * n, dtype=np.intp)

    def scale(self, i: int) -> float:
        return float(self.w[i]) if i < self.m + self.p else 1.0

    def rhs(self, i: int) -> float:
        m, p, n = self.m, self.p, self.n
        if i < m:
            return float(self.r[i] * self.w[i])
        if i < m + p:
            return float(-self.b[i - m] * self.w[i])
        if i < m + p + n:
            return float(-self.hi[i - m - p])
        return float(self.lo[i - m - p - n])

    def slack(self, i: int, v) -> float:
        m, p, n = self.m, self.p, self.n
        if i < m:
            return float((self.J[i] @ v - self.r[i]) * self.w[i])
        if i < m + p:
            return float((self.b[i - m] - self.L[i - m] @ v) * self.w[i])
        if i < m + p + n:
            return float(self.hi[i - m - p] - v[i - m - p])
        return float(v[i - m - p - n] - self.lo[i - m - p - n])

    def rotq(self, j: int, c: float, s: float) -> None:
        x, y = self.Q[j].copy(), self.Q[j + 1].copy()
        self.Q[j], self.Q[j + 1] = c * x + s * y, c * y - s * x

    def direction(self, i: int) -> float:
        """``na_qpx_dir``: d = Q^T n_i folded into d[q], R r = d_1; returns 1 + sum |r_k|."""
        m, p, n, q = self.m, self.p, self.n, self.q
        d, R = self.d, self.R
        if i < m + p:
            row = self.J[i] if i < m else self.L[i - m]
            d[:] = (self.w[i] if i < m else -self.w[i]) * (self.Q @ row)
        else:
            j = i - m - p if i < m + p + n else i - m - p - n
            d[:] = (-1.0 if i < m + p + n else 1.0) * self.Q[:, j]
        for j in range(n - 1, q, -1):
            if d[j] == 0.0:
                continue
            h = math.sqrt(d[j - 1] * d[j - 1] + d[j] * d[j])
            self.rotq(j - 1, d[j - 1] / h, d[j] / h)
            d[j - 1], d[j] = h, 0.0
        sc = 1.0
        for k in range(q - 1, -1, -1):
            t = d[k] - float(R[k + 1 : q, k] @ self.rr[k + 1 : q])
            self.rr[k] = t / R[k, k]
            sc += abs(self.rr[k])
        return sc

    def dependent(self, sc: float) -> bool:
        return self.q == self.n or abs(self.d[self.q]) <= _TOL_DEP * sc

    def add(self, i: int) -> None:
        q = self.q
        self.R[q, : q + 1] = self.d[: q + 1]
        self.act[q] = i
        self.flag[i] = _ACTIVE
        self.q = q + 1

    def drop(self, l: int) -> None:  # noqa: E741 (the header's name)
        q, R = self.q, self.R
        self.flag[self.act[l]] = _FREE
        for c in range(l, q - 1):
            R[c, : c + 2] = R[c + 1, : c + 2]
            self.act[c], self.u[c] = self.act[c + 1], self.u[c + 1]
        for j in range(l, q - 1):
            x, y = R[j, j], R[j, j + 1]
            h = math.sqrt(x * x + y * y)
            if h == 0.0:
                continue
            c, s = x / h, y / h
            t, z = R[j : q - 1, j].copy(), R[j : q - 1, j + 1].copy()
            R[j : q - 1, j], R[j : q - 1, j + 1] = c * t + s * z, c * z - s * t
            R[j, j + 1] = 0.0
            self.rotq(j, c, s)
        self.q = q - 1

    def _clamp(self, j: int) -> None:
        if self.act[j] >= self.m and self.u[j] < 0.0:  # rounding: inequality multipliers >= 0
            self.u[j] = 0.0

    def move(self, v, t: float, dep: bool) -> None:
        for j in range(self.q):
            self.u[j] -= t * self.rr[j]
            self._clamp(j)
        if not dep:
            v += t * self.d[self.q] * self.Q[self.q]

    def refine(self, v) -> None:
        """``na_qpx_refine``: (v, u) of the active rows as equalities, from the factors."""
        q, R = self.q, self.R
        w = np.zeros(q)
        for i in range(q):
            w[i] = (self.rhs(int(self.act[i])) - float(R[i, :i] @ w[:i])) / R[i, i]
        v[:] = 0.0 if self.v_ref is None else self.v_ref
        for i in range(q):
            if self.v_ref is not None:
                w[i] -= float(self.Q[i] @ self.v_ref)
            v += w[i] * self.Q[i]
        for i in range(q - 1, -1, -1):
            self.u[i] = (w[i] - float(R[i + 1 : q, i] @ self.u[i + 1 : q])) / R[i, i]
            self._clamp(i)

    def farkas(self, i: int, sg: float, viol: float, xn: float, f) -> float:
        """``na_qpx_farkas``: the certificate for row i (in f) and its margin, or NaN."""
        c_i = self.rhs(i)
        mg, err = sg * c_i, xn + abs(c_i)
        f[:] = 0.0
        f[i] = sg
        for j in range(self.q):
            k = int(self.act[j])
            lam, c = -sg * self.rr[j], self.rhs(k)
            if k >= self.m and lam < 0.0:
                lam = 0.0
            f[k] = lam
            mg += lam * c
            err += abs(lam) * (xn + abs(c))
        if not (mg >= 0.5 * viol and mg > _TOL_RAY * err):
            f[:] = 0.0
            return math.nan
        f *= [-self.scale(k) if k < self.m else self.scale(k) for k in range(len(f))]
        total = float(np.abs(f).sum())
        f /= total
        return mg / total


def qp_solve(J, r, L, b, lo: ArrayLike, hi: ArrayLike, v_ref: ArrayLike | None = None) -> ExactQP:
    """The exact QP ``min 1/2 |v - v_ref|^2, J v = r, L v <= b, lo <= v <= hi`` (J, r may be
    None: no equalities; infinite entries of lo, hi: no bound), as the compiled
    ``neuroavoid.control.kernels.qp_solve`` (same arguments, same answer)."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    n = len(lo)
    J = np.asarray(np.zeros((0, n)) if J is None else J, dtype=float).reshape(-1, n)
    L = np.asarray(L, dtype=float).reshape(-1, n)
    r = np.asarray(np.zeros(0) if r is None else r, dtype=float).reshape(-1)
    b = np.asarray(b, dtype=float).reshape(-1)
    ref = None if v_ref is None else np.asarray(v_ref, dtype=float)
    S = _State(J, r, L, b, lo, hi, ref)
    m, p = S.m, S.p
    tot = m + p + 2 * n
    cap, it, solved = 4 * tot + 50, 0, "solved"
    status = solved
    farkas, margin = np.zeros(tot), math.nan
    v = np.zeros(n) if ref is None else ref.copy()
    S.flag[m + p + n :][lo == -np.inf] = _OFF  # absent bounds
    S.flag[m + p : m + p + n][hi == np.inf] = _OFF

    # Equalities first: full steps of either sign; a dependent row is redundant or inconsistent.
    for k in range(m):
        if status != solved:
            break
        s, xn = S.slack(k, v), math.sqrt(float(v @ v))
        sc = S.direction(k)
        if S.dependent(sc):
            S.flag[k] = _OFF
            if abs(s) > _TOL_FEAS * (xn + abs(S.rhs(k))):
                margin = S.farkas(k, 1.0 if s < 0.0 else -1.0, abs(s), xn, farkas)
                if margin > 0.0:
                    status = "infeasible"
            continue
        S.add(k)
        S.refine(v)
        it += 1

    # Inequalities: add the most violated row; partial steps drop the row whose multiplier
    # reaches zero first.
    while status == solved:
        best, xn, up, ip = 0.0, math.sqrt(float(v @ v)), 0.0, -1
        for i in range(m, tot):
            if S.flag[i] != _FREE:
                continue
            s = S.slack(i, v)
            if s < -_TOL_FEAS * (xn + abs(S.rhs(i))) and s < best:
                best, ip = s, i
        if ip < 0:
            break
        while True:
            if it >= cap:
                status = "maxiter"
                break
            s, sc, t1 = S.slack(ip, v), S.direction(ip), math.inf
            q, l = S.q, -1  # noqa: E741
            dep = S.dependent(sc)
            for j in range(q):
                rj = S.rr[j]
                if S.act[j] >= m and rj > _TOL_DEP * sc and S.u[j] < t1 * rj:
                    t1, l = S.u[j] / rj, j  # noqa: E741
            if dep and l < 0:
                margin = S.farkas(ip, 1.0, -s, xn, farkas)
                if margin > 0.0:
                    status = "infeasible"
                    break
                # implied by the active rows up to rounding: skipped until the next full step
                if up != 0.0:
                    status = "maxiter"
                S.flag[ip] = _SKIPPED
                break
            t2 = math.inf if dep else -s / (S.d[q] * S.d[q])
            if t2 <= t1:  # full step: ip joins
                S.add(ip)
                S.refine(v)
                S.flag[m:][S.flag[m:] == _SKIPPED] = _FREE
                it += 1
                break
            S.move(v, t1, dep)  # partial step: u_l reaches 0, l leaves
            S.u[l] = 0.0
            up += t1
            S.drop(l)
            it += 1

    # The answer is checked against every row before it is called solved.
    if status == solved:
        xn = float(np.max(np.abs(v), initial=0.0))
        if not math.isfinite(xn):
            status = "maxiter"
        for i in range(tot):
            if status != solved:
                break
            if m + p <= i < m + p + n and not math.isfinite(hi[i - m - p]):
                continue
            if i >= m + p + n and not math.isfinite(lo[i - m - p - n]):
                continue
            sl, tol = S.slack(i, v), 1e-6 * (xn + abs(S.rhs(i)) + 1.0)
            if not math.isfinite(sl) or (abs(sl) > tol if i < m else sl < -tol):
                status = "maxiter"
    y_eq, y_in, y_box = np.zeros(m), np.zeros(p), np.zeros(n)
    if status == solved:
        for j in range(S.q):
            k = int(S.act[j])
            if k < m:
                y_eq[k] = S.u[j] * S.w[k]
            elif k < m + p:
                y_in[k - m] = S.u[j] * S.w[k]
            elif k < m + p + n:
                y_box[k - m - p] += S.u[j]
            else:
                y_box[k - m - p - n] -= S.u[j]
    return ExactQP(status, v, y_eq, y_in, y_box, farkas, margin, it)
