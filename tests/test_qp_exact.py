"""Checks of the dual active-set QP in neuroavoid/control/_qp.h, compiled on its own here.

    minimize 1/2 |v - v_ref|^2  s.t.  J v = r,  L v <= b,  lo <= v <= hi

Solutions are checked against the KKT conditions in the header's sign convention
(v = v_ref - L^T y_in + J^T y_eq - y_box) and compared with quadprog; where quadprog raises or
disagrees, they are checked against the exact rational solution on the reported active set.
Infeasibility certificates are checked from their definition and the infeasibility itself is
confirmed by HiGHS.
"""

import ctypes
import os
import subprocess
import time
from fractions import Fraction

import numpy as np
import pytest
import quadprog
from scipy.optimize import linprog

HERE = os.path.join(
    os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "neuroavoid", "control"
)
SOLVED, INFEASIBLE, MAXITER = 0, 1, 2
TOL_V = 1e-8  # |v - v_quadprog|_inf / vscale
TOL_KKT = 1e-9  # scaled KKT residuals
TOL_RAY = 1e-9  # |J^T f_J + L^T f_L + f_hi - f_lo|_inf / max row norm

WRAPPER = r"""
#include <stdlib.h>
#include "_qp.h"
int qp_solve(ptrdiff_t n, ptrdiff_t m, ptrdiff_t p, const double *J, const double *r,
             const double *L, const double *b, const double *lo, const double *hi,
             const double *v_ref, double *v, double *y_eq, double *y_in, double *y_box,
             double *farkas, double *margin, int *iterations) {
    double *work = malloc((na_qp_work_size(n, m, p) + 1) * sizeof(double));
    if (!work) return -1;
    int rc = na_qp_solve(n, m, p, J, r, L, b, lo, hi, v_ref, v, y_eq, y_in, y_box, farkas,
                         margin, work, iterations);
    free(work);
    return rc;
}
"""


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    d = tmp_path_factory.mktemp("qp")
    src, so = d / "wrap.c", d / "libqp.so"
    src.write_text(WRAPPER)
    cmd = [
        "gcc",
        "-O2",
        "-shared",
        "-fPIC",
        "-std=c99",
        "-Wall",
        "-Wextra",
        "-pedantic",
        "-Werror",
        "-I",
        HERE,
        str(src),
        "-o",
        str(so),
        "-lm",
    ]
    subprocess.run(cmd, check=True)
    h = ctypes.CDLL(str(so))
    h.qp_solve.restype = ctypes.c_int
    h.qp_solve.argtypes = [ctypes.c_ssize_t] * 3 + [ctypes.c_void_p] * 14
    return h


def _ptr(x):
    return None if x is None else x.ctypes.data


def solve(lib, P):
    J, r, L, b, lo, hi, vref = (P[k] for k in ("J", "r", "L", "b", "lo", "hi", "vref"))
    n, m, p = J.shape[1], J.shape[0], L.shape[0]
    v, y_eq, y_in, y_box = np.full(n, np.nan), np.zeros(m), np.zeros(p), np.zeros(n)
    farkas, margin, it = np.zeros(m + p + 2 * n), np.zeros(1), np.zeros(1, dtype=np.intc)
    rc = lib.qp_solve(
        n, m, p, *map(_ptr, (J, r, L, b, lo, hi, vref, v, y_eq, y_in, y_box, farkas, margin, it))
    )
    return dict(
        rc=rc,
        v=v,
        y_eq=y_eq,
        y_in=y_in,
        y_box=y_box,
        farkas=farkas,
        margin=margin[0],
        it=int(it[0]),
    )


def quadprog_v(P):
    """quadprog: min 1/2 x^T G x - a^T x s.t. C^T x >= b0 (first meq equalities)."""
    J, r, L, b, lo, hi = (P[k] for k in ("J", "r", "L", "b", "lo", "hi"))
    n = J.shape[1]
    a = np.zeros(n) if P["vref"] is None else P["vref"]
    E = np.eye(n)
    fu, fl = np.isfinite(hi), np.isfinite(lo)
    C = np.vstack([J, -L, -E[fu], E[fl]]).T
    b0 = np.concatenate([r, -b, -hi[fu], lo[fl]])
    return quadprog.solve_qp(np.eye(n), a, np.ascontiguousarray(C), b0, J.shape[0])[0]


def kkt(P, S):
    """Scaled KKT residuals of S for P in the header's convention."""
    J, r, L, b, lo, hi = (P[k] for k in ("J", "r", "L", "b", "lo", "hi"))
    v, ye, yi, yb = S["v"], S["y_eq"], S["y_in"], S["y_box"]
    vr = np.zeros_like(v) if P["vref"] is None else P["vref"]
    tiny = 1e-300
    sc = max(
        np.abs(v).max(),
        np.abs(vr).max(),
        (np.abs(L).T @ np.abs(yi)).max(initial=0),
        (np.abs(J).T @ np.abs(ye)).max(initial=0),
        np.abs(yb).max(),
        tiny,
    )
    nv = np.linalg.norm(v)
    nJ, nL = np.linalg.norm(J, axis=1), np.linalg.norm(L, axis=1)
    sJ, sL = nJ * nv + np.abs(r) + tiny, nL * nv + np.abs(b) + tiny
    fu, fl = np.isfinite(hi), np.isfinite(lo)
    shi = np.where(fu, np.abs(v) + np.abs(np.where(fu, hi, 0)), 1.0) + tiny
    slo = np.where(fl, np.abs(v) + np.abs(np.where(fl, lo, 0)), 1.0) + tiny
    gap_hi = np.where(fu, hi - v, np.inf)
    gap_lo = np.where(fl, v - lo, np.inf)
    slackL = b - L @ v
    res = dict(
        stat=np.abs(v - (vr - L.T @ yi + J.T @ ye - yb)).max() / sc,
        eq=(np.abs(J @ v - r) / sJ).max(initial=0),
        ineq=np.maximum(-slackL / sL, 0).max(initial=0),
        box=max(np.maximum(-gap_hi / shi, 0).max(), np.maximum(-gap_lo / slo, 0).max()),
        sign=max(
            np.maximum(-yi, 0).max(initial=0) / sc,
            np.abs(yb[~fu & (yb > 0)]).max(initial=0) / sc,
            np.abs(yb[~fl & (yb < 0)]).max(initial=0) / sc,
        ),
        comp=max(
            (yi * nL * np.abs(slackL) / (sc * sL)).max(initial=0),
            (np.where(yb > 0, yb * np.abs(np.where(fu, gap_hi, 0)), 0) / (sc * shi)).max(),
            (np.where(yb < 0, -yb * np.abs(np.where(fl, gap_lo, 0)), 0) / (sc * slo)).max(),
        ),
    )
    return res


def active_cond(P, S):
    """Condition number of the active normals (unit rows): J rows and rows with y != 0."""
    n = P["J"].shape[1]
    N = np.vstack([P["J"][S["y_eq"] != 0], P["L"][S["y_in"] != 0], np.eye(n)[S["y_box"] != 0]])
    N = N[np.linalg.norm(N, axis=1) > 0]
    return np.linalg.cond(N / np.linalg.norm(N, axis=1)[:, None]) if len(N) else 1.0


def exact_on_active_set(P, S, tol):
    """Exact (rational) minimiser of 1/2 |v - v_ref|^2 with the rows that carry a nonzero
    multiplier in S held as equalities: v = v_ref + N u, N^T v = c, from the floating-point data
    taken as exact.  If its inequality multipliers are >= 0 and every other row holds to tol of
    the row's scale, it is the solution (tol: the rounding of b = L v0 makes degenerate rows
    miss by ~1e-16, and by eps * cond on an ill-conditioned active set).  Returns
    (v, certified)."""
    J, r, L, b, lo, hi = (P[k] for k in ("J", "r", "L", "b", "lo", "hi"))
    n = J.shape[1]

    def fr(x):
        return Fraction(float(x))

    vr = [Fraction(0)] * n if P["vref"] is None else [fr(x) for x in P["vref"]]
    cols, cs, ineq = [], [], []
    for k in np.flatnonzero(S["y_eq"]):
        cols.append([fr(x) for x in J[k]]), cs.append(fr(r[k])), ineq.append(False)
    for k in np.flatnonzero(S["y_in"]):
        cols.append([-fr(x) for x in L[k]]), cs.append(-fr(b[k])), ineq.append(True)
    for j in np.flatnonzero(S["y_box"]):
        sg = -1 if S["y_box"][j] > 0 else 1
        cols.append([Fraction(sg if i == j else 0) for i in range(n)])
        cs.append(fr(-hi[j] if sg < 0 else lo[j])), ineq.append(True)
    q = len(cols)

    def dot(x, y):
        return sum(a * c for a, c in zip(x, y, strict=True))

    M = [[dot(cols[i], cols[j]) for j in range(q)] + [cs[i] - dot(cols[i], vr)] for i in range(q)]
    for k in range(q):  # Gauss-Jordan on N^T N u = c - N^T v_ref
        piv = max(range(k, q), key=lambda i: abs(M[i][k]))
        if M[piv][k] == 0:
            return None, False
        M[k], M[piv] = M[piv], M[k]
        for i in range(q):
            if i != k and M[i][k] != 0:
                f = M[i][k] / M[k][k]
                M[i] = [a - f * c for a, c in zip(M[i], M[k], strict=True)]
    u = [M[i][q] / M[i][i] for i in range(q)]
    v = [vr[j] + sum(u[i] * cols[i][j] for i in range(q)) for j in range(n)]
    vf = np.array([float(x) for x in v])
    nv = np.linalg.norm(vf)
    ok = all(ui >= 0 for ui, iq in zip(u, ineq, strict=True) if iq)
    for k in range(J.shape[0]):
        ok &= abs(float(dot([fr(x) for x in J[k]], v) - fr(r[k]))) <= tol * (
            np.linalg.norm(J[k]) * nv + abs(r[k])
        )
    for k in range(L.shape[0]):
        ok &= float(fr(b[k]) - dot([fr(x) for x in L[k]], v)) >= -tol * (
            np.linalg.norm(L[k]) * nv + abs(b[k])
        )
    fin = np.isfinite(hi) | np.isfinite(lo)
    ok &= bool(
        np.all(vf[fin] <= hi[fin] + tol * (nv + np.abs(hi[fin])))
        and np.all(vf[fin] >= lo[fin] - tol * (nv + np.abs(lo[fin])))
    )
    return vf, bool(ok)


def highs_infeasible(P):
    J, r, L, b, lo, hi = (P[k] for k in ("J", "r", "L", "b", "lo", "hi"))
    n = J.shape[1]
    res = linprog(
        np.zeros(n),
        A_ub=L if L.shape[0] else None,
        b_ub=b if L.shape[0] else None,
        A_eq=J if J.shape[0] else None,
        b_eq=r if J.shape[0] else None,
        bounds=[
            (None if not np.isfinite(a) else a, None if not np.isfinite(h) else h)
            for a, h in zip(lo, hi, strict=True)
        ],
        method="highs",
    )
    return res.status == 2


# ------------------------------------------------------------------ problem generators
def unit_rows(rng, k, n):
    X = rng.standard_normal((k, n))
    return X / np.linalg.norm(X, axis=1)[:, None]


def make_J(rng, m, n, smin):
    J = rng.standard_normal((m, n))
    if smin is not None and m > 1:
        U, s, Vt = np.linalg.svd(J, full_matrices=False)
        J = U @ np.diag(np.geomspace(1.0, smin, m) * s[0]) @ Vt
    return J


def gen_feasible(
    rng, n=None, m=None, p=None, smin="rand", degenerate=None, scale_rows=False, inf_bounds=False
):
    """A feasible problem built around a point v0: r = J v0, b = L v0 + slack.

    degenerate: v0 is a vertex with more than n rows tight (zero slacks, v0 on several bounds).
    By default on in 60% of the problems, except where cond(J) = 1e6 or more: there the rounding
    of b = L v0 and r = J v0 alone decides, at the cond * eps level, whether such a vertex is
    feasible at all, and those problems are checked separately (test_ill_posed_degenerate).
    Otherwise half of the problems get rows that are nearly tight (slacks 1e-8 .. 1e-4)."""
    n = int(rng.integers(6, 10)) if n is None else n
    m = int(rng.choice([3, 6] if n > 6 else [3])) if m is None else m
    p = int(rng.integers(0, 15)) if p is None else p
    if smin == "rand":
        smin = [None, None, 1e-3, 1e-6][rng.integers(4)]
    if degenerate is None:
        degenerate = rng.random() < 0.6 and (smin is None or smin >= 1e-3)
    hi = rng.uniform(1, 3, n) if rng.random() < 0.5 else np.full(n, rng.uniform(1, 3))
    lo = -hi if rng.random() < 0.5 else -rng.uniform(1, 3, n)
    J = make_J(rng, m, n, smin)
    v0 = 0.9 * rng.uniform(lo, hi)
    if degenerate and rng.random() < 0.6:  # a vertex of the box: several bounds tight at v0
        k = rng.random(n) < 0.5
        v0[k] = np.where(rng.random(k.sum()) < 0.5, lo[k], hi[k])
    L = unit_rows(rng, p, n)
    for _ in range(int(rng.integers(0, 4)) if p >= 2 else 0):
        i, j = rng.choice(p, 2, replace=False)
        kind = rng.integers(3)
        if kind == 0:  # exact duplicate
            L[j] = L[i]
        elif kind == 1:  # near-parallel, angle 1e-6
            w = rng.standard_normal(n)
            w -= (w @ L[i]) * L[i]
            L[j] = L[i] + 1e-6 * w / np.linalg.norm(w)
            L[j] /= np.linalg.norm(L[j])
        else:  # a box row
            L[j] = 0.0
            L[j, rng.integers(n)] = rng.choice([-1.0, 1.0])
    slack = rng.uniform(0, 0.5, p)
    tight = rng.random(p) < 0.7
    if degenerate:
        slack[tight] = 0.0
    elif rng.random() < 0.5:
        slack[tight] = 10 ** rng.uniform(-8, -4, tight.sum())
    b = L @ v0 + slack
    r = J @ v0
    vref = [None, 0.5, 2.0, 10.0][rng.integers(4)]
    if vref is not None:
        vref = vref * rng.standard_normal(n)
    if inf_bounds:
        hi[rng.random(n) < 0.4] = np.inf
        lo[rng.random(n) < 0.4] = -np.inf
    if scale_rows:  # row norms 1e-3 .. 1e3
        sJ, sL = 10 ** rng.uniform(-3, 3, m), 10 ** rng.uniform(-3, 3, p)
        J, r, L, b = J * sJ[:, None], r * sJ, L * sL[:, None], b * sL
    return dict(J=J, r=r, L=L, b=b, lo=lo, hi=hi, vref=vref)


def gen_infeasible(rng, kind, n=None, m=None, p=None, scale_rows=False):
    P = gen_feasible(rng, n=n, m=m, p=int(rng.integers(2, 15)) if p is None else p)
    J, r, L, b, lo, hi = (P[k] for k in ("J", "r", "L", "b", "lo", "hi"))
    m, n = J.shape
    delta = rng.uniform(0.01, 0.5)
    if kind == 0:  # two inequality rows a v <= b1, -c a v <= b2 with b1 + b2 / c < 0
        i, j = rng.choice(L.shape[0], 2, replace=False)
        c = rng.uniform(0.5, 2)
        L[j] = -c * L[i]
        b[j] = -c * (b[i] + delta)
    elif kind == 1:  # an inequality row beyond the reach of {J v = r, box}
        row = unit_rows(rng, 1, n)[0]
        lp = linprog(row, A_eq=J, b_eq=r, bounds=list(zip(lo, hi, strict=True)), method="highs")
        assert lp.status == 0
        i = rng.integers(L.shape[0])
        L[i], b[i] = row, lp.fun - delta
    elif kind == 2:  # inconsistent dependent equality rows
        w = rng.standard_normal(m - 1)
        J[-1] = w @ J[:-1]
        r[-1] = w @ r[:-1] + delta * np.linalg.norm(J[-1])
    elif kind == 3:  # equalities that leave the box: w^T r > max over box of (J^T w)^T v
        w = rng.standard_normal(m)
        c = J.T @ w
        top = np.sum(np.where(c > 0, c * hi, c * lo))
        r += w * (top + delta * np.linalg.norm(c) - w @ r) / (w @ w)
    elif kind == 4:  # an inequality row that is a box row beyond the opposite bound
        i, j = rng.integers(L.shape[0]), rng.integers(n)
        L[i] = 0.0
        if rng.random() < 0.5:
            L[i, j], b[i] = 1.0, lo[j] - delta
        else:
            L[i, j], b[i] = -1.0, -hi[j] - delta
    else:  # a cone of k rows: row k = -sum lam_i a_i, b_k below -sum lam_i b_i
        k = int(rng.integers(2, min(L.shape[0], 5) + 1)) - 1
        idx = rng.choice(L.shape[0], k + 1, replace=False)
        lam = rng.uniform(0.2, 1.0, k)
        L[idx[-1]] = -lam @ L[idx[:-1]]
        b[idx[-1]] = -lam @ b[idx[:-1]] - delta
    if scale_rows:  # row norms 1e-3 .. 1e3 (a positive row scaling keeps the set empty)
        sJ, sL = 10 ** rng.uniform(-3, 3, m), 10 ** rng.uniform(-3, 3, L.shape[0])
        P.update(J=J * sJ[:, None], r=r * sJ, L=L * sL[:, None], b=b * sL)
    return P


def check_farkas(P, S):
    J, r, L, b, lo, hi = (P[k] for k in ("J", "r", "L", "b", "lo", "hi"))
    m, n = J.shape
    p = L.shape[0]
    f = S["farkas"]
    fJ, fL, fh, fl = f[:m], f[m : m + p], f[m + p : m + p + n], f[m + p + n :]
    assert abs(np.abs(f).sum() - 1.0) < 1e-12
    assert (fL >= 0).all() and (fh >= 0).all() and (fl >= 0).all()
    assert (fh[~np.isfinite(hi)] == 0).all() and (fl[~np.isfinite(lo)] == 0).all()
    rowmax = max(np.abs(J).max(initial=0), np.abs(L).max(initial=0), 1.0)
    comb = J.T @ fJ + L.T @ fL + fh - fl
    assert np.abs(comb).max() <= TOL_RAY * rowmax, np.abs(comb).max()

    def fin(x, y):
        return np.where(y > 0, x, 0.0)

    val = r @ fJ + b @ fL + fin(hi, fh) @ fh - fin(lo, fl) @ fl
    assert val < 0
    assert S["margin"] > 0 and abs(S["margin"] + val) <= 1e-12 * max(1.0, abs(val))
    # A feasible v would give 0 <= f^T (c - A v) = val - eps^T v <= -margin + |eps|_1 |v|_inf
    # (eps = A^T f, the residual): the set is empty if the margin beats eps over the box.
    box = np.abs(np.concatenate([lo, hi]))
    if np.isfinite(box).all():
        assert S["margin"] > np.abs(comb).sum() * box.max()
    assert np.isfinite(S["v"]).all()


def check_solved(P, S, what):
    """SOLVED and every scaled KKT residual < TOL_KKT; the primal ones (eq, ineq, box) may
    instead reach the forward-error bound 10 eps cond(N_active) of an ill-conditioned active
    set (near-parallel active rows meeting a degenerate vertex)."""
    assert S["rc"] == SOLVED, (what, S["rc"])
    assert np.isnan(S["margin"])
    res = kkt(P, S)
    tol = {k: TOL_KKT for k in res}
    if max(res["eq"], res["ineq"], res["box"]) >= TOL_KKT:
        tol["eq"] = tol["ineq"] = tol["box"] = max(
            TOL_KKT, 10 * np.finfo(float).eps * active_cond(P, S)
        )
    bad = {k: v for k, v in res.items() if not v < tol[k]}
    assert not bad, (what, bad, tol["eq"])
    return res


# ------------------------------------------------------------------------------ tests
def vscale(P, v):
    """Scale of a problem's v: the largest of |v|, |v_ref| and the finite bounds."""
    box = np.concatenate([P["lo"], P["hi"]])
    box = np.abs(box[np.isfinite(box)])
    vr = 0.0 if P["vref"] is None else np.abs(P["vref"]).max()
    return max(np.abs(v).max(), vr, box.max(initial=0.0), 1e-300)


def active_count(S):
    return int(np.sum(S["y_eq"] != 0) + np.sum(S["y_in"] != 0) + np.sum(S["y_box"] != 0))


def _run_feasible(lib, problems, tol_v=TOL_V):
    """Every problem: SOLVED and KKT < TOL_KKT.  Where quadprog returns, |v - v_qp| < tol_v
    (relative to vscale).  Where quadprog raises or disagrees: the exact solution on our
    active set is certified (exact_on_active_set) and |v - v_exact| < tol_v, both to the
    forward-error bound 10 eps cond(N_active) where that is larger.  Returns statistics."""
    eps = np.finfo(float).eps
    st = dict(
        N=len(problems),
        worst_dv=0.0,
        worst_kkt=0.0,
        n_kkt=0,
        max_it=0,
        max_active=0,
        qp_raised=0,
        qp_off=0,
        worst_qp_off=0.0,
        worst_exact=0.0,
        n_cond=0,
        max_cond=0.0,
    )
    for idx, P in enumerate(problems):
        S = solve(lib, P)
        res = check_solved(P, S, idx)
        st["worst_kkt"] = max(st["worst_kkt"], max(res.values()))
        st["n_kkt"] += max(res.values()) >= TOL_KKT
        st["max_it"] = max(st["max_it"], S["it"])
        st["max_active"] = max(st["max_active"], active_count(S))
        scale = vscale(P, S["v"])
        try:
            vq = quadprog_v(P.get("ref", P))
            err = np.abs(S["v"] - vq).max() / scale
            if err < tol_v:
                st["worst_dv"] = max(st["worst_dv"], err)
                continue
            st["qp_off"] += 1
            st["worst_qp_off"] = max(st["worst_qp_off"], err)
        except ValueError:  # quadprog: "constraints are inconsistent" on degenerate problems
            st["qp_raised"] += 1
        kappa = active_cond(P, S)
        ve, certified = exact_on_active_set(P, S, max(1e-12, 10 * eps * kappa))
        assert certified, (idx, "active set not certified exactly", kappa)
        err = np.abs(S["v"] - ve).max() / scale
        assert err < max(tol_v, 10 * eps * kappa), (idx, err, kappa)
        st["worst_exact"] = max(st["worst_exact"], err)
        if err >= tol_v:
            st["n_cond"] += 1
            st["max_cond"] = max(st["max_cond"], kappa)
    return st


def _report(capsys, name, st):
    with capsys.disabled():
        print(
            f"\n[{name}] {st['N']} problems, our max KKT {st['worst_kkt']:.1e} ({st['n_kkt']} "
            f"above {TOL_KKT:.0e}, within 10 eps cond), max iterations "
            f"{st['max_it']}, max active rows {st['max_active']}: max |v-v_qp| "
            f"{st['worst_dv']:.1e} where quadprog agrees; quadprog raised {st['qp_raised']}, "
            f"was off by > tol {st['qp_off']} (up to {st['worst_qp_off']:.1e}): there max "
            f"|v-v_exact| {st['worst_exact']:.1e}; {st['n_cond']} within 10 eps cond only "
            f"(cond up to {st['max_cond']:.1e})"
        )


@pytest.mark.slow
def test_feasible_controller_shapes(lib, capsys):
    rng = np.random.default_rng(1)
    probs = [gen_feasible(rng) for _ in range(3000)]
    assert sum(P["J"].shape[0] == 6 for P in probs) > 500
    st = _run_feasible(lib, probs)
    assert st["qp_raised"] + st["qp_off"] < 0.2 * st["N"]
    _report(capsys, "feasible, controller shapes", st)


@pytest.mark.slow
def test_feasible_scaled_rows_and_infinite_bounds(lib, capsys):
    rng = np.random.default_rng(2)
    probs = [gen_feasible(rng, scale_rows=True) for _ in range(500)]
    probs += [gen_feasible(rng, inf_bounds=True) for _ in range(300)]
    _report(capsys, "feasible, row norms 1e-3..1e3 / infinite bounds", _run_feasible(lib, probs))


@pytest.mark.slow
def test_feasible_large(lib, capsys):
    rng = np.random.default_rng(3)
    probs = [gen_feasible(rng, n=16, m=6, p=int(rng.integers(100, 257))) for _ in range(60)]
    _report(capsys, "feasible, n=16 m=6 p=100..256", _run_feasible(lib, probs))


def test_problem_scale(lib, capsys):
    """v -> alpha v (alpha = 1e-6 .. 1e6: v_ref, r, b, lo, hi all times alpha) scales the
    solution by alpha: the tolerances are relative to the problem's scale."""
    rng = np.random.default_rng(12)
    probs, worst = [], 0.0
    for _ in range(300):
        P = gen_feasible(rng, smin=[None, 1e-3][rng.integers(2)])
        alpha = 10.0 ** rng.choice([-6, -3, 3, 6])
        Pa = dict(
            P,
            r=alpha * P["r"],
            b=alpha * P["b"],
            lo=alpha * P["lo"],
            hi=alpha * P["hi"],
            vref=None if P["vref"] is None else alpha * P["vref"],
        )
        S, Sa = solve(lib, P), solve(lib, Pa)
        check_solved(P, S, "unit")
        check_solved(Pa, Sa, "scaled")
        err = np.abs(Sa["v"] / alpha - S["v"]).max() / vscale(P, S["v"])
        assert err < 1e-9, err
        worst = max(worst, err)
        probs.append(Pa)
    _report(capsys, "feasible, problem scale 1e-6..1e6", _run_feasible(lib, probs))


@pytest.mark.slow
def test_nearly_singular_J(lib, capsys):
    """Smallest singular value 1e-8: v is determined to about cond * eps = 1e-8."""
    rng = np.random.default_rng(4)
    probs = [gen_feasible(rng, smin=1e-8) for _ in range(500)]
    _report(capsys, "feasible, cond(J) = 1e8", _run_feasible(lib, probs, tol_v=1e-6))


def test_ill_posed_degenerate(lib, capsys):
    """Degenerate vertices (zero slacks, v0 on bounds) with cond(J) = 1e6.  The vertex is only
    as exact as the active set's conditioning allows: stationarity, signs and complementarity
    hold to TOL_KKT, the primal rows to 10 eps cond(N_active) (N_active: J rows and the rows
    with nonzero multipliers)."""
    rng = np.random.default_rng(9)
    worst, raised = 0.0, 0
    for idx in range(500):
        P = gen_feasible(rng, smin=1e-6, degenerate=True)
        S = solve(lib, P)
        assert S["rc"] == SOLVED, (idx, S["rc"])
        res = kkt(P, S)
        assert max(res["stat"], res["sign"], res["comp"]) < TOL_KKT, (idx, res)
        bound = max(TOL_KKT, 10 * np.finfo(float).eps * active_cond(P, S))
        prim = max(res["eq"], res["ineq"], res["box"])
        assert prim < bound, (idx, prim, bound)
        worst = max(worst, prim)
        try:
            quadprog_v(P)
        except ValueError:
            raised += 1
    with capsys.disabled():
        print(
            f"\n[ill-posed degenerate, cond(J)=1e6] 500 problems: all SOLVED, max primal "
            f"residual {worst:.1e}; quadprog raised on {raised}"
        )


def test_dependent_consistent_equalities(lib, capsys):
    """J gets two more rows, a combination of its rows and a duplicate, with consistent r:
    they are dropped; quadprog sees the problem without them."""
    rng = np.random.default_rng(5)
    probs = []
    for _ in range(400):
        P = gen_feasible(rng, m=3 if rng.random() < 0.5 else None)
        J, r = P["J"], P["r"]
        w = rng.standard_normal(J.shape[0])
        probs.append(
            dict(P, J=np.vstack([J, w @ J, J[0]]), r=np.concatenate([r, [w @ r, r[0]]]), ref=P)
        )
    _report(capsys, "feasible, dependent consistent equalities", _run_feasible(lib, probs))


def test_dual_network_equilibrium(lib):
    """With v_ref = 0 the solution is v = clip(-L^T y_in + J^T y_eq, lo, hi)."""
    rng = np.random.default_rng(6)
    for idx in range(300):
        P = dict(gen_feasible(rng), vref=None)
        S = solve(lib, P)
        check_solved(P, S, idx)
        u = -P["L"].T @ S["y_in"] + P["J"].T @ S["y_eq"]
        c = np.clip(u, P["lo"], P["hi"])
        assert np.abs(S["v"] - c).max() <= TOL_KKT * max(1.0, np.abs(u).max())


def _run_infeasible(lib, problems):
    for idx, (kind, P) in enumerate(problems):
        assert highs_infeasible(P), (idx, kind)
        S = solve(lib, P)
        assert S["rc"] == INFEASIBLE, (idx, kind, S["rc"])
        check_farkas(P, S)


@pytest.mark.slow
def test_infeasible(lib, capsys):
    rng = np.random.default_rng(7)
    probs = [(k % 6, gen_infeasible(rng, k % 6)) for k in range(720)]
    _run_infeasible(lib, probs)
    with capsys.disabled():
        print(
            f"\n[infeasible] {len(probs)} problems, 6 kinds: all INFEASIBLE with verified "
            f"certificates, all confirmed by HiGHS"
        )


@pytest.mark.slow
def test_infeasible_scaled_and_large(lib):
    rng = np.random.default_rng(10)
    probs = [(k % 6, gen_infeasible(rng, k % 6, scale_rows=True)) for k in range(300)]
    probs += [
        (k % 6, gen_infeasible(rng, k % 6, n=16, m=6, p=int(rng.integers(20, 257))))
        for k in range(60)
    ]
    _run_infeasible(lib, probs)


def test_other_shapes(lib, capsys):
    """m = 0, m = n, and NULL bounds (same answer as infinite bounds)."""
    rng = np.random.default_rng(11)
    probs = [gen_feasible(rng, m=0, smin=None) for _ in range(200)]
    probs += [gen_feasible(rng, n=6, m=6) for _ in range(200)]
    _report(capsys, "feasible, m = 0 and m = n", _run_feasible(lib, probs))
    for _ in range(100):
        P = gen_feasible(rng, inf_bounds=True)
        n = P["J"].shape[1]
        P.update(lo=np.full(n, -np.inf), hi=np.full(n, np.inf))
        S = solve(lib, P)
        S0 = solve(lib, dict(P, lo=None, hi=None))
        check_solved(P, S, "no bounds")
        assert np.array_equal(S["v"], S0["v"]) and np.array_equal(S["y_in"], S0["y_in"])


def test_degenerate_edge_cases(lib):
    n = 4
    E, z = np.eye(n), np.zeros(0)
    base = dict(J=np.zeros((0, n)), r=z, lo=-np.ones(n), hi=np.ones(n), vref=None)
    # lo = hi: v is pinned
    P = dict(
        base,
        L=np.zeros((0, n)),
        b=z,
        lo=np.full(n, 0.5),
        hi=np.full(n, 0.5),
        vref=np.arange(n, dtype=float),
    )
    S = solve(lib, P)
    check_solved(P, S, "pinned")
    assert np.allclose(S["v"], 0.5)
    # lo > hi
    P = dict(base, L=np.zeros((0, n)), b=z, lo=np.full(n, 0.5), hi=np.full(n, 0.4))
    S = solve(lib, P)
    assert S["rc"] == INFEASIBLE
    check_farkas(P, S)
    # an equality written as two inequalities, repeated, with the box rows as inequalities
    a = np.array([1.0, 2.0, -1.0, 0.5])
    L = np.vstack([a, -a, a, 2 * a, E, -E])
    b = np.concatenate([[0.3, -0.3, 0.3, 0.6], np.ones(n), np.ones(n)])
    P = dict(base, L=L, b=b, vref=np.array([3.0, -2.0, 1.0, 4.0]))
    S = solve(lib, P)
    check_solved(P, S, "split equality")
    assert np.abs(S["v"] - quadprog_v(P)).max() < TOL_V
    # a zero inequality row with a negative bound
    P = dict(base, L=np.zeros((1, n)), b=np.array([-1e-3]))
    S = solve(lib, P)
    assert S["rc"] == INFEASIBLE
    check_farkas(P, S)
    # no constraints at all
    P = dict(
        base,
        L=np.zeros((0, n)),
        b=z,
        lo=np.full(n, -np.inf),
        hi=np.full(n, np.inf),
        vref=np.ones(n),
    )
    S = solve(lib, P)
    check_solved(P, S, "free")
    assert np.array_equal(S["v"], np.ones(n)) and S["it"] == 0


@pytest.mark.slow
def test_timing_n7_m3_p12(lib, capsys):
    rng = np.random.default_rng(8)
    probs = [gen_feasible(rng, n=7, m=3, p=12, smin=None) for _ in range(10000)]
    f = lib.qp_solve
    ts, its = np.empty(len(probs)), []
    for k, P in enumerate(probs):
        n, m, p = 7, 3, 12
        out = [
            np.zeros(n),
            np.zeros(m),
            np.zeros(p),
            np.zeros(n),
            np.zeros(m + p + 2 * n),
            np.zeros(1),
            np.zeros(1, dtype=np.intc),
        ]
        args = [_ptr(P[x]) for x in ("J", "r", "L", "b", "lo", "hi", "vref")]
        args += [o.ctypes.data for o in out]
        t0 = time.perf_counter_ns()
        rc = f(n, m, p, *args)
        ts[k] = (time.perf_counter_ns() - t0) * 1e-3
        assert rc == SOLVED
        its.append(int(out[-1][0]))
    with capsys.disabled():
        print(
            f"\n[timing n=7 m=3 p=12, 10000 solves via ctypes] median {np.median(ts):.2f} us, "
            f"p99 {np.percentile(ts, 99):.2f} us, max iterations {max(its)}"
        )
